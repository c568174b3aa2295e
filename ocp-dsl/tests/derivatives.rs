//! Compiled Jacobians and Hessians against central finite differences at
//! random points, for every model file; and the AUV's compiled dynamics
//! and path constraints against a hand-written Rust evaluation.

mod common;
use common::{model_files, Rng};
use ocp_core::problem::VariableInfo;
use ocp_core::OcpModel;

fn sample(v: &VariableInfo, rng: &mut Rng) -> f64 {
    let (lo, hi) = (v.lower.max(-5.0), v.upper.min(5.0));
    if lo < hi {
        rng.range(lo, hi)
    } else if v.lower.is_finite() && v.upper.is_finite() {
        v.lower
    } else if v.lower.is_finite() {
        v.lower + rng.range(0.1, 2.0)
    } else {
        v.upper - rng.range(0.1, 2.0)
    }
}

/// Whether a family's values are all finite at `z`.
fn finite_at(z: &[f64], n_out: usize, f: impl Fn(&[f64], &mut [f64])) -> bool {
    let mut out = vec![0.0; n_out];
    f(z, &mut out);
    out.iter().all(|v| v.is_finite())
}

/// Points of the point and endpoint families a little off the model's
/// default guess, for a model whose functions are not finite in the box
/// the random points come from (a rocket's atmosphere at a radius of a
/// few metres overflows): the guess is where the solver evaluates them.
fn near_guess(m: &dyn OcpModel, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let g = ocp_core::seed::default_guess(m);
    let (t0, tf) = g.times(m);
    let off = |v: f64, rng: &mut Rng| v + 1e-3 * (1.0 + v.abs()) * rng.range(-1.0, 1.0);
    let tau = rng.range(0.05, 0.95);
    let (x, u) = (g.trajectory)(tau);
    let mut z: Vec<f64> = x
        .iter()
        .chain(&u)
        .chain(&g.statics)
        .map(|&v| off(v, rng))
        .collect();
    z.push(t0 + tau * (tf - t0));
    let (x0, _) = (g.trajectory)(0.0);
    let (xf, _) = (g.trajectory)(1.0);
    let n_int = m.info().dims().n_integral;
    let mut e: Vec<f64> = x0
        .iter()
        .chain(&xf)
        .chain(&g.statics)
        .map(|&v| off(v, rng))
        .collect();
    e.extend((0..n_int).map(|_| rng.range(-2.0, 2.0)));
    (z, e)
}

type Eval<'a> = Box<dyn Fn(&[f64], &mut [f64]) + 'a>;
type WeightedEval<'a> = &'a dyn Fn(&[f64], &[f64], &mut [f64]);

/// Checks one function family at `z`: the Jacobian by central differences
/// of the values, the Hessian of `w . out` by central differences of the Jacobian.
fn check_family(
    name: &str,
    z: &[f64],
    n_out: usize,
    value: Eval,
    jac: Eval,
    jac_pattern: &ocp_core::problem::SparsityPattern,
    hess: WeightedEval,
    hess_pattern: &ocp_core::problem::SparsityPattern,
    rng: &mut Rng,
) {
    let n = z.len();
    let mut j = vec![0.0; jac_pattern.nnz()];
    jac(z, &mut j);
    let jd = jac_pattern.to_dense(&j);
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()));
    // central differences at steps h and h/2, extrapolated (Richardson) to
    // cancel the h^2 term: the exponential atmospheres (Goddard's) have
    // fourth derivatives large enough for plain central differences at a
    // step that rounding allows to miss by more than the tolerance
    let central = |f: &dyn Fn(&[f64]) -> Vec<f64>, c: usize, h: f64| -> Vec<f64> {
        let at = |h: f64| {
            let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
            zp[c] += h;
            zm[c] -= h;
            let (fp, fm) = (f(&zp), f(&zm));
            fp.iter()
                .zip(&fm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect::<Vec<f64>>()
        };
        let (d1, d2) = (at(h), at(0.5 * h));
        d1.iter()
            .zip(&d2)
            .map(|(a, b)| (4.0 * b - a) / 3.0)
            .collect()
    };
    let values = |zz: &[f64]| {
        let mut f = vec![0.0; n_out];
        value(zz, &mut f);
        f
    };
    for c in 0..n {
        let d = central(&values, c, 1e-6 * (1.0 + z[c].abs()));
        for r in 0..n_out {
            let fd = d[r];
            assert!(
                close(jd[r][c], fd, 1e-6),
                "{name}: d out[{r}] / d in[{c}] = {} but finite differences give {fd} at {z:?}",
                jd[r][c]
            );
        }
    }
    // Hessian of the weighted sum
    let w: Vec<f64> = (0..n_out).map(|_| rng.range(-1.0, 1.0)).collect();
    let mut hv = vec![0.0; hess_pattern.nnz()];
    hess(z, &w, &mut hv);
    let hd = hess_pattern.to_dense(&hv);
    let grad = |zz: &[f64]| -> Vec<f64> {
        let mut jj = vec![0.0; jac_pattern.nnz()];
        jac(zz, &mut jj);
        let mut g = vec![0.0; n];
        for (&(r, c), v) in jac_pattern.entries.iter().zip(&jj) {
            g[c] += w[r] * v;
        }
        g
    };
    for c in 0..n {
        let d = central(&grad, c, 1e-5 * (1.0 + z[c].abs()));
        for r in c..n {
            let fd = d[r];
            assert!(
                close(hd[r][c], fd, 1e-6),
                "{name}: Hessian[{r}][{c}] = {} but finite differences give {fd} at {z:?}",
                hd[r][c]
            );
        }
    }
    // the pattern is lower-triangular
    assert!(hess_pattern.entries.iter().all(|&(r, c)| r >= c));
}

