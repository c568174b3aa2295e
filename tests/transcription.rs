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

#[test]
fn a_path_constraint_backed_off_on_an_interval_is_tightened_at_its_nodes_only() {
    // the AUV's obstacles on two intervals of 6 points; the refinement's
    // back-off of clear[1,1] (constraint 0, gap >= 0) on the second
    // interval raises the lower bound of its 6 rows there and of no other
    let m = model("auv.ocp");
    let bounds = |b: f64| {
        let mut mesh = Mesh::uniform(2, 6);
        mesh.intervals[1].backoff = vec![b];
        let gpm = Gpm::try_new(&m, mesh, &GpmSettings::default()).unwrap();
        let (cl, cu) = gpm.constraint_bounds();
        let names: Vec<String> = (0..gpm.m()).map(|i| gpm.constraint_name(i)).collect();
        (cl.to_vec(), cu.to_vec(), names)
    };
    let (cl0, cu0, names) = bounds(0.0);
    let (cl1, cu1, _) = bounds(0.25);
    let (cl2, _, _) = bounds(0.5);
    let changed: Vec<usize> = (0..cl0.len()).filter(|&i| cl1[i] != cl0[i]).collect();
    assert_eq!(
        changed.len(),
        6,
        "{:?}",
        changed.iter().map(|&i| &names[i]).collect::<Vec<_>>()
    );
    for &i in &changed {
        assert!(names[i].starts_with("clear[1,1]"), "{}", names[i]);
        assert_eq!(cl0[i], 0.0);
        // the scaled bound is the back-off times the row's scale: twice
        // the back-off, twice the bound
        assert!(cl1[i] > 0.0 && (cl2[i] / cl1[i] - 2.0).abs() < 1e-12);
        assert!(cu1[i].is_infinite());
    }
    assert_eq!(cu0, cu1);
    let first_interval = changed
        .iter()
        .filter(|&&i| names[i].contains("interval 0"))
        .count();
    assert_eq!(first_interval, 0);
}

#[test]
fn a_state_backed_off_on_an_interval_has_tighter_bounds_at_its_nodes_only() {
    // rz in [-pi/6, pi/6] backed off by 0.1 on the first of two intervals:
    // its variables there (not the fixed initial one) get [-pi/6 + 0.1,
    // pi/6 - 0.1] (scaled alike), every other variable keeps its bounds
    let m = model("auv.ocp");
    let bounds = |b: f64| {
        let mut mesh = Mesh::uniform(2, 6);
        mesh.intervals[0].state_backoff = vec![0.0, 0.0, 0.0, 0.0, 0.0, b];
        let gpm = Gpm::try_new(&m, mesh, &GpmSettings::default()).unwrap();
        let (xl, xu) = gpm.variable_bounds();
        let names: Vec<String> = (0..gpm.n()).map(|j| gpm.variable_name(j)).collect();
        (xl.to_vec(), xu.to_vec(), names)
    };
    let (xl0, xu0, names) = bounds(0.0);
    let (xl1, xu1, _) = bounds(0.1);
    let changed: Vec<usize> = (0..xl0.len()).filter(|&j| xl1[j] != xl0[j]).collect();
    let hi_changed: Vec<usize> = (0..xu0.len()).filter(|&j| xu1[j] != xu0[j]).collect();
    assert_eq!(changed, hi_changed);
    // 6 LG points and the interval's start, less the fixed initial state
    assert_eq!(
        changed.len(),
        6,
        "{:?}",
        changed.iter().map(|&j| &names[j]).collect::<Vec<_>>()
    );
    let pi6 = std::f64::consts::PI / 6.0;
    for &j in &changed {
        assert!(names[j].starts_with("rz"), "{}", names[j]);
        // scaled by the same factor as the unchanged bound
        let s = xu0[j] / pi6;
        assert!(
            (xl1[j] - (-pi6 + 0.1) * s).abs() < 1e-12 && (xu1[j] - (pi6 - 0.1) * s).abs() < 1e-12
        );
    }
}

