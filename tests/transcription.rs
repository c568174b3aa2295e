//! The transcription of the models in `models/`: sizes, and the full NLP
//! Jacobian and Hessian against finite differences at a random point.

use ocp::core::nlp::Nlp;
use ocp::core::seed::default_guess;
use ocp::core::transcription::{Gpm, GpmSettings, Mesh};
use ocp::core::OcpModel;

#[path = "../ocp-core/tests/gpm_rust_model.rs"]
#[allow(dead_code)]
mod rust_model;

fn model(name: &str) -> ocp::dsl::CompiledModel {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(name);
    ocp::dsl::compile_file(&p, &[]).unwrap().model
}

#[test]
fn auv_nlp_sizes_at_50_nodes() {
    let m = model("auv.ocp");
    let gpm = Gpm::try_new(&m, Mesh::single(50), &GpmSettings::default()).unwrap();
    // X0 (6) + 50 x (6 states + 3 controls) + Xf (6) + tf
    assert_eq!(gpm.n(), 6 + 50 * 9 + 6 + 1);
    // 50 x (6 defects + 16 obstacle constraints) + 6 quadrature rows
    assert_eq!(gpm.m(), 50 * 22 + 6);
    let (cl, cu) = gpm.constraint_bounds();
    let eq = cl.iter().zip(cu).filter(|(a, b)| a == b).count();
    assert_eq!(eq, 50 * 6 + 6);
    // fixed initial and final states are variable bounds
    let (xl, xu) = gpm.variable_bounds();
    let fixed = xl.iter().zip(xu).filter(|(a, b)| a == b).count();
    assert_eq!(fixed, 12);
    eprintln!(
        "AUV at 50 LG points: {} variables, {} equality rows, {} inequality rows, {} Jacobian nonzeros, {} Hessian elements",
        gpm.n(),
        eq,
        gpm.m() - eq,
        gpm.jacobian_structure().len(),
        gpm.hessian_elements().len()
    );
}

fn random_point(gpm: &Gpm, seed: u64) -> Vec<f64> {
    let (xl, xu) = gpm.variable_bounds();
    let mut s = seed;
    (0..gpm.n())
        .map(|j| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let r = (s % 10_000) as f64 / 10_000.0;
            let (lo, hi) = (xl[j].max(-2.0), xu[j].min(2.0));
            if lo < hi {
                lo + (hi - lo) * r
            } else {
                xl[j].max(-2.0 - r).min(xu[j])
            }
        })
        .collect()
}

#[test]
fn full_nlp_derivatives_match_finite_differences() {
    for (name, mesh) in [
        ("auv.ocp", Mesh::single(8)),
        ("auv.ocp", Mesh::uniform(2, 4)),
        ("brachistochrone.ocp", Mesh::single(6)),
        ("goddard.ocp", Mesh::uniform(2, 5)),
        // integrals (their own NLP variables and rows) and a maximized Mayer term
        ("hypersensitive_linear.ocp", Mesh::uniform(2, 4)),
        ("bryson_denham.ocp", Mesh::single(6)),
        ("orbit_raising.ocp", Mesh::uniform(2, 3)),
    ] {
        let m = model(name);
        let mut gpm = Gpm::try_new(&m, mesh, &GpmSettings::default()).unwrap();
        let x0 = gpm.initial_point(&default_guess(&m)).unwrap();
        gpm.scale_rows_at(&x0);
        let x = random_point(&gpm, 99);
        rust_model::fd_check(&gpm, &x, 2e-6);
        let _ = m.info();
    }
}