/// A model wider than the evaluator's single-pass sizes: 12 states and 6
/// controls that all enter nonlinearly (more than 16 Jacobian inputs and
/// more than 8 Hessian inputs), so the chunked paths are exercised too.
fn wide_model() -> String {
    let n = 12;
    let mut s = String::from("time t in [0, tf];\nvariables { tf in [1, 3]; }\nstates { ");
    for i in 1..=n {
        s.push_str(&format!("x{i} in [-2, 2]; "));
    }
    s.push_str("}\ncontrols { u1; u2; u3; u4; u5; u6; }\ndynamics {\n");
    for i in 1..=n {
        let j = i % n + 1;
        let k = (i - 1) % 6 + 1;
        s.push_str(&format!("  der(x{i}) = x{j}*sin(x{i}) + u{k}^2*x{i} + exp(0.1*t*x{j}) - atan2(x{i}, 1 + x{j}^2);\n"));
    }
    s.push_str("}\npath { for i in 1..6 { p[i]: -1 <= x1*x2 + u1*u2 - 0.1*i <= 5; } }\n");
    s.push_str("boundary { b: x1(tf)*x2(t0) + hypot(x3(tf), x4(tf)) <= 3; }\n");
    s.push_str(
        "minimize tf*x5(tf)^2 + integral(u1^2 + u2*x6 + sqrt(1 + x7^2)) + x8(tf)*x9(tf)*x10(tf);\n",
    );
    s
}

/// Tables in the dynamics, the path, the objective and at an endpoint, with
/// sampled points beyond the data (the straight-line extension) and a
/// two-variable table given as scrambled rows.
const TABLES_MODEL: &str = "
table aero(m, cd, cl) { (0, 0.02, 0.1), (0.5, 0.025, 0.3), (0.9, 0.05, 0.5), (1.2, 0.04, 0.45), (2, 0.03, 0.3), }
table thrust(m, h, f) { (1, 0, 2), (0, 0, 1), (2, 1, 0.5), (0, 1, 3), (2, 0, 1.5), (1, 1, -1), }
time t in [0, tf];
variables { tf in [1, 3]; }
states { x1 in [-1, 3]; x2 in [-1, 3]; x3 in [-1, 3]; x4 in [-1, 3]; }
controls { u in [-2, 2]; }
dynamics {
    der(x1) = spline(aero.m, aero.cd, x1*u)*x2 + spline2(thrust.m, thrust.h, thrust.f, x1, x2*u);
    der(x2) = spline2([0, 1, 2], [0, 1], [1, 2, 0, 1, 3, -1], u, x2)^2 - x1;
    # second derivatives that only the splines themselves give
    der(x3) = spline2([0, 1, 2], [0, 1], [1, 2, 0, 1, 3, -1], x3, x4);
    der(x4) = spline(aero.m, aero.cl, tf);
}
path { spline(aero.m, aero.cl, x2) + u*x1 <= 4; }
minimize spline(aero.m, aero.cd, x1(tf))*tf + integral(spline2(thrust.m, thrust.h, thrust.f, u, x1)*u^2);
";