#[test]
fn the_control_penalty_is_eps_times_the_mean_square_of_the_normalized_controls() {
    // with every control at its upper bound each normalized control is 1
    // at every node, so the mean over time of their squares sums to the
    // number of controls (3 for the AUV): the penalty is 3 eps, on any mesh;
    // at the middle of the bounds it is 0
    let m = model("auv.ocp");
    for mesh in [Mesh::single(7), Mesh::uniform(3, 4)] {
        let settings = GpmSettings {
            control_penalty: 0.25,
            ..GpmSettings::default()
        };
        let gpm = Gpm::try_new(&m, mesh, &settings).unwrap();
        let x0 = gpm.unscale(&gpm.initial_point(&default_guess(&m)).unwrap());
        let info = m.info();
        let l = &gpm.layout;
        let at = |pick: &dyn Fn(f64, f64) -> f64| {
            let mut x = x0.clone();
            for k in 0..gpm.mesh.intervals.len() {
                for i in 1..=gpm.mesh.intervals[k].points {
                    for (c, v) in info.controls.iter().enumerate() {
                        x[l.control(k, i, c)] = pick(v.lower, v.upper);
                    }
                }
            }
            x
        };
        let top = at(&|_, hi| hi);
        assert!((gpm.penalty_unscaled(&top) - 0.75).abs() < 1e-12);
        let mid = at(&|lo, hi| 0.5 * (lo + hi));
        assert!(gpm.penalty_unscaled(&mid).abs() < 1e-15);
        // the NLP's objective is the model's plus the penalty
        let f = gpm.objective_unscaled(&top).unwrap();
        let j = gpm.model_objective_unscaled(&top).unwrap();
        assert!((f - j - 0.75).abs() < 1e-12);
    }
}

#[test]
fn derivatives_with_the_control_penalty_match_finite_differences() {
    for (name, mesh) in [
        ("auv.ocp", Mesh::uniform(2, 4)),
        ("goddard.ocp", Mesh::uniform(2, 5)),
    ] {
        let m = model(name);
        let settings = GpmSettings {
            control_penalty: 0.3,
            ..GpmSettings::default()
        };
        let mut gpm = Gpm::try_new(&m, mesh, &settings).unwrap();
        let x0 = gpm.initial_point(&default_guess(&m)).unwrap();
        gpm.scale_rows_at(&x0);
        let x = random_point(&gpm, 7);
        rust_model::fd_check(&gpm, &x, 2e-6);
    }
}

/// A mesh of three intervals whose inner breaks are free.
fn free_break_mesh(points: &[usize]) -> Mesh {
    let mut mesh = Mesh::try_new(&[0.0, 0.3, 0.55, 1.0], points).unwrap();
    mesh.intervals[1].free_start = true;
    mesh.intervals[2].free_start = true;
    mesh
}

#[test]
fn derivatives_with_free_mesh_breaks_match_finite_differences() {
    // free tf with free breaks makes the node times and interval scales
    // bilinear; the time-varying model checks the chain through t too
    let timed = ocp::dsl::compile_str(
        "timed.ocp",
        "problem timed;\n time t in [0, tf];\n variables { tf in [0.5, 5]; }\n \
         states { x; v; }\n controls { u in [-1, 1]; }\n \
         dynamics { der(x) = v*cos(t); der(v) = u*t + sin(x*t); }\n \
         path { lim: x*t + u*u <= 3; }\n \
         initial { x = 1; v = 0; }\n final { x = 0; }\n \
         minimize tf + integral(u*u*t);\n",
        &[],
    )
    .unwrap()
    .model;
    let auv = model("auv.ocp");
    let fixed_end = model("bryson_denham.ocp");
    for (m, points) in [
        (&timed, [3, 2, 4]),
        (&auv, [2, 3, 2]),
        (&fixed_end, [3, 3, 2]),
    ] {
        let mut gpm = Gpm::try_new(m, free_break_mesh(&points), &GpmSettings::default()).unwrap();
        assert_eq!(gpm.n(), gpm.layout.breaks + 2);
        let x0 = gpm.initial_point(&default_guess(m)).unwrap();
        // the breaks start where the mesh has them, boxed about them
        assert_eq!(x0[gpm.layout.breaks..], [0.3, 0.55]);
        let (xl, xu) = gpm.variable_bounds();
        let b = gpm.layout.breaks;
        assert!((xl[b] - (0.3 - 0.45 * 0.3)).abs() < 1e-15);
        assert!((xu[b + 1] - (0.55 + 0.45 * 0.45)).abs() < 1e-15);
        gpm.scale_rows_at(&x0);
        let mut x = random_point(&gpm, 5);
        x[b] = 0.28;
        x[b + 1] = 0.61;
        rust_model::fd_check(&gpm, &x, 2e-6);
    }
}

