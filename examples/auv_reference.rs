//! Checks the transcription against the independent IPOPT solution of the
//! AUV (`tests/data/auv-ipopt-50.json`) and runs the SQP from it.
use ocp::core::nlp::Nlp;
use ocp::core::transcription::{Gpm, GpmSettings, Mesh};

fn main() {
    let m = ocp::dsl::compile_file(std::path::Path::new("models/auv.ocp"), &[])
        .unwrap()
        .model;
    let text = std::fs::read_to_string("tests/data/auv-ipopt-50.json").unwrap();
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut gpm = Gpm::try_new(&m, Mesh::single(50), &GpmSettings::default()).unwrap();
    let l = gpm.layout.clone();
    let names = ["px", "py", "psi", "vx", "vy", "rz"];
    let mut x = vec![0.0; l.n];
    for (c, nm) in names.iter().enumerate() {
        let v = j["states"][nm].as_array().unwrap();
        for jj in 0..=50 {
            x[l.state(0, jj, c)] = v[jj].as_f64().unwrap();
        }
        x[l.final_state + c] = j["final_state"][nm].as_f64().unwrap();
    }
    for (c, nm) in ["Tu", "Tv", "Tr"].iter().enumerate() {
        let v = j["controls_at_lg_points"][nm].as_array().unwrap();
        for i in 1..=50 {
            x[l.control(0, i, c)] = v[i - 1].as_f64().unwrap();
        }
    }
    x[l.static_var(0)] = j["tf"].as_f64().unwrap();
    let mut c = vec![0.0; l.m];
    gpm.constraints_unscaled(&x, &mut c).unwrap();
    let (cl, cu) = gpm.constraint_bounds();
    let worst = (0..l.m)
        .map(|i| ((cl[i] / gpm.row_scale[i] - c[i]).max(c[i] - cu[i] / gpm.row_scale[i])).max(0.0))
        .fold(0.0, f64::max);
    println!(
        "reference: tf = {}, largest violation {worst:.3e}",
        x[l.static_var(0)]
    );
    let perturb: f64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    for (j, v) in x.iter_mut().enumerate() {
        *v *= 1.0 + perturb * (((j * 7919) % 17) as f64 / 8.0 - 1.0);
    }
    let xs = gpm.scale_point(&x);
    gpm.scale_rows_at(&xs);
    let name = std::env::args().nth(1).unwrap_or_else(|| "clarabel".into());
    let mut qp = ocp::core::qp::backend(&name).unwrap();
    let r = ocp::core::sqp::solve(
        &gpm,
        &xs,
        &ocp::core::sqp::SqpSettings::default(),
        qp.as_mut(),
    );
    println!("{} tf = {}", r.status, gpm.unscale(&r.x)[l.static_var(0)]);
}