#[test]
fn jacobians_and_hessians_match_finite_differences_for_every_model() {
    let mut rng = Rng::new(7);
    let files = model_files();
    assert!(files.len() >= 3);
    let wide = ocp_dsl::compile_str("wide.ocp", &wide_model(), &[]).unwrap();
    let tables = ocp_dsl::compile_str("tables.ocp", TABLES_MODEL, &[]).unwrap();
    let mut compiled: Vec<(String, ocp_dsl::Compiled)> =
        vec![("wide.ocp".into(), wide), ("tables.ocp".into(), tables)];
    for f in files {
        let c = ocp_dsl::compile_file(&f, &[]).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        compiled.push((f.display().to_string(), c));
    }
    for (f, c) in &compiled {
        let m = &c.model;
        let info = m.info();
        let d = info.dims();
        for trial in 0..5 {
            let mut z: Vec<f64> = info.states.iter().map(|v| sample(v, &mut rng)).collect();
            z.extend(info.controls.iter().map(|v| sample(v, &mut rng)));
            z.extend(info.statics.iter().map(|v| sample(v, &mut rng)));
            z.push(rng.range(0.0, 1.0));
            if !finite_at(&z, d.point_outputs(), |z, o| m.point(z, o)) {
                z = near_guess(m, &mut rng).0;
            }
            let name = format!("{f} point family, trial {trial}");
            check_family(
                &name,
                &z,
                d.point_outputs(),
                Box::new(|z, o| m.point(z, o)),
                Box::new(|z, v| m.point_jacobian(z, v)),
                m.point_jacobian_pattern(),
                &|z, w, v| m.point_hessian(z, w, v),
                m.point_hessian_pattern(),
                &mut rng,
            );
            let mut e: Vec<f64> = info.states.iter().map(|v| sample(v, &mut rng)).collect();
            e.extend(info.states.iter().map(|v| sample(v, &mut rng)));
            e.extend(info.statics.iter().map(|v| sample(v, &mut rng)));
            e.extend((0..d.n_integral).map(|_| rng.range(-2.0, 2.0)));
            if !finite_at(&e, d.endpoint_outputs(), |z, o| m.endpoint(z, o)) {
                e = near_guess(m, &mut rng).1;
            }
            let name = format!("{f} endpoint family, trial {trial}");
            check_family(
                &name,
                &e,
                d.endpoint_outputs(),
                Box::new(|z, o| m.endpoint(z, o)),
                Box::new(|z, v| m.endpoint_jacobian(z, v)),
                m.endpoint_jacobian_pattern(),
                &|z, w, v| m.endpoint_hessian(z, w, v),
                m.endpoint_hessian_pattern(),
                &mut rng,
            );
        }
    }
}

/// The AUV of `auv-reference.md`, written by hand.
fn auv_reference(z: &[f64]) -> Vec<f64> {
    let (px, py, psi, vx, vy, rz) = (z[0], z[1], z[2], z[3], z[4], z[5]);
    let (tu, tv, tr) = (z[6], z[7], z[8]);
    let (mu, mv, mr) = (215.0, 265.0, 80.0);
    let mut out = vec![
        vx * psi.cos() - vy * psi.sin(),
        vx * psi.sin() + vy * psi.cos(),
        rz,
        (mv * vy * rz + (-70.0 - 100.0 * vx.abs()) * vx + tu) / mu,
        (-mu * vx * rz + (-100.0 - 200.0 * vy.abs()) * vy + tv) / mv,
        ((mu - mv) * vx * vy + (-50.0 - 100.0 * rz.abs()) * rz + tr) / mr,
    ];
    let obs = [
        (5.0, 5.0, 1.0, 1.0, 2),
        (8.0, 13.0, 4.0, 2.0, 6),
        (18.0, 12.0, 2.0, 4.0, 6),
        (20.0, 20.0, 1.0, 1.0, 2),
    ];
    let (l1, l2, d) = (0.8, 0.2, 0.2);
    let corners = [
        (l1, d / 2.0),
        (l1, -d / 2.0),
        (-l2, -d / 2.0),
        (-l2, d / 2.0),
    ];
    for &(a, b, rx, ry, p) in &obs {
        for &(dl, dw) in &corners {
            let x = px + dl * psi.cos() - dw * psi.sin();
            let y = py + dl * psi.sin() + dw * psi.cos();
            let s = ((x - a) / rx).abs().powi(p) + ((y - b) / ry).abs().powi(p);
            out.push(s.powf(1.0 / p as f64) - 1.0);
        }
    }
    out
}