#[test]
fn a_solution_on_free_breaks_is_read_on_the_mesh_it_solved_for() {
    let m = model("double_integrator_time.ocp");
    let gpm = Gpm::try_new(&m, free_break_mesh(&[3, 3, 3]), &GpmSettings::default()).unwrap();
    let mut x = gpm.initial_point(&default_guess(&m)).unwrap();
    let b = gpm.layout.breaks;
    x[b] = 0.25;
    x[b + 1] = 0.6;
    let (fixed, xf) = gpm.with_breaks_fixed(&x).unwrap();
    assert_eq!(fixed.n(), b);
    let starts: Vec<f64> = fixed.mesh.intervals.iter().map(|iv| iv.start).collect();
    assert_eq!(starts, [0.0, 0.25, 0.6]);
    assert!(fixed.mesh.intervals.iter().all(|iv| !iv.free_start));
    // the same constraints at the same point
    let (mut c1, mut c2) = (vec![0.0; gpm.m()], vec![0.0; fixed.m()]);
    gpm.constraints(&x, &mut c1).unwrap();
    fixed.constraints(&xf, &mut c2).unwrap();
    assert_eq!(c1, c2);
    // the solved mesh keeps the breaks free for the next solve
    let solved = gpm.solved_mesh(&gpm.unscale(&x));
    assert!(solved.intervals[1].free_start && solved.intervals[2].free_start);
    assert_eq!(solved.intervals[0].end, 0.25);
}

#[test]
fn multipliers_mapped_onto_the_same_mesh_come_back() {
    // a solution's costates and path multipliers, interpolated at the same
    // nodes and mapped back through the costate mapping, are its own
    // multipliers up to the interpolation of the costate at each
    // interval's end (linear between the nodes on either side: the
    // brachistochrone's costates are smooth)
    use ocp::core::observe::Silent;
    use ocp::core::sqp::{solve_from, SqpSettings, Start};
    let m = model("brachistochrone.ocp");
    let mut gpm = Gpm::try_new(&m, Mesh::uniform(3, 12), &GpmSettings::default()).unwrap();
    let x0 = gpm.initial_point(&default_guess(&m)).unwrap();
    gpm.scale_rows_at(&x0);
    let mut qp = ocp::core::qp::solver_for(ocp::core::settings::QpBackend::Ipm).unwrap();
    let r = solve_from(
        &gpm,
        &x0,
        Start::Estimated,
        &SqpSettings::default(),
        qp.as_mut(),
        &Silent,
    );
    assert!(r.status.is_success(), "{}", r.status);
    let mapped = gpm.multipliers_from(&gpm, (&r.x, &r.lambda), &r.x, 0.0);
    let big = r.lambda.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for (i, (a, b)) in mapped.iter().zip(&r.lambda).enumerate() {
        assert!(
            (a - b).abs() <= 1e-3 * big,
            "{}: mapped {a} against {b} (largest {big})",
            gpm.constraint_name(i)
        );
    }
}
