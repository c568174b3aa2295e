//! End to end: `ocp solve` on problems with closed-form optima.

mod common;
use common::{ocp, scratch_dir, solve_json};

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

/// Tags open and close in order (a small well-formedness check for our SVG).
fn well_formed(svg: &str) -> bool {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        let Some(j) = rest.find('>') else {
            return false;
        };
        let tag = &rest[..j];
        rest = &rest[j + 1..];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric())
            .collect();
        if tag.starts_with('/') {
            if stack.pop().as_deref() != Some(name.as_str()) {
                return false;
            }
        } else if !tag.ends_with('/') {
            stack.push(name);
        }
    }
    stack.is_empty()
}

#[test]
fn out_dir_files_exist_parse_and_restart_a_solve() {
    let dir = std::env::temp_dir().join(format!("ocp-out-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = ocp(&["solve", "models/brachistochrone.ocp", "--quiet", "--out", d]);
    assert_eq!(code, 0, "{out}{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["problem"], "brachistochrone");
    let sol: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("solution.json")).unwrap()).unwrap();
    let t = sol["dense"]["t"].as_array().unwrap();
    assert_eq!(t.len(), 400);
    // the dense states end at the final conditions x = 10, y = 5
    let x = sol["dense"]["states"]["x"].as_array().unwrap();
    assert!((x.last().unwrap().as_f64().unwrap() - 10.0).abs() < 1e-3);
    let csv = std::fs::read_to_string(dir.join("solution.csv")).unwrap();
    assert_eq!(csv.lines().next().unwrap(), "t,x,y,v,theta");
    assert_eq!(csv.lines().count(), 401);
    for f in ["trajectory.svg", "states.svg", "controls.svg"] {
        let s = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(
            s.starts_with("<svg") && well_formed(&s),
            "{f} is not well-formed"
        );
    }
    // no temporary files are left behind
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
    // the solution restarts a solve
    let j = solve_json(&[
        "models/brachistochrone.ocp",
        "--guess",
        dir.join("solution.json").to_str().unwrap(),
    ]);
    assert!((j["statics"]["tf"].as_f64().unwrap() - 1.801_603_122_5).abs() < 1e-6 * 1.8016);
    // on the same mesh it starts at the answer's nodes and multipliers, so
    // the first iterate already meets the tolerances
    assert_eq!(j["iterations"].as_u64(), Some(0), "{j}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_replan_from_further_along_the_path_starts_from_its_tail() {
    // the minimum-time double integrator from x = 1, v = 0: u = -1 until
    // t = 1, then +1, tf = 2; at t = 0.5 the state is x = 7/8, v = -1/2,
    // and by the principle of optimality the time to go from there is 1.5
    let dir = scratch_dir("replan-shift");
    let d = dir.to_str().unwrap();
    let (code, out, err) = ocp(&[
        "solve",
        "models/double_integrator_time.ocp",
        "--quiet",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let model = std::fs::read_to_string("models/double_integrator_time.ocp").unwrap();
    let start = "initial { x = 1; v = 0; }";
    assert!(model.contains(start));
    let scene = |initial: &str, name: &str| {
        let path = dir.join(name);
        std::fs::write(&path, model.replace(start, initial)).unwrap();
        path.to_string_lossy().to_string()
    };
    let solution = dir.join("solution.json").to_string_lossy().to_string();
    let later = scene("initial { x = 0.875; v = -0.5; }", "later.ocp");
    let j = solve_json(&[&later, "--guess", &solution]);
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!((tf - 1.5).abs() < 1e-8, "tf = {tf}");
    let guess = j["guess"].as_str().unwrap();
    assert!(guess.ends_with("from its t = 0.5000"), "{guess}");
    // a start off the path is no re-plan from further along it: x = 2,
    // v = 0 takes 2 sqrt(2)
    let off = scene("initial { x = 2; v = 0; }", "off.ocp");
    let j = solve_json(&[&off, "--guess", &solution]);
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!((tf - 2.0 * 2f64.sqrt()).abs() < 1e-8, "tf = {tf}");
    assert_eq!(j["guess"].as_str(), Some(solution.as_str()));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_guess_files_and_unwritable_out_give_clear_errors() {
    let dir = scratch_dir("bad");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{ not json").unwrap();
    let (code, _, err) = ocp(&[
        "solve",
        "models/brachistochrone.ocp",
        "--guess",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("is not valid JSON"), "{err}");
    std::fs::write(
        &bad,
        r#"{"dense": {"t": [0, 1], "states": {"x": [0, "a"]}}}"#,
    )
    .unwrap();
    let (code, _, err) = ocp(&[
        "solve",
        "models/brachistochrone.ocp",
        "--guess",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("dense.states.x is not a list of numbers"),
        "{err}"
    );
    // a file where the folder should be
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let (code, _, err) = ocp(&[
        "solve",
        "models/brachistochrone.ocp",
        "--out",
        blocker.join("sub").to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot create the output folder"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_prints_the_table_of_guesses() {
    let (code, out, err) = ocp(&["bench", "models/brachistochrone.ocp", "--repeat", "1"]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("linear") || l.starts_with("spline"))
        .collect();
    assert_eq!(rows.len(), 2, "{out}");
    for r in rows {
        // the objective column is the cycloid time
        let obj: f64 = r.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!((obj - 1.80160).abs() < 1e-4, "{r}");
    }
}

#[test]
fn verification_of_the_brachistochrone_matches_the_closed_form() {
    let dir = std::env::temp_dir().join(format!("ocp-verify-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let j = solve_json(&["models/brachistochrone.ocp", "--out", d]);
    let v = &j["verification"];
    // re-simulating the interpolated controls (adaptive RK, rtol 1e-9) lands
    // on the final conditions x = 10, y = 5 of the cycloid: 1e-5 covers the
    // 40-point interpolation of a smooth control
    let fe: Vec<f64> = serde_json::from_value(v["resim_final_error"].clone()).unwrap();
    assert!(fe.iter().all(|e| *e < 1e-5), "final-state errors {fe:?}");
    assert!(v["resim_completed"].as_bool().unwrap());
    let ode: Vec<f64> = serde_json::from_value(v["ode_error"].clone()).unwrap();
    assert!(ode[0] < 1e-6, "ODE error {ode:?}");
    // the same report from the saved solution
    let (code, out, err) = ocp(&[
        "verify",
        dir.join("solution.json").to_str().unwrap(),
        "models/brachistochrone.ocp",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(r["ode_error"], v["ode_error"]);
    // and the Hamiltonian check from the file's costates (min tf: H = -1)
    let h = r["hamiltonian"]["mean"].as_f64().unwrap();
    assert!((h + 1.0).abs() < 1e-7, "H = {h}");
    // a solution of another model is refused
    let (code, _, err) = ocp(&[
        "verify",
        dir.join("solution.json").to_str().unwrap(),
        "models/auv.ocp",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("does not match the model"), "{err}");
    // a tampered file is refused with what is wrong and where
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("solution.json")).unwrap()).unwrap();
    let tampered = dir.join("tampered.json");
    type Tamper = fn(&mut serde_json::Value);
    let cases: [(&str, Tamper); 4] = [
        ("the horizon [0, -5]", |t| t["tf"] = (-5.0).into()),
        ("interval 1, state row 2: 3 finite values expected", |t| {
            t["intervals"][0]["states"][1] = serde_json::json!([0.0])
        }),
        ("tau must be -1 then increasing", |t| {
            t["intervals"][0]["tau"][2] = (-0.99999).into()
        }),
        ("interval 1 has 41 tau values, 40 state rows", |t| {
            t["intervals"][0]["states"].as_array_mut().unwrap().pop();
        }),
    ];
    for (expect, tamper) in cases {
        let mut j = saved.clone();
        tamper(&mut j["trajectory"]);
        std::fs::write(&tampered, j.to_string()).unwrap();
        let (code, _, err) = ocp(&[
            "verify",
            tampered.to_str().unwrap(),
            "models/brachistochrone.ocp",
        ]);
        assert_eq!(code, 2, "{expect}: {err}");
        assert!(err.contains(expect), "expected '{expect}', got {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue #4: the AUV at 50 nodes from the clamped-cubic guess is solved to
/// the KKT tolerance by every QP backend. The local optimum depends on the
/// path the iterates take; an independent interior-point solver finds
/// 54.26-54.40 s on this transcription, so tf must land in [54.0, 54.5].
/// The model's `tol` is 1e-8, so `SolvedAcceptable` (100 x the tolerances)
/// is the issue's KKT tolerance 1e-6: OSQP (ADMM, tolerance 1e-5 and
/// polishing) ends there, after 139 iterations.
/// About 50 s in release:
/// `cargo test --release --features osqp --test solve -- --ignored`.
#[cfg(feature = "osqp")]
#[test]
#[ignore]
fn auv_spline_guess_solves_with_every_backend() {
    for qp in ["ipm", "clarabel", "osqp"] {
        let j = solve_json(&[
            "models/auv.ocp",
            "--guess",
            "spline",
            "--solver",
            &format!("qp={qp}"),
        ]);
        assert!(
            matches!(j["status"].as_str(), Some("Solved" | "SolvedAcceptable")),
            "{qp}: {j}"
        );
        let tf = j["statics"]["tf"].as_f64().unwrap();
        assert!((54.0..=54.5).contains(&tf), "{qp}: tf = {tf}");
    }
}

/// Another vehicle through the same seeder: the kinematic car of
/// `models/car.ocp` is solved from its PSO seed, clear of the discs at the
/// nodes, in no less than the straight-line bound of its header (10.218 s:
/// rest to rest over 62.65 m with acceleration 2 and braking 3 m/s^2) and
/// within 5% of it (the discs cost a small detour).
#[test]
fn car_past_three_discs_solves_from_its_pso_seed() {
    let j = solve_json(&["models/car.ocp"]);
    assert!(
        matches!(j["status"].as_str(), Some("Solved" | "SolvedAcceptable")),
        "{j}"
    );
    assert_eq!(j["guess"], "pso");
    let l = (55.0f64.powi(2) + 30.0f64.powi(2)).sqrt();
    let bound = 5.0 / 6.0 * (12.0 * l / 5.0).sqrt();
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!(
        tf >= bound * (1.0 - 1e-9) && tf <= 1.05 * bound,
        "tf = {tf}, bound {bound}"
    );
    assert!(j["max_violation"].as_f64().unwrap() <= 1e-6, "{j}");
}

/// A third vehicle: the planar quadrotor of `models/quadrotor.ocp`, a
/// minimum-time problem whose first linearizations are inconsistent from
/// every guess. Each guess (linear, clamped cubic, PSO) is solved to the
/// KKT tolerance, clear of the discs at the nodes; the three starts reach
/// one optimum (to 1e-7), no faster than the header's bound (rest to rest
/// on the straight line with at most 29.81 m/s^2: 2 sqrt(sqrt(90) / 29.81)).
/// Before the SQP started again with a larger elastic penalty after 10
/// elastic QPs in a row, every guess ended `LocallyInfeasible` (the first
/// elastic QPs, with the penalty at 1, took tf to its lower bound).
#[test]
fn quadrotor_solves_from_every_guess_to_one_optimum() {
    let bound = 2.0 * (90.0f64.sqrt() / 29.81).sqrt();
    let mut tfs = Vec::new();
    for guess in ["linear", "spline", "pso"] {
        let j = solve_json(&["models/quadrotor.ocp", "--guess", guess, "--quiet"]);
        assert_eq!(j["status"], "Solved", "{guess}: {j}");
        assert!(j["max_violation"].as_f64().unwrap() <= 1e-6, "{guess}: {j}");
        let tf = j["statics"]["tf"].as_f64().unwrap();
        assert!(tf >= bound, "{guess}: tf = {tf}, bound {bound}");
        tfs.push(tf);
    }
    let (lo, hi) = tfs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    assert!(hi - lo <= 1e-7 * hi, "tf from the three guesses: {tfs:?}");
}

/// Issue #5: the PSO seed over ten `rng` values. An independent
/// interior-point solver started from a naive shortest-path PSO lands in a
/// worse basin, 57.5-58.4 s, and from the linear and spline guesses at
/// 54.26 and 54.40 s (`../shared/auv-reference.md`): every seed must be
/// solved, collision-free at the nodes, in the good basin (tf below 55 s),
/// and at least 9 of the 10 at or below issue #21's 54.05 s (the spread is
/// printed).
#[test]
fn auv_pso_seed_finds_the_good_basin_for_ten_seeds() {
    let mut tfs = Vec::new();
    for rng in 1..=10 {
        let j = solve_json(&["models/auv.ocp", "--rng", &rng.to_string(), "--quiet"]);
        assert!(
            matches!(j["status"].as_str(), Some("Solved" | "SolvedAcceptable")),
            "rng {rng}: {j}"
        );
        assert!(
            j["max_violation"].as_f64().unwrap() <= 1e-6,
            "rng {rng}: {j}"
        );
        let tf = j["statics"]["tf"].as_f64().unwrap();
        assert!(tf < 55.0, "rng {rng}: tf = {tf}, a worse basin");
        tfs.push(tf);
    }
    let (lo, hi) = tfs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    let good = tfs.iter().filter(|&&t| t <= 54.05).count();
    eprintln!("tf over rng 1..10: {lo:.5} to {hi:.5} s, {good} of 10 at or below 54.05 s");
    assert!(good >= 9, "{good} of 10 at or below 54.05 s: {tfs:?}");
}

/// A unicycle crossing the path of a disc that moves left at 0.8 m/s.
const MOVING: &str = "time t in [0, tf];\nvariables { tf in [1, 60]; }\n\
     states { x in [-2, 12]; y in [-2, 12]; th in [-7, 7]; }\n\
     controls { w in [-1.5, 1.5]; }\n\
     dynamics { der(x) = cos(th); der(y) = sin(th); der(th) = w; }\n\
     path { dodge: (x - (10 - 0.8*t))^2 + (y - 5)^2 >= 1.5^2; }\n\
     initial { x = 0; y = 0; th = 0.785; }\nfinal { x = 10; y = 10; }\n\
     minimize tf;\nseed pso { plane = (x, y); heading = th; speed = 1; }\n";

/// The seeder scores a path at the times its guess gives the samples
/// (uniform speed 1 over tf = length / speed): its path clears the moving
/// disc where the disc is then, by the disc's formula evaluated here. Scored
/// at the default horizon's times (tf at the middle of its bounds, 30.5 s,
/// for a 14 s path) it dodged the disc where it was not, and the guess ran
/// through it (smallest g -2.17 with rng 3; from rng 1 the SQP then took
/// 1.9 s instead of 0.06 s).
#[test]
fn the_pso_seed_dodges_a_moving_obstacle_where_it_is() {
    use ocp_core::seed::pso::{pso_seed, PsoSettings};
    use ocp_core::OcpModel;
    let c = ocp_dsl::compile_str("moving.ocp", MOVING, &[]).unwrap();
    let m = &c.model;
    for rng in 1..=3 {
        let mut s = PsoSettings::from_spec(m.info().seed.as_ref().unwrap());
        s.rng = rng;
        let seed = pso_seed(m, &s).unwrap();
        let (t0, tf) = seed.guess.times(m);
        assert!(
            (tf - t0 - seed.report.length).abs() < 1e-9,
            "tf = length / speed"
        );
        let worst = (0..=2000)
            .map(|k| {
                let tau = k as f64 / 2000.0;
                let (x, _) = (seed.guess.trajectory)(tau);
                let t = t0 + tau * (tf - t0);
                (x[0] - (10.0 - 0.8 * t)).powi(2) + (x[1] - 5.0).powi(2) - 1.5f64.powi(2)
            })
            .fold(f64::INFINITY, f64::min);
        // between the swarm's 64 samples the spline may graze the disc
        assert!(worst > -0.1, "rng {rng}: smallest g {worst}");
    }
}

/// A path constraint that moves with time is drawn where it is at one
/// instant, the closest approach, with the vehicle's position then: the
/// shaded cells are centred on the disc's centre at the time the caption
/// gives (10 - 0.8 t, 5), and the ring is where the dense path is then.
#[test]
fn a_moving_obstacle_is_drawn_at_the_closest_approach() {
    let dir = scratch_dir("moving");
    let model = dir.join("moving.ocp");
    std::fs::write(&model, MOVING).unwrap();
    let out = dir.join("out");
    let (code, o, err) = ocp(&[
        "solve",
        model.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{o}{err}");
    let svg = std::fs::read_to_string(out.join("trajectory.svg")).unwrap();
    assert!(well_formed(&svg));
    let t: f64 = svg
        .split("failing at t = ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no snapshot caption in {svg}"));
    // the plot frame: 560 x 560 pixels at (60, 40) for [-2, 12] x [-2, 12]
    let to_x = |px: f64| -2.0 + (px - 60.0) / 560.0 * 14.0;
    let to_y = |py: f64| 12.0 - (py - 40.0) / 560.0 * 14.0;
    let attr = |tag: &str, name: &str| -> f64 {
        let key = format!(" {name}=\"");
        let rest = &tag[tag.find(&key).unwrap() + key.len()..];
        rest[..rest.find('"').unwrap()].parse().unwrap()
    };
    // the shaded region: the fill path's polygons (marching-squares cells),
    // its centre the area-weighted mean of theirs
    let d = svg
        .split("<path fill=\"#f0c0c0\"")
        .nth(1)
        .and_then(|p| p.split(" d=\"").nth(1))
        .and_then(|p| p.split('"').next())
        .unwrap_or_else(|| panic!("no shading in {svg}"));
    let cells: Vec<(f64, f64, f64)> = d
        .split('M')
        .filter(|p| !p.is_empty())
        .map(|poly| {
            let pts: Vec<(f64, f64)> = poly
                .trim_end_matches('Z')
                .split('L')
                .map(|q| {
                    let (x, y) = q.split_once(',').unwrap();
                    (to_x(x.parse().unwrap()), to_y(y.parse().unwrap()))
                })
                .collect();
            let k = pts.len();
            let (mut a, mut gx, mut gy) = (0.0, 0.0, 0.0);
            for i in 0..k {
                let (p, q) = (pts[i], pts[(i + 1) % k]);
                let c = p.0 * q.1 - q.0 * p.1;
                a += c / 2.0;
                gx += (p.0 + q.0) * c / 6.0;
                gy += (p.1 + q.1) * c / 6.0;
            }
            (a, gx, gy)
        })
        .collect();
    assert!(cells.len() > 100, "{} shaded cells", cells.len());
    let area: f64 = cells.iter().map(|c| c.0).sum();
    let (cx, cy) = (
        cells.iter().map(|c| c.1).sum::<f64>() / area,
        cells.iter().map(|c| c.2).sum::<f64>() / area,
    );
    // one grid cell is 0.1 units
    assert!(
        (cx - (10.0 - 0.8 * t)).abs() < 0.1,
        "centre x {cx} at t = {t}"
    );
    assert!((cy - 5.0).abs() < 0.1, "centre y {cy}");
    // the ring: the vehicle at t, from the dense samples of solution.json
    let sol: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    let col = |name: &str| -> Vec<f64> {
        serde_json::from_value(sol["dense"]["states"][name].clone()).unwrap()
    };
    let ts: Vec<f64> = serde_json::from_value(sol["dense"]["t"].clone()).unwrap();
    let k = (0..ts.len())
        .min_by(|&a, &b| (ts[a] - t).abs().total_cmp(&(ts[b] - t).abs()))
        .unwrap();
    let ring = svg.lines().find(|l| l.contains("r=\"6\"")).expect("a ring");
    let (rx, ry) = (to_x(attr(ring, "cx")), to_y(attr(ring, "cy")));
    // the dense samples are 400 over about 14 s: within one sample's travel
    assert!((rx - col("x")[k]).abs() < 0.05 && (ry - col("y")[k]).abs() < 0.05);
    std::fs::remove_dir_all(&dir).ok();
}

/// A solver that says why it stopped: sqrt(u^2) has no derivative at
/// u = 0, where the linear guess puts the control (the middle of its
/// bounds), so the first Jacobian is NaN. The run exits 3 and the summary
/// (text and JSON) names the function, the variable and the point.
#[test]
fn a_nan_derivative_at_the_guess_is_named_in_the_summary() {
    let dir = scratch_dir("nan");
    let f = dir.join("nan.ocp");
    std::fs::write(
        &f,
        "time t in [0, 1];\nstates { x in [-5, 5]; }\ncontrols { u in [-1, 1]; }\n\
         dynamics { der(x) = u; }\ninitial { x = 0; }\nfinal { x = 0.5; }\n\
         minimize integral(sqrt(u^2));\n",
    )
    .unwrap();
    let file = f.to_str().unwrap();
    let (code, out, err) = ocp(&["solve", file, "--json", "--quiet"]);
    assert_eq!(code, 3, "{out}\n{err}");
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(j["status"], "NumericalError", "{j}");
    let why = j["message"].as_str().unwrap_or_default();
    assert!(
        why.contains("integral(sqrt(u^2))") && why.contains("NaN") && why.contains("w.r.t. u at"),
        "{why}"
    );
    let (code, out, _) = ocp(&["solve", file]);
    assert_eq!(code, 3);
    assert!(
        out.lines()
            .any(|l| l.starts_with("why ") && l.contains("NaN")),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Dynamics that depend on nothing (a clock: c' = 1) have no Jacobian
/// entries; the minimum time to reach c = 2 from 0 is 2. Taking the
/// Jacobian in chunks as wide as its inputs panicked on a width of 0.
#[test]
fn dynamics_of_constants_alone_solve() {
    let dir = scratch_dir("clock");
    let f = dir.join("clock.ocp");
    std::fs::write(
        &f,
        "time t in [0, tf];\nvariables { tf in [0.1, 10]; }\nstates { c; }\n\
         dynamics { der(c) = 1; }\ninitial { c = 0; }\nfinal { c = 2; }\nminimize tf;\n",
    )
    .unwrap();
    let j = solve_json(&[f.to_str().unwrap(), "--quiet"]);
    assert_eq!(j["status"], "Solved", "{j}");
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!((tf - 2.0).abs() < 1e-9, "tf = {tf}, closed form 2");
    std::fs::remove_dir_all(&dir).ok();
}

/// A state the transcription leaves unscaled (no `scale`, no finite bounds
/// on both sides) whose values pass 100 gets a note in the summary and in
/// `--json`: here x' = 500 + u - u from x(0) = 0 reaches 500 at t = 1. With
/// bounds on x there is nothing to say.
#[test]
fn an_unscaled_large_state_gets_a_note() {
    let dir = scratch_dir("scale");
    let text = |x_decl: &str| {
        format!(
            "time t in [0, 1];\nstates {{ {x_decl} }}\ncontrols {{ u in [-1, 1]; }}\n\
             dynamics {{ der(x) = 500 + u - u; }}\ninitial {{ x = 0; }}\n\
             minimize integral(u^2);\n"
        )
    };
    let free = dir.join("free.ocp");
    std::fs::write(&free, text("x;")).unwrap();
    let j = solve_json(&[free.to_str().unwrap()]);
    let notes = j["notes"].as_array().expect("notes");
    assert_eq!(notes.len(), 1, "{notes:?}");
    let n = notes[0].as_str().unwrap();
    assert!(
        n.starts_with("'x' reaches 5.000e2") && n.contains("`scale 1e2`"),
        "{n}"
    );
    let bounded = dir.join("bounded.ocp");
    std::fs::write(&bounded, text("x in [-1000, 1000];")).unwrap();
    let j = solve_json(&[bounded.to_str().unwrap()]);
    assert!(j.get("notes").is_none(), "{j}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A control scaled by bounds far wider than what its path constraints
/// allow (u in [-1000, 1000] with |u| <= 1) gets a note naming it when the
/// solve does not succeed (here stopped by `max_iter = 1`); with
/// `scale 1`, or with the bounds that fit, none.
#[test]
fn a_control_scaled_by_loose_bounds_gets_a_note_when_the_solve_fails() {
    let dir = scratch_dir("loose");
    let text = |u_decl: &str| {
        format!(
            "time t in [0, 1];\nstates {{ x; }}\ncontrols {{ {u_decl} }}\n\
             dynamics {{ der(x) = u; }}\npath {{ up: u <= 1; down: u >= -1; }}\n\
             initial {{ x = 0; }}\nfinal {{ x = 0.5; }}\nminimize integral(u^2);\n"
        )
    };
    let notes_of = |name: &str, decl: &str| {
        let f = dir.join(name);
        std::fs::write(&f, text(decl)).unwrap();
        let args = [
            f.to_str().unwrap(),
            "--solver",
            "max_iter=1",
            "--json",
            "--quiet",
        ];
        let (code, out, err) = ocp(&[&["solve"][..], &args[..]].concat());
        assert_eq!(code, 3, "{out}\n{err}");
        let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(j["status"], "MaxIterations", "{j}");
        j["notes"].as_array().cloned().unwrap_or_default()
    };
    let notes = notes_of("loose.ocp", "u in [-1000, 1000];");
    assert!(
        notes
            .iter()
            .filter_map(|n| n.as_str())
            .any(|n| n.starts_with("'u' is scaled by 1.000e3") && n.contains("[-1000, 1000]")),
        "{notes:?}"
    );
    for (name, decl) in [
        ("scaled.ocp", "u in [-1000, 1000] scale 1;"),
        ("fit.ocp", "u in [-1, 1];"),
    ] {
        let notes = notes_of(name, decl);
        assert!(
            !notes
                .iter()
                .filter_map(|n| n.as_str())
                .any(|n| n.starts_with("'u'")),
            "{name}: {notes:?}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The seeded heading is continuous along the path: from a fixed initial
/// heading of 3.0 rad, a path heading west crosses atan2's branch cut at
/// pi, and a heading guess that jumped there by -2 pi made the SQP fly a
/// loop (tf = 22.6 s). Any path from (10, 0) to (0, -0.5) is at least the
/// straight line, 10.0125 m at unit speed; going round the unit disc costs
/// far less than a loop of turn radius 1 (2 pi).
#[test]
fn the_seeded_heading_is_continuous_through_pi() {
    use ocp_core::seed::pso::{pso_seed, PsoSettings};
    use ocp_core::OcpModel;
    let text = "time t in [0, tf];\nvariables { tf in [1, 60]; }\n\
        states { x in [-2, 12]; y in [-6, 6]; th in [-7, 7]; }\n\
        controls { w in [-1, 1]; }\n\
        dynamics { der(x) = cos(th); der(y) = sin(th); der(th) = w; }\n\
        path { disc: (x - 5)^2 + (y - 0.3)^2 >= 1; }\n\
        initial { x = 10; y = 0; th = 3.0; }\nfinal { x = 0; y = -0.5; }\n\
        minimize tf;\nseed pso { plane = (x, y); heading = th; speed = 1; }\n";
    let c = ocp_dsl::compile_str("west.ocp", text, &[]).unwrap();
    let m = &c.model;
    let seed = pso_seed(m, &PsoSettings::from_spec(m.info().seed.as_ref().unwrap())).unwrap();
    let th: Vec<f64> = (0..=1000)
        .map(|k| (seed.guess.trajectory)(k as f64 / 1000.0).0[2])
        .collect();
    let jump = th
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(jump < 0.5, "the heading guess jumps by {jump}");
    let dir = scratch_dir("west");
    let f = dir.join("west.ocp");
    std::fs::write(&f, text).unwrap();
    let j = solve_json(&[f.to_str().unwrap()]);
    assert_eq!(j["status"], "Solved", "{j}");
    let tf = j["statics"]["tf"].as_f64().unwrap();
    assert!(tf > 10.0125 && tf < 11.0, "tf = {tf}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `solver { output = "file"; }` (here through `--solver`) writes the
/// solution there: the CSV, or `solution.json`'s content for a `.json`
/// name; a file that cannot be written is refused before the solve.
#[test]
fn the_output_option_writes_the_solution_file() {
    let dir = scratch_dir("output");
    let csv = dir.join("bd.csv");
    let (code, out, err) = ocp(&[
        "solve",
        "models/bryson_denham.ocp",
        "--quiet",
        "--solver",
        &format!("output={}", csv.display()),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains(&format!("output    {}", csv.display())),
        "{out}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().next().unwrap(), "t,x,v,u");
    // x(0) = 0 and v(0) = 1, the model's initial conditions
    let first: Vec<f64> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        first[1].abs() < 1e-9 && (first[2] - 1.0).abs() < 1e-9,
        "{first:?}"
    );
    let json = dir.join("bd.json");
    let (code, _, err) = ocp(&[
        "solve",
        "models/bryson_denham.ocp",
        "--quiet",
        "--solver",
        &format!("output={}", json.display()),
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(j["dense"]["t"].as_array().is_some_and(|t| t.len() == 400));
    let (code, _, err) = ocp(&[
        "solve",
        "models/bryson_denham.ocp",
        "--quiet",
        "--solver",
        "output=/nonexistent-folder/bd.csv",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot write the solver output"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The swarm stops at the solver's time limit with its best path so far:
/// 50 waypoints, 10000 particles and 100000 iterations on the car took
/// 24.8 s unbounded (until the stall test ended each swarm) and 1.5 s with
/// a limit of 1 s (release, this machine).
#[test]
fn the_swarm_stops_at_the_time_limit() {
    let dir = scratch_dir("swarm");
    let car = std::fs::read_to_string("models/car.ocp").unwrap();
    let big = car.replace(
        "    speed   = 5;",
        "    speed   = 5;\n    waypoints = 50;\n    particles = 10000;\n    iterations = 100000;",
    );
    assert_ne!(big, car, "the seed block changed");
    let f = dir.join("car_big.ocp");
    std::fs::write(&f, big).unwrap();
    // one SQP iteration: the solve itself stops unsolved (exit code 3)
    let (code, out, err) = ocp(&[
        "solve",
        f.to_str().unwrap(),
        "--solver",
        "time_limit=1",
        "--solver",
        "max_iter=1",
        "--json",
    ]);
    assert!(code == 0 || code == 3, "exit {code}: {err}");
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let seed = j["seconds"]["seed"].as_f64().unwrap();
    // the limit, plus each swarm's first population (10000 paths) and one
    // iteration past the check; well below the unbounded run
    assert!(seed < 10.0, "the seed took {seed} s");
    assert_eq!(j["guess"], "pso");
    std::fs::remove_dir_all(&dir).ok();
}

/// The AUV in an open field (its obstacles moved out of the way), seeded on
/// the straight line with the heading along it: the SQP's KKT point there
/// is a saddle (moving crabwise, with both thrusters, is faster). The
/// second-order check must leave it for a lower tf than the solve without
/// the check ends at, with no saddle note left (from that seed alone, not
/// the other candidate seeds).
#[test]
fn the_second_order_check_leaves_the_open_field_saddle() {
    let text = std::fs::read_to_string("models/auv.ocp").unwrap();
    let start = text.find("table obs(").unwrap();
    let end = start + text[start..].find("\n}").unwrap() + 2;
    let open = format!(
        "{}table obs(a: m, b: m, rx: m, ry: m, p) {{\n    (100, 100, 1, 1, 2),\n}}{}",
        &text[..start],
        &text[end..]
    );
    let dir = scratch_dir("saddle");
    let model = dir.join("open.ocp");
    std::fs::write(&model, open).unwrap();
    let model = model.to_str().unwrap();
    // from the swarm's path alone: the other candidate seeds start off the saddle
    let one = "candidates=1";
    let plain = solve_json(&[
        model,
        "--quiet",
        "--solver",
        "second_order=none",
        "--solver",
        one,
    ]);
    let checked = solve_json(&[model, "--quiet", "--solver", one]);
    for j in [&plain, &checked] {
        assert_eq!(j["status"], "Solved", "{j}");
        assert!(j["max_violation"].as_f64().unwrap() <= 1e-6, "{j}");
    }
    let (tf0, tf1) = (
        plain["statics"]["tf"].as_f64().unwrap(),
        checked["statics"]["tf"].as_f64().unwrap(),
    );
    assert!(tf1 < tf0 - 1.0, "with the check {tf1}, without {tf0}");
    assert!(checked.get("notes").is_none(), "{checked}");
}

#[test]
fn the_control_penalty_shifts_the_optimum_as_its_closed_form_says() {
    // min integral((u - 1)^2) on t in [0, 1] with u in [-2, 2] (middle 0,
    // half-width 2) and control_penalty = eps adds eps * mean((u/2)^2) =
    // (eps/4) integral(u^2): pointwise 2(u - 1) + (eps/2) u = 0, so
    // u = 1/(1 + eps/4). With eps = 4: u = 1/2, the model's objective 1/4
    // and the penalty (eps/4)(1/4) = 1/4 (analytic)
    let dir = scratch_dir("penalty");
    let file = dir.join("pen.ocp");
    std::fs::write(
        &file,
        "problem pen \"control penalty\";\n\
         time t in [0, 1];\n\
         states { x; }\n\
         controls { u in [-2, 2]; }\n\
         dynamics { der(x) = u; }\n\
         initial { x = 0; }\n\
         minimize integral((u - 1)^2);\n\
         solver { nodes = 6; control_penalty = 4; }\n",
    )
    .unwrap();
    let j = solve_json(&[file.to_str().unwrap(), "--quiet"]);
    assert_eq!(j["status"], "Solved");
    let obj = j["objective"].as_f64().unwrap();
    let pen = j["control_penalty"].as_f64().unwrap();
    assert!((obj - 0.25).abs() < 1e-8, "objective {obj}");
    assert!((pen - 0.25).abs() < 1e-8, "penalty {pen}");
    // and without it the optimum is u = 1, objective 0, no penalty
    let j = solve_json(&[
        file.to_str().unwrap(),
        "--quiet",
        "--solver",
        "control_penalty=0",
    ]);
    assert!(j["objective"].as_f64().unwrap().abs() < 1e-8);
    assert_eq!(j["control_penalty"].as_f64().unwrap(), 0.0);
}
