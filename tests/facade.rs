//! The library's facade: a model written in Rust and a model file solved
//! through `ocp::Solver`, against analytic optima, finite differences and
//! the command line.

mod common;

use ocp::rust_model::DualNum;
use ocp::{Guess, MeshMode, ModelBuilder, OcpModel, RustModel, Settings, Solver};

fn bryson_denham() -> RustModel {
    ModelBuilder::new("bryson_denham")
        .state("x", f64::NEG_INFINITY, 1.0 / 9.0)
        .state("v", f64::NEG_INFINITY, f64::INFINITY)
        .control("u", f64::NEG_INFINITY, f64::INFINITY)
        .initial("x", 0.0)
        .initial("v", 1.0)
        .last("x", 0.0)
        .last("v", -1.0)
        .dynamics(|p| vec![p["v"], p["u"]])
        .running_cost(|p| p["u"] * p["u"] * 0.5)
        .build()
        .unwrap()
}

#[test]
fn a_rust_model_solves_bryson_denham_to_its_analytic_optimum() {
    let settings = Settings {
        mesh: MeshMode::Hp,
        ..Settings::default()
    };
    let s = Solver::new(settings)
        .solve(&bryson_denham(), &Guess::Linear)
        .unwrap();
    assert!(s.is_success(), "{}", s.status());
    // J* = 4/(9 l) with l = 1/9 (Bryson and Ho, 1975)
    assert!((s.objective() - 4.0).abs() < 1e-5, "J = {}", s.objective());
    // on the constrained arc [1/3, 2/3], x = l
    let x = s.state("x", 0.5).unwrap();
    assert!((x - 1.0 / 9.0).abs() < 1e-5, "x(0.5) = {x}");
}

/// A model with products, a sine, time, a free final time and a final
/// cost, whose derivatives are checked against central differences.
fn nonlinear() -> RustModel {
    ModelBuilder::new("nonlinear")
        .free_final_time(0.5, 3.0)
        .state("a", -2.0, 2.0)
        .state("b", -2.0, 2.0)
        .control("w", -1.0, 1.0)
        .dynamics(|p| vec![p["b"] * p["w"].sin(), p["a"] * p["a"] - p.t() * p["w"]])
        .path("ring", 0.0, 4.0, |p| p["a"].powi(2) + p["b"].powi(2))
        .running_cost(|p| p["w"].powi(2) * p["a"].exp())
        .final_cost(|e| e.statics("tf") * e.last("a").powi(2) + e.initial("b"))
        .build()
        .unwrap()
}

#[test]
fn a_rust_model_has_the_derivatives_of_finite_differences() {
    let m = nonlinear();
    let d = m.info().dims();
    let z = [0.3, -0.7, 0.4, 1.7, 0.9];
    let e = [0.2, -0.1, 0.5, 0.6, 1.3, 0.8];
    assert_eq!((z.len(), e.len()), (d.point_inputs(), d.endpoint_inputs()));
    let h = 1e-6;
    type Family<'a> = (
        &'a dyn Fn(&[f64], &mut [f64]),
        &'a dyn Fn(&[f64], &mut [f64]),
        &'a dyn Fn(&[f64], &[f64], &mut [f64]),
    );
    let point: Family = (
        &|z, o| m.point(z, o),
        &|z, v| m.point_jacobian(z, v),
        &|z, w, v| m.point_hessian(z, w, v),
    );
    let end: Family = (
        &|e, o| m.endpoint(e, o),
        &|e, v| m.endpoint_jacobian(e, v),
        &|e, w, v| m.endpoint_hessian(e, w, v),
    );
    let families = [
        (
            point,
            &z[..],
            d.point_outputs(),
            m.point_jacobian_pattern(),
            m.point_hessian_pattern(),
        ),
        (
            end,
            &e[..],
            d.endpoint_outputs(),
            m.endpoint_jacobian_pattern(),
            m.endpoint_hessian_pattern(),
        ),
    ];
    for ((f, jac, hess), x, nout, jp, hp) in families {
        let n = x.len();
        let mut jv = vec![0.0; jp.nnz()];
        jac(x, &mut jv);
        let jd = jp.to_dense(&jv);
        let weights: Vec<f64> = (0..nout).map(|k| 0.5 + k as f64).collect();
        let mut hv = vec![0.0; hp.nnz()];
        hess(x, &weights, &mut hv);
        let hd = hp.to_dense(&hv);
        for c in 0..n {
            let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
            xp[c] += h;
            xm[c] -= h;
            let (mut fp, mut fm) = (vec![0.0; nout], vec![0.0; nout]);
            f(&xp, &mut fp);
            f(&xm, &mut fm);
            for r in 0..nout {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                assert!(
                    (jd[r][c] - fd).abs() < 1e-6,
                    "jacobian ({r},{c}): {} vs {fd}",
                    jd[r][c]
                );
            }
            // the weighted Hessian's column c from differences of the Jacobian
            let (mut jpv, mut jmv) = (vec![0.0; jp.nnz()], vec![0.0; jp.nnz()]);
            jac(&xp, &mut jpv);
            jac(&xm, &mut jmv);
            let (jpd, jmd) = (jp.to_dense(&jpv), jp.to_dense(&jmv));
            for r in c..n {
                let fd: f64 = (0..nout)
                    .map(|k| weights[k] * (jpd[k][r] - jmd[k][r]) / (2.0 * h))
                    .sum();
                assert!(
                    (hd[r][c] - fd).abs() < 1e-5,
                    "hessian ({r},{c}): {} vs {fd}",
                    hd[r][c]
                );
            }
        }
    }
}

