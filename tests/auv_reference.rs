//! The AUV transcription against an independent solver's answer on the same
//! problem (`tests/data/auv-ipopt-50.json`: CasADi + IPOPT, 50 LG points,
//! linear guess, a local optimum with tf = 54.26 s). A correct Gauss
//! transcription has defects and path violations of order 1e-9 there and
//! the same objective; the SQP started there stays at that optimum.

use ocp::core::nlp::Nlp;
use ocp::core::qp::backend;
use ocp::core::sqp::{solve, SqpSettings};
use ocp::core::transcription::{Gpm, GpmSettings, Mesh};

fn reference_point(gpm: &Gpm) -> (Vec<f64>, f64) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/auv-ipopt-50.json"
    ))
    .unwrap();
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    let l = &gpm.layout;
    let mut x = vec![0.0; l.n];
    for (c, nm) in ["px", "py", "psi", "vx", "vy", "rz"].iter().enumerate() {
        let v = j["states"][nm].as_array().unwrap();
        for (jj, vj) in v.iter().enumerate() {
            x[l.state(0, jj, c)] = vj.as_f64().unwrap();
        }
        x[l.final_state + c] = j["final_state"][nm].as_f64().unwrap();
    }
    for (c, nm) in ["Tu", "Tv", "Tr"].iter().enumerate() {
        for (i, v) in j["controls_at_lg_points"][nm]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            x[l.control(0, i + 1, c)] = v.as_f64().unwrap();
        }
    }
    let tf = j["tf"].as_f64().unwrap();
    x[l.static_var(0)] = tf;
    (x, tf)
}

#[test]
fn transcription_matches_the_independent_solution() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/auv.ocp");
    let m = ocp::dsl::compile_file(&path, &[]).unwrap().model;
    let mut gpm = Gpm::try_new(&m, Mesh::single(50), &GpmSettings::default()).unwrap();
    let (x, tf_ref) = reference_point(&gpm);
    // LG nodes of the file and ours agree
    let fr = gpm.node_fractions();
    assert!((fr[0] - (1.0 - 0.998_866_404_420_071) / 2.0).abs() < 1e-14);
    let mut c = vec![0.0; gpm.m()];
    gpm.constraints_unscaled(&x, &mut c).unwrap();
    let (cl, cu) = gpm.constraint_bounds();
    let worst = (0..gpm.m())
        .map(|i| ((cl[i] / gpm.row_scale[i] - c[i]).max(c[i] - cu[i] / gpm.row_scale[i])).max(0.0))
        .fold(0.0, f64::max);
    // IPOPT stopped at tol 1e-10 (relative); 1e-7 leaves room for its scaling
    assert!(
        worst < 1e-7,
        "largest violation at the reference: {worst:e}"
    );
    assert_eq!(gpm.objective_unscaled(&x).unwrap(), tf_ref);
    // the SQP from there converges to the same local optimum
    let xs = gpm.scale_point(&x);
    gpm.scale_rows_at(&xs);
    let settings = SqpSettings {
        ..SqpSettings::default()
    };
    let r = solve(&gpm, &xs, &settings, backend("clarabel").unwrap().as_mut());
    assert!(r.status.is_success(), "{}", r.status);
    let tf = gpm.unscale(&r.x)[gpm.layout.static_var(0)];
    assert!((tf - tf_ref).abs() < 1e-5 * tf_ref, "tf = {tf} vs {tf_ref}");
}
