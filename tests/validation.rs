//! The validation suite: classic problems from `models/`, solved end to end
//! by `ocp solve`, against their analytic or published optima
//! (`docs/validation.md` gives the sources). Each tolerance is the
//! discretization error the problem allows at the model's node count, said
//! next to the assertion; none is a number taken from our own output.

mod common;
use common::solve_json;

/// Solves `models/NAME.ocp` and checks status and objective.
fn check(name: &str, reference: f64, rel_tol: f64) -> serde_json::Value {
    let j = solve_json(&[&format!("models/{name}.ocp"), "--quiet"]);
    let status = j["status"].as_str().unwrap().to_string();
    assert!(
        status == "Solved" || status == "SolvedAcceptable",
        "{name}: {status}"
    );
    let obj = j["objective"].as_f64().unwrap();
    let err = (obj - reference).abs() / reference.abs();
    assert!(
        err <= rel_tol,
        "{name}: objective {obj}, reference {reference}, relative error {err:.2e} > {rel_tol:.0e}"
    );
    j
}

#[test]
fn block_move_is_exact() {
    // x is a cubic, u = 6 - 12 t is linear: 10 Gauss points represent them
    // exactly, so only the solver's tolerance remains. J* = 12 (analytic)
    check("block_move", 12.0, 1e-8);
}

#[test]
fn bryson_denham_state_constrained() {
    // J* = 4/(9 l) = 4 for l = 1/9 (analytic). The state constraint has
    // junction corners at t = 1/3 and 2/3 that a single polynomial cannot
    // follow (40 points: about 5e-6; PSOPT's 40 points: 1.2e-4); the model
    // asks for hp refinement, which must reach 1e-6 (issue #6)
    check("bryson_denham", 4.0, 1e-6);
}

#[test]
fn double_integrator_minimum_time_bang_bang() {
    // tf* = 2 sqrt(x0) = 2 (analytic); the control jumps once, at t = 1,
    // which one polynomial resolves only to about 1e-3 at 40 points; the
    // model asks for hp refinement, whose halving of the intervals with a
    // control corner localizes the switch: the mesh tolerance, 1e-6
    let j = check("double_integrator_time", 2.0, 1e-6);
    assert!((j["statics"]["tf"].as_f64().unwrap() - 2.0).abs() < 2e-6);
}

#[test]
fn double_integrator_maximum_distance() {
    // x(1) = 1/4 (analytic, accelerate then brake at t = 1/2); bang-bang and
    // refined, as above
    check("double_integrator_reach", 0.25, 1e-6);
}

#[test]
fn linear_hypersensitive_closed_form() {
    // J = 1.6730939784 (closed form of the Dymos test); the solution is a
    // sum of exponentials e^(+-sqrt(2) t): smooth, but with boundary layers
    // of width ~0.7 on [0, 10], resolved by 40 points to well below 1e-5
    check("hypersensitive_linear", 1.673_093_978_4, 1e-5);
}

#[test]
fn moon_lander_minimum_fuel() {
    // J* = 8.7831006565, tf* = 4.2394379103 (analytic free fall then full
    // thrust); one switch, refined as for the double integrator: 1e-6
    let j = check("moon_lander", 8.783_100_656_5, 1e-6);
    assert!((j["statics"]["tf"].as_f64().unwrap() - 4.239_437_910_3).abs() < 1e-5);
}

#[test]
fn zermelo_linear_shear_current() {
    // tf* = 5.457865263561 (analytic: tan theta = tan theta0 + t); the
    // solution is smooth (theta = atan(c + t)): spectral accuracy at 40 points
    check("zermelo", 5.457_865_263_561, 1e-7);
}

#[test]
#[ignore = "12 s in release, minutes in a debug build: cargo test --release --test validation -- --ignored"]
fn orbit_raising_maximum_radius() {
    // r(tf) = 1.5252777 (validation.md, reproduced with two LGR meshes to 1e-8);
    // smooth, but 40 points on one interval leave about 5e-5
    check("orbit_raising", 1.525_277_7, 1e-4);
}

#[test]
fn bench_of_a_directory_prints_the_table_against_the_references() {
    // a directory of two small models: the command behind models/README.md
    let dir = std::env::temp_dir().join(format!("ocp-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for m in ["block_move", "zermelo"] {
        std::fs::copy(
            format!("{}/models/{m}.ocp", env!("CARGO_MANIFEST_DIR")),
            dir.join(format!("{m}.ocp")),
        )
        .unwrap();
    }
    let (code, out, err) = common::ocp(&["bench", dir.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(code, 0, "{out}\n{err}");
    let rows: Vec<&str> = out.lines().filter(|l| l.starts_with("| ")).collect();
    assert_eq!(rows.len(), 3, "header and two models:\n{out}");
    assert!(
        rows[1].starts_with("| block_move | 12 | 12.0000000000 |"),
        "{}",
        rows[1]
    );
    assert!(
        rows[2].starts_with("| zermelo | 5.457865263561 | 5.45786526"),
        "{}",
        rows[2]
    );
    assert!(
        rows.iter().skip(1).all(|r| r.ends_with("| Solved |")),
        "{out}"
    );
}