#[test]
fn an_incomplete_rust_model_is_an_error() {
    let no_dynamics = ModelBuilder::new("m").state("x", -1.0, 1.0).build();
    assert!(no_dynamics.is_err());
    let short = ModelBuilder::new("m")
        .state("x", -1.0, 1.0)
        .state("y", -1.0, 1.0)
        .dynamics(|p| vec![p["y"]])
        .running_cost(|p| p["x"] * p["x"])
        .build();
    let msg = short.err().unwrap().to_string();
    assert!(msg.contains("1 derivatives for 2 states"), "{msg}");
}

#[test]
fn the_facade_solves_a_file_to_the_same_answer_as_the_command_line() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/double_integrator_time.ocp"
    );
    let model = ocp::compile_file(path).unwrap();
    let s = Solver::for_model(&model)
        .solve(&model, &Guess::Auto)
        .unwrap();
    let cli = common::solve_json(&["models/double_integrator_time.ocp"]);
    assert_eq!(cli["status"], s.status().to_string());
    let tf = s.static_value("tf").unwrap();
    let cli_tf = cli["statics"]["tf"].as_f64().unwrap();
    assert!((tf - cli_tf).abs() <= 1e-12 * tf.abs(), "{tf} vs {cli_tf}");
    // from rest at x = 1 to rest at 0 with |u| <= 1: tf = 2 sqrt(1) = 2
    assert!((tf - 2.0).abs() < 1e-4, "tf = {tf}");
    assert!(s.verification.is_some());
}

#[test]
fn the_plane_plot_shades_only_constraints_on_the_plane() {
    // a disc to avoid, and a constraint on the controls alone that the
    // plane plot must not draw (it used to shade the whole plane)
    let text = "time t in [0, tf];\nvariables { tf in [0.5, 20]; }\nstates { x in [-1, 11]; y in [-3, 3]; }\ncontrols { ux in [-1, 1]; uy in [-1, 1]; }\ndynamics { der(x) = ux; der(y) = uy; }\npath { disc: (x - 5)^2 + y^2 >= 1; speed: ux^2 + uy^2 <= 1.5; }\ninitial { x = 0; y = 0.1; }\nfinal { x = 10; y = 0.1; }\nminimize tf;\n";
    let model = ocp::compile_str("plane.ocp", text).unwrap();
    let settings = Settings {
        nodes: 20,
        ..Settings::default()
    };
    let s = Solver::new(settings).solve(&model, &Guess::Linear).unwrap();
    let d = ocp::report::dense(s.last(), 50);
    let svg = ocp::report::trajectory_svg(&model, s.last(), &d).unwrap();
    let fill = svg
        .split("<path fill=\"#f0c0c0\"")
        .nth(1)
        .and_then(|p| p.split(" d=\"").nth(1))
        .map(|p| p.split('"').next().unwrap().to_string())
        .unwrap();
    // the disc's cells only: a small share of the 120 x 120 cells
    let cells = fill.matches('M').count();
    assert!(cells > 20 && cells < 1000, "{cells} shaded cells");
}
