//! Scenes with no solution: the solve ends `LocallyInfeasible` (exit 3)
//! and names what holds the violation up, or the checker refuses the
//! model before any solve.
//!
//! The vehicle is a point mass in the plane (|ax|, |ay| <= 1) going from
//! rest at the origin to rest at (10, 10), past a disc of radius 2; each
//! scene changes one thing that makes the target unreachable.

mod common;
use common::{ocp, scratch_dir};

/// The scene with the disc centred at (`ox`, `oy`), `tf` in [1, `tf_max`],
/// the final x at `xf`, and `extra` path constraints.
fn scene(ox: f64, oy: f64, tf_max: f64, xf: f64, extra: &str) -> String {
    format!(
        "problem boat \"point mass in the plane past a disc\";\n\
         time t in [0, tf];\n\
         variables {{ tf in [1, {tf_max}]; }}\n\
         states {{ x in [-5, 20]; y in [-5, 20]; vx in [-3, 3]; vy in [-3, 3]; }}\n\
         controls {{ ax in [-1, 1]; ay in [-1, 1]; }}\n\
         dynamics {{ der(x) = vx; der(y) = vy; der(vx) = ax; der(vy) = ay; }}\n\
         path {{ clear: (x - {ox})^2 + (y - {oy})^2 >= 4; {extra} }}\n\
         initial {{ x = 0; y = 0; vx = 0; vy = 0; }}\n\
         final {{ x = {xf}; y = 10; vx = 0; vy = 0; }}\n\
         minimize tf;\n\
         guess {{ tf = 10; }}\n\
         solver {{ nodes = 30; }}\n"
    )
}

/// Solves `text` (written to `name`.ocp): (exit code, the JSON summary).
fn solve(name: &str, text: &str) -> (i32, serde_json::Value, String) {
    let dir = scratch_dir(&format!("infeasible-{name}"));
    let f = dir.join(format!("{name}.ocp"));
    std::fs::write(&f, text).unwrap();
    let (code, out, err) = ocp(&["solve", f.to_str().unwrap(), "--json", "--quiet"]);
    std::fs::remove_dir_all(&dir).ok();
    let j = serde_json::from_str(out.trim()).unwrap_or(serde_json::Value::Null);
    (code, j, err)
}

/// The strings of the summary's list `key`.
fn list(j: &serde_json::Value, key: &str) -> Vec<String> {
    j[key]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// Asserts a `LocallyInfeasible` stop, exit 3, whose lists name every one
/// of `violated` among the violated constraints and of `held` among what
/// holds the violation up (each a prefix of an entry).
fn assert_infeasible(name: &str, text: &str, violated: &[&str], held: &[&str]) {
    let (code, j, err) = solve(name, text);
    assert_eq!(code, 3, "{name}: {j}\n{err}");
    assert_eq!(j["status"], "LocallyInfeasible", "{name}: {j}");
    for (key, names) in [("violated", violated), ("blocking", held)] {
        let got = list(&j, key);
        for want in names {
            assert!(
                got.iter().any(|b| b.starts_with(want)),
                "{name}: {want} not among the {key} {got:?}"
            );
        }
    }
}

/// The base scene is feasible: the disc at (5, 4) lies off the diagonal.
/// Without it each axis is a rest-to-rest double integrator over 10 m,
/// 2 sqrt(10) = 6.32 s at least.
#[test]
fn the_base_scene_is_feasible() {
    let (code, j, err) = solve("base", &scene(5.0, 4.0, 100.0, 10.0, ""));
    assert_eq!(code, 0, "{j}\n{err}");
    assert_eq!(j["status"], "Solved", "{j}");
    assert!(j["statics"]["tf"].as_f64().unwrap() >= 2.0 * 10f64.sqrt());
    assert!(
        list(&j, "blocking").is_empty() && list(&j, "violated").is_empty(),
        "{j}"
    );
}

/// The target (10, 10) inside the disc around (10, 10.5): the path
/// constraint is violated near the end (named with its node's time, within
/// the horizon), and the fixed final position holds the violation up.
#[test]
fn a_target_inside_an_obstacle_is_locally_infeasible() {
    let text = scene(10.0, 10.5, 100.0, 10.0, "");
    assert_infeasible("in-obstacle", &text, &["clear"], &["y(tf) (fixed)"]);
    let (_, j, _) = solve("in-obstacle-time", &text);
    let tf = j["statics"]["tf"].as_f64().unwrap();
    let clear = list(&j, "violated");
    let t: f64 = clear
        .iter()
        .find_map(|v| {
            v.strip_prefix("clear at interval 1 point ")?
                .split("(t = ")
                .nth(1)
        })
        .and_then(|rest| rest.trim_end_matches(')').parse().ok())
        .unwrap_or_else(|| panic!("no time in {clear:?}"));
    assert!(t > 0.0 && t < tf, "t = {t}, tf = {tf}");
}

/// `tf` at most 4 s when each axis needs 2 sqrt(10) = 6.32 s: the final
/// time's upper bound holds the violation up.
#[test]
fn a_final_time_below_what_the_thrust_allows_is_locally_infeasible() {
    assert_infeasible(
        "too-short",
        &scene(5.0, 4.0, 4.0, 10.0, ""),
        &[],
        &["tf (at its upper bound)"],
    );
}

/// A path constraint x + y <= 15 the target (10, 10) lies outside of:
/// that constraint holds the violation up.
#[test]
fn a_target_outside_a_path_region_is_locally_infeasible() {
    assert_infeasible(
        "region",
        &scene(5.0, 4.0, 100.0, 10.0, "region: x + y <= 15;"),
        &[],
        &["region"],
    );
}

/// A target outside the state's bounds needs no solve: the checker names
/// it (E042) and the run exits 1.
#[test]
fn a_target_outside_the_state_bounds_is_refused_by_the_checker() {
    let (code, j, err) = solve("out-of-bounds", &scene(5.0, 4.0, 100.0, 25.0, ""));
    assert_eq!(code, 1, "{j}\n{err}");
    assert!(err.contains("E042") && err.contains("x"), "{err}");
}

/// With a PSO seed and four candidates, `tf` at most 4 s: the first two
/// candidates end `LocallyInfeasible` and the other two are not solved,
/// on one thread as on two (the rule counts candidates in order).
#[test]
fn two_infeasible_candidates_end_the_contest_whatever_the_threads() {
    let text = scene(5.0, 4.0, 4.0, 10.0, "").replace(
        "solver {",
        "seed pso { plane = (x, y); speed = 1; waypoints = 2; particles = 10; \
         iterations = 20; candidates = 4; }\nsolver {",
    );
    for threads in ["threads=1", "threads=2"] {
        let dir = scratch_dir(&format!("infeasible-contest-{threads}"));
        let f = dir.join("contest.ocp");
        std::fs::write(&f, &text).unwrap();
        let args = ["solve", f.to_str().unwrap(), "--json", "--quiet"];
        let (code, out, err) = ocp(&[&args[..], &["--solver", threads]].concat());
        std::fs::remove_dir_all(&dir).ok();
        let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_default();
        assert_eq!(code, 3, "{threads}: {j}\n{err}");
        let c = j["candidates"].as_array().cloned().unwrap_or_default();
        assert_eq!(c.len(), 2, "{threads}: {j}");
        assert!(c.iter().all(|c| c["status"] == "LocallyInfeasible"), "{j}");
        assert_eq!(j["candidates_skipped"], 2, "{threads}: {j}");
    }
}
