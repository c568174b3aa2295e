//! End to end: `ocp solve` on problems with closed-form optima.

use std::process::Command;

fn solve_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .arg("solve")
        .args(args)
        .arg("--json")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "exit {:?}\n{stdout}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn brachistochrone_reaches_the_cycloid_time() {
    let j = solve_json(&["models/brachistochrone.ocp"]);
    // closed form (validation.md 1c): phi_f = 3.508368768524, k = 2.585999608433,
    // tf = sqrt(k/g) phi_f = 1.8016031225; the solution is smooth, so 40 LG
    // points are spectrally accurate: 1e-6 relative is a loose bound
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!((tf - 1.801_603_122_5).abs() < 1e-6 * 1.8016, "tf = {tf}");
    assert_eq!(j["objective"].as_f64().unwrap(), tf);
    for key in [
        "problem",
        "status",
        "objective",
        "statics",
        "guess",
        "nodes",
        "iterations",
        "seconds",
        "max_violation",
    ] {
        assert!(j.get(key).is_some(), "missing {key}");
    }
    assert_eq!(j["guess"], "linear");
    assert_eq!(j["nodes"], 40);
    assert!(j["max_violation"].as_f64().unwrap() < 1e-6);
    for key in ["parse", "seed", "solve", "total"] {
        assert!(j["seconds"][key].as_f64().unwrap() >= 0.0);
    }
}

/// COPS Goddard rocket (validation.md 4a): h(tf) = 1.012837 in the continuum
/// limit. The thrust is bang-singular-off, so a single 80-point interval
/// carries an error of order 1e-6; 2e-5 relative leaves room for it.
/// About 25 s in release: `cargo test --release --test solve -- --ignored`.
#[test]
#[ignore]
fn goddard_reaches_the_cops_altitude() {
    let j = solve_json(&["models/goddard.ocp"]);
    let h = j["objective"].as_f64().unwrap();
    assert!((h - 1.012_837).abs() < 2e-5 * 1.012_837, "h(tf) = {h}");
}
