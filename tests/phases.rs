//! Problems in phases (docs/ocp-language.md, section 1.17) against their
//! closed-form optima, derived in the models' headers.

mod common;
use common::solve_json;

#[test]
fn the_waypoint_at_a_fixed_time_gives_the_cubic_spline() {
    let j = solve_json(&["models/waypoint_energy.ocp", "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    let obj = j["objective"].as_f64().unwrap();
    assert!((obj - 12.0).abs() < 1e-8, "J = {obj}, closed form 12");
    assert_eq!(j["verification"]["verified"], true, "{j}");
    let phases = j["mesh"]["phases"].as_array().unwrap();
    let spans: Vec<(String, f64, f64)> = phases
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["start"].as_f64().unwrap(),
                p["end"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        spans,
        vec![("out".into(), 0.0, 1.0), ("back".into(), 1.0, 2.0)]
    );
}

#[test]
fn the_waypoint_at_a_free_time_is_passed_at_rest_halfway() {
    let j = solve_json(&["models/waypoint_time.ocp", "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    let (tf, t1) = (
        j["statics"]["tf"].as_f64().unwrap(),
        j["statics"]["t1"].as_f64().unwrap(),
    );
    assert!((tf - 4.0).abs() < 1e-8, "tf = {tf}, closed form 4");
    // x(t1) = 1 is flat to second order in t1 at the optimum (v = 0 there):
    // the constraint tolerance allows t1 a few parts in a million
    assert!((t1 - 2.0).abs() < 1e-5, "t1 = {t1}, closed form 2");
    assert_eq!(j["verification"]["verified"], true, "{j}");
    // the switches, at each phase's own time: +1 to -1 at t = 1, -1 to +1 at t = 3
    let mut at: Vec<f64> = j["mesh"]["switches"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["t"].as_f64().unwrap())
        .collect();
    at.sort_by(f64::total_cmp);
    assert_eq!(at.len(), 2, "{j}");
    assert!(
        (at[0] - 1.0).abs() < 1e-5 && (at[1] - 3.0).abs() < 1e-5,
        "{at:?}"
    );
}

/// A link that joins a shared state otherwise than by continuity replaces
/// the default: a mass that drops by a stage's 1 kg at the boundary,
/// then decays at the rate m' = -m in each phase of 1 s. m(2) = (m(0) e^-1
/// - 1) e^-1, with m(0) = 3.
#[test]
fn a_link_replaces_the_continuity_of_its_state() {
    let text = "problem staging;
states { m; }
dynamics { der(m) = -m; }
phase one { time t in [0, 1]; }
phase two { time t in [1, 2]; }
link { two.m(t0) = one.m(tf) - 1; }
initial { m = 3; }
minimize -m(tf);
solver { nodes = 12; }
";
    let dir = common::scratch_dir("phases");
    let f = dir.join("staging.ocp");
    std::fs::write(&f, text).unwrap();
    let j = solve_json(&[f.to_str().unwrap(), "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    let e = std::f64::consts::E;
    let expect = (3.0 / e - 1.0) / e;
    let obj = j["objective"].as_f64().unwrap();
    assert!(
        (obj + expect).abs() < 1e-9,
        "-m(tf) = {obj}, closed form {}",
        -expect
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Vector states shared by the phases are joined component by component:
/// two double integrators, the first through the waypoint of
/// `waypoint_energy.ocp` (J = 12), the second at rest (J = 0).
#[test]
fn vector_states_are_continuous_component_by_component() {
    let text = "problem vec2;
states { p[1..2]; v[1..2]; }
controls { u[1..2]; }
dynamics { for k in 1..2 { der(p[k]) = v[k]; der(v[k]) = u[k]; } }
phase a { time t in [0, 1]; final { p[1] = 1; } }
phase b { time t in [1, 2]; }
initial { for k in 1..2 { p[k] = 0; v[k] = 0; } }
final { for k in 1..2 { p[k] = 0; v[k] = 0; } }
minimize integral(sum(k in 1..2, u[k]^2 / 2));
solver { nodes = 16; }
";
    let model = ocp::compile_str("vec2.ocp", text).unwrap();
    let sol = ocp::Solver::for_model(&model)
        .solve(&model, &ocp::Guess::Auto)
        .unwrap();
    assert!(sol.is_success(), "{}", sol.status());
    assert!(
        (sol.objective() - 12.0).abs() < 1e-8,
        "J = {}",
        sol.objective()
    );
    // at the boundary both phases' copies agree, the waypoint's at 1
    let (a_end, b_start) = (sol.state("a.p[1]", 1.0), sol.state("b.p[1]", 0.0));
    assert!((a_end.unwrap() - 1.0).abs() < 1e-8 && (b_start.unwrap() - 1.0).abs() < 1e-8);
}

/// The outputs of a problem in phases are in each phase's own time, by the
/// names the user wrote: the CSV runs from t = 0 to tf = 4 through the
/// waypoint x = 1 at t1 = 2, and x is continuous there.
#[test]
fn outputs_are_in_each_phase_own_time() {
    let dir = common::scratch_dir("phase-out");
    let d = dir.to_str().unwrap();
    let (code, _, err) = common::ocp(&["solve", "models/waypoint_time.ocp", "--quiet", "--out", d]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(dir.join("solution.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("phase,t,x,v,u"));
    let rows: Vec<(String, f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect();
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    assert_eq!((first.0.as_str(), last.0.as_str()), ("out", "back"));
    assert!(
        first.1.abs() < 1e-12 && (last.1 - 4.0).abs() < 1e-6,
        "{first:?} {last:?}"
    );
    assert!(
        rows.windows(2).all(|w| w[1].1 >= w[0].1),
        "time runs forwards"
    );
    let k = rows.iter().position(|r| r.0 == "back").unwrap();
    let (end_out, start_back) = (&rows[k - 1], &rows[k]);
    assert!((end_out.1 - 2.0).abs() < 1e-5 && (start_back.1 - end_out.1).abs() < 1e-12);
    assert!((end_out.2 - 1.0).abs() < 1e-8 && (start_back.2 - 1.0).abs() < 1e-8);
    let svg = std::fs::read_to_string(dir.join("states.svg")).unwrap();
    assert!(
        svg.contains("phases out, back"),
        "the plot names its phases"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A vehicle through a waypoint at a free time: the boat of
/// `models/boat_waypoint.ocp` goes straight to the waypoint and straight
/// on, t1 = sqrt(5), tf = sqrt(5) + sqrt(13).
#[test]
fn the_boat_goes_straight_through_its_waypoint() {
    let j = solve_json(&["models/boat_waypoint.ocp", "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    let (t1, tf) = (
        j["statics"]["t1"].as_f64().unwrap(),
        j["statics"]["tf"].as_f64().unwrap(),
    );
    let (a, b) = (5f64.sqrt(), 13f64.sqrt());
    assert!((t1 - a).abs() < 1e-8, "t1 = {t1}, closed form {a}");
    assert!(
        (tf - a - b).abs() < 1e-8,
        "tf = {tf}, closed form {}",
        a + b
    );
    assert_eq!(j["verification"]["verified"], true, "{j}");
}

/// A seed per phase: the boat of `models/boat_obstacles.ocp` past an island
/// on each leg, planned by the swarm phase by phase. The fastest way is the
/// shortest (tangent, arc, tangent on each leg; the model's header), so a
/// verified answer is no shorter than it, and it is above it only by the
/// back-off the refinement puts on the constraints at the nodes.
#[test]
fn the_boat_rounds_an_island_on_each_leg_from_a_seed_per_phase() {
    let j = solve_json(&["models/boat_obstacles.ocp", "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    assert_eq!(j["guess"], "pso", "{j}");
    assert_eq!(j["verification"]["verified"], true, "{j}");
    let (t1, tf) = (
        j["statics"]["t1"].as_f64().unwrap(),
        j["statics"]["tf"].as_f64().unwrap(),
    );
    let (r1, rf) = (8.488647913490, 16.854290761886);
    assert!(
        tf >= rf - 1e-7,
        "tf = {tf}: shorter than the shortest path {rf}"
    );
    assert!((tf - rf).abs() < 2e-6 * rf, "tf = {tf}, closed form {rf}");
    assert!((t1 - r1).abs() < 2e-6 * r1, "t1 = {t1}, closed form {r1}");
}

/// The Delta III ascent of `models/delta_iii.ocp`: four phases, boosters and
/// the first stage dropped by links, the orbit given by five elements. The
/// reference is an independent solver's answer on the same data (YAPSS;
/// docs/validation.md, 10o). It needs a release build, so it runs with
/// `--ignored`.
#[test]
#[ignore = "slow: cargo test --release --test phases -- --ignored"]
fn the_delta_iii_ascent_delivers_the_reference_mass() {
    let j = solve_json(&["models/delta_iii.ocp", "--quiet"]);
    assert!(
        matches!(j["status"].as_str(), Some("Solved" | "SolvedAcceptable")),
        "{j}"
    );
    let m = j["objective"].as_f64().unwrap();
    assert!((m - 7529.712287).abs() < 1e-6 * 7529.712287, "m(tf) = {m}");
    assert_eq!(j["verification"]["verified"], true, "{j}");
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!((tf - 924.139).abs() < 1e-3, "tf = {tf}");
}

/// The waypoint problem of `models/waypoint_energy.ocp` in the plane, its
/// states vectors: each axis is the one-dimensional problem (J = 12), so
/// J = 24. Each phase carries every component of its vectors (in the
/// outputs and in its own verification line).
#[test]
fn phases_of_vector_states_carry_every_component() {
    let dir = common::scratch_dir("phase-vectors");
    let model = dir.join("plane.ocp");
    std::fs::write(
        &model,
        "states { q[1..2]; v[1..2]; }\ncontrols { u[1..2]; }\n\
         dynamics { for k in 1..2 { der(q[k]) = v[k]; der(v[k]) = u[k]; } }\n\
         path { reach: q[1] <= 1.5; }\n\
         phase out { time t in [0, 1]; final { q[1] = 1; q[2] = 1; } }\n\
         phase back { time t in [1, 2]; }\n\
         initial { for k in 1..2 { q[k] = 0; v[k] = 0; } }\n\
         final { for k in 1..2 { q[k] = 0; v[k] = 0; } }\n\
         minimize integral(sum(k in 1..2, u[k]^2 / 2));\nsolver { nodes = 20; }\n",
    )
    .unwrap();
    let out = dir.join("out");
    let j = solve_json(&[
        model.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let obj = j["objective"].as_f64().unwrap();
    assert!((obj - 24.0).abs() < 1e-8, "J = {obj}, closed form 24");
    let header = std::fs::read_to_string(out.join("solution.csv")).unwrap();
    let header = header.lines().next().unwrap();
    assert_eq!(header, "phase,t,q[1],q[2],v[1],v[2],u[1],u[2]");
    let v = &j["verification"];
    let phases = v["phases"].as_array().unwrap();
    assert_eq!(phases.len(), 2, "{v}");
    let global = v["ode_error"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .fold(0.0, f64::max);
    let mut largest: f64 = 0.0;
    for (p, name) in phases.iter().zip(["out", "back"]) {
        assert_eq!(p["name"], name);
        assert_eq!(p["verified"], true, "{p}");
        // the worst margin is the phase's own copy of the path constraint,
        // q[1] <= 1.5 with q[1] at most 1 (the waypoint): a margin >= 0.5
        let worst = &p["worst"];
        assert_eq!(worst["name"], format!("{name}.reach"), "{p}");
        assert!(worst["margin"].as_f64().unwrap() >= 0.5 - 1e-9, "{p}");
        largest = largest.max(p["ode_error"].as_f64().unwrap());
    }
    // every state is in one phase: the phases' errors make up the whole
    assert_eq!(largest, global, "{v}");
}
