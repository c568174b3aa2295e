//! Numbers that are not numbers: every model of `models/` with one numeric
//! literal replaced by 0, -1, 1e300, 1e-300, (0/0) or (1e9/0) must either
//! compile or get diagnostics (never the internal-error code E999), a
//! literal beyond the largest double (1e400) must get a diagnostic where
//! it is written, and a
//! sample of the mutants that compile must go through a short solve
//! without a panic: a status, whatever it is, or a setup error.

use ocp::{Guess, Settings, Solver};

const REPLACEMENTS: &[&str] = &["0", "-1", "1e300", "1e-300", "(0/0)", "(1e9/0)", "1e400"];

/// A literal no double holds: it parses as infinity.
const TOO_LARGE: &str = "1e400";

/// Byte ranges of the numeric literals of a model, outside comments and strings.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let (mut out, mut i) = (Vec::new(), 0);
    while i < b.len() {
        match b[i] {
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += 1;
                }
                i += 1;
            }
            c if c.is_ascii_digit() => {
                let word_before = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
                let start = i;
                while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                    // `1..4` is a range, not a number
                    if b[i] == b'.' && b.get(i + 1) == Some(&b'.') {
                        break;
                    }
                    i += 1;
                }
                if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                    let mut j = i + 1;
                    if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                        j += 1;
                    }
                    if j < b.len() && b[j].is_ascii_digit() {
                        i = j;
                        while i < b.len() && b[i].is_ascii_digit() {
                            i += 1;
                        }
                    }
                }
                if !word_before {
                    out.push((start, i));
                }
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
            }
            _ => i += 1,
        }
    }
    out
}

#[test]
fn literals_replaced_by_bad_numbers_give_diagnostics_or_a_status() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/models");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ocp"))
        .collect();
    files.sort();
    let mut compiled = Vec::new();
    let mut count = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (a, b) in numbers(&text) {
            for r in REPLACEMENTS {
                let m = format!("{}{r}{}", &text[..a], &text[b..]);
                count += 1;
                let out = ocp::dsl::compile_in("mutant.ocp", &m, &[], std::path::Path::new(dir));
                if *r == TOO_LARGE {
                    // a diagnostic at the literal (E031, or what the place
                    // asks, such as a vector's integer size); where a
                    // number cannot stand (a unit's power) a syntax error
                    let said = out.as_ref().err().is_some_and(|e| {
                        let d = e.diagnostics();
                        d.iter().any(|d| d.code.starts_with('P'))
                            || d.iter().any(|d| d.primary.span.start == a)
                    });
                    assert!(
                        said,
                        "{}: '{}' at byte {a} replaced by {r} got no diagnostic there",
                        f.display(),
                        &text[a..b]
                    );
                    continue;
                }
                match out {
                    Ok(c) => compiled.push((f.clone(), a, *r, c.model)),
                    Err(e) => {
                        for d in e.diagnostics() {
                            assert_ne!(
                                d.code,
                                "E999",
                                "{}: internal error with '{}' at byte {a} replaced by {r}",
                                f.display(),
                                &text[a..b]
                            );
                        }
                    }
                }
            }
        }
    }
    assert!(count > 1000, "only {count} mutants");
    // a deterministic sample of those that compile, solved briefly
    let settings = Settings {
        nodes: 6,
        ..Settings::default()
    };
    let mut settings = settings;
    settings.sqp.max_iter = 4;
    settings.sqp.time_limit = 2.0;
    let step = (compiled.len() / 60).max(1);
    for (f, a, r, model) in compiled.iter().step_by(step) {
        let mut s = settings.clone();
        // keep the mutant's own mesh small whatever its solver block says
        s.mesh = ocp::MeshMode::Fixed;
        s.segments = None;
        let solver = Solver::new(s);
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            solver.solve(model, &Guess::Auto).map(|sol| sol.status())
        }));
        assert!(
            run.is_ok(),
            "{}: the solve panicked with byte {a} replaced by {r}",
            f.display()
        );
    }
}