#[test]
fn auv_compiled_values_equal_a_hand_written_evaluation() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/auv.ocp");
    let c = ocp_dsl::compile_file(&path, &[]).unwrap();
    let m = &c.model;
    assert_eq!(m.info().path.len(), 16);
    assert_eq!(m.info().path[4].name, "clear[2,1]");
    let mut rng = Rng::new(11);
    for _ in 0..200 {
        let z = vec![
            rng.range(0.0, 30.0),
            rng.range(0.0, 30.0),
            rng.range(-3.1, 3.1),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-0.5, 0.5),
            rng.range(-53.0, 74.0),
            rng.range(-53.0, 74.0),
            rng.range(-53.0, 74.0),
            rng.range(1.0, 500.0),
            rng.range(0.0, 100.0),
        ];
        let mut out = vec![0.0; 22];
        m.point(&z, &mut out);
        let want = auv_reference(&z);
        for (k, (a, b)) in out.iter().zip(&want).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "output {k}: compiled {a}, by hand {b}"
            );
        }
        // the objective is tf
        let mut e = vec![0.0; 13];
        e[12] = z[9];
        let mut obj = vec![0.0; 1];
        m.endpoint(&e, &mut obj);
        assert_eq!(obj[0], z[9]);
    }
}

#[test]
fn path_constraints_at_many_points_equal_one_point_at_a_time_for_every_model() {
    // the seeder's batched evaluation against `path` (and `point`) at
    // points in and beyond the bounds, with zeros, negative zeros and
    // non-finite values mixed in: equal to the bit, NaN where NaN
    let mut rng = Rng::new(11);
    // every kind of instruction in path constraints (the model files use few)
    let ops = "time t in [0, 1];\nstates { x; y; w; }\ncontrols { u; }\n\
        dynamics { der(x) = u; der(y) = x; der(w) = y; }\n\
        path {\n\
          a: if(x < y and w >= 0 or u == 1, sin(x)*cos(y), tan(w) - abs(u)) >= -5;\n\
          b: min(x, y) + max(w, u) + sign(x - u) + atan2(y, x) + hypot(w, u) <= 9;\n\
          c: exp(x/10) + log(abs(y) + 1) + log10(abs(w) + 2) + sqrt(abs(u)) >= 0;\n\
          d: x^-3 + abs(y)^2.5 + abs(w)^u + x^7 + y^-1 + w^2 <= 1e9;\n\
          e: asin(x/50) + acos(y/50) + atan(w) + sinh(u/10) + cosh(x/10) + tanh(y) >= -9;\n\
          f: if(x != y and not (u > w), -x, x/y) + if(x <= 0, 1, 2) >= -1e9;\n\
        }\nminimize integral(u^2);\n";
    let mut compiled = vec![
        ocp_dsl::compile_str("wide.ocp", &wide_model(), &[]).unwrap(),
        ocp_dsl::compile_str("ops.ocp", ops, &[]).unwrap_or_else(|e| panic!("{e}")),
    ];
    for f in model_files() {
        compiled.push(ocp_dsl::compile_file(&f, &[]).unwrap());
    }
    let specials = [0.0, -0.0, f64::NAN, f64::INFINITY, -1e300, 1e-300];
    for c in &compiled {
        let m = &c.model;
        let d = m.info().dims();
        let (ni, np) = (d.point_inputs(), d.n_path);
        let npts = 37;
        let zs: Vec<f64> = (0..npts * ni)
            .map(|k| {
                if k % 17 == 5 {
                    specials[(k / 17) % specials.len()]
                } else {
                    rng.range(-40.0, 40.0)
                }
            })
            .collect();
        let mut batch = vec![0.0; npts * np];
        m.path_batch(&zs, &mut batch);
        let mut one = vec![0.0; np];
        let mut all = vec![0.0; d.point_outputs()];
        for k in 0..npts {
            let z = &zs[k * ni..(k + 1) * ni];
            m.path(z, &mut one);
            m.point(z, &mut all);
            for p in 0..np {
                let b = batch[k * np + p];
                for (what, v) in [("path", one[p]), ("point", all[d.nx + p])] {
                    assert!(
                        b.to_bits() == v.to_bits() || (b.is_nan() && v.is_nan()),
                        "{}: point {k}, constraint {p}: batch {b:e}, {what} {v:e}",
                        m.info().name
                    );
                }
            }
        }
    }
}
