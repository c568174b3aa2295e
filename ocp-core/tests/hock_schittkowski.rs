//! Hock-Schittkowski problems with their published optima (Hock &
//! Schittkowski, "Test Examples for Nonlinear Programming Codes", 1981),
//! solved by the SQP with every QP backend. Derivatives come from
//! num-dual, independently of the solver.

use num_dual::{Dual64, DualNum, HyperDual64};
use ocp_core::nlp::DenseNlp;
use ocp_core::qp::{backend, backends};
use ocp_core::sqp::{solve, HessianMode, SqpSettings, SqpStatus};

type F<D> = fn(&[D]) -> D;
type C<D> = fn(&[D]) -> Vec<D>;

struct Hs {
    name: &'static str,
    x0: Vec<f64>,
    xl: Vec<f64>,
    xu: Vec<f64>,
    /// constraint bounds
    cl: Vec<f64>,
    cu: Vec<f64>,
    f1: F<Dual64>,
    f2: F<HyperDual64>,
    f0: F<f64>,
    c1: C<Dual64>,
    c2: C<HyperDual64>,
    c0: C<f64>,
    fstar: f64,
}

macro_rules! hs {
    ($name:expr, x0 = $x0:expr, xl = $xl:expr, xu = $xu:expr, cl = $cl:expr, cu = $cu:expr, fstar = $fs:expr,
     f = |$x:ident| $f:expr, c = |$y:ident| $c:expr) => {{
        fn f<D: DualNum<Primitive = f64> + Copy>($x: &[D]) -> D {
            $f
        }
        fn c<D: DualNum<Primitive = f64> + Copy>($y: &[D]) -> Vec<D> {
            $c
        }
        Hs {
            name: $name,
            x0: $x0,
            xl: $xl,
            xu: $xu,
            cl: $cl,
            cu: $cu,
            f1: f::<Dual64>,
            f2: f::<HyperDual64>,
            f0: f::<f64>,
            c1: c::<Dual64>,
            c2: c::<HyperDual64>,
            c0: c::<f64>,
            fstar: $fs,
        }
    }};
}

const INF: f64 = f64::INFINITY;

fn k<D: DualNum<Primitive = f64> + Copy>(v: f64) -> D {
    D::from(v)
}

fn problems() -> Vec<Hs> {
    let free = |n: usize| (vec![-INF; n], vec![INF; n]);
    let (l2, u2) = free(2);
    let (l4, u4) = free(4);
    let (l7, u7) = free(7);
    vec![
        hs!(
            "HS6",
            x0 = vec![-1.2, 1.0],
            xl = l2.clone(),
            xu = u2.clone(),
            cl = vec![0.0],
            cu = vec![0.0],
            fstar = 0.0,
            f = |x| (k::<D>(1.0) - x[0]).powi(2),
            c = |x| vec![(x[1] - x[0] * x[0]) * 10.0]
        ),
        hs!(
            "HS7",
            x0 = vec![2.0, 2.0],
            xl = l2.clone(),
            xu = u2.clone(),
            cl = vec![0.0],
            cu = vec![0.0],
            fstar = -3f64.sqrt(),
            f = |x| (x[0] * x[0] + 1.0).ln() - x[1],
            c = |x| vec![(x[0] * x[0] + 1.0).powi(2) + x[1] * x[1] - 4.0]
        ),
        hs!(
            "HS14",
            x0 = vec![2.0, 2.0],
            xl = l2.clone(),
            xu = u2.clone(),
            cl = vec![0.0, 0.0],
            cu = vec![0.0, INF],
            fstar = 9.0 - 2.875 * 7f64.sqrt(),
            f = |x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
            c = |x| vec![
                x[0] - x[1] * 2.0 + 1.0,
                -x[0] * x[0] / 4.0 - x[1] * x[1] + 1.0
            ]
        ),
        hs!(
            "HS21",
            x0 = vec![-1.0, -1.0],
            xl = vec![2.0, -50.0],
            xu = vec![50.0, 50.0],
            cl = vec![0.0],
            cu = vec![INF],
            fstar = -99.96,
            f = |x| x[0] * x[0] * 0.01 + x[1] * x[1] - 100.0,
            c = |x| vec![x[0] * 10.0 - x[1] - 10.0]
        ),
        hs!(
            "HS35",
            x0 = vec![0.5, 0.5, 0.5],
            xl = vec![0.0; 3],
            xu = vec![INF; 3],
            cl = vec![0.0],
            cu = vec![INF],
            fstar = 1.0 / 9.0,
            f = |x| k::<D>(9.0) - x[0] * 8.0 - x[1] * 6.0 - x[2] * 4.0
                + x[0] * x[0] * 2.0
                + x[1] * x[1] * 2.0
                + x[2] * x[2]
                + x[0] * x[1] * 2.0
                + x[0] * x[2] * 2.0,
            c = |x| vec![k::<D>(3.0) - x[0] - x[1] - x[2] * 2.0]
        ),
        hs!(
            "HS39",
            x0 = vec![2.0; 4],
            xl = l4.clone(),
            xu = u4.clone(),
            cl = vec![0.0, 0.0],
            cu = vec![0.0, 0.0],
            fstar = -1.0,
            f = |x| -x[0],
            c = |x| vec![
                x[1] - x[0].powi(3) - x[2] * x[2],
                x[0] * x[0] - x[1] - x[3] * x[3]
            ]
        ),
        hs!(
            "HS40",
            x0 = vec![0.8; 4],
            xl = l4.clone(),
            xu = u4.clone(),
            cl = vec![0.0; 3],
            cu = vec![0.0; 3],
            fstar = -0.25,
            f = |x| -(x[0] * x[1] * x[2] * x[3]),
            c = |x| vec![
                x[0].powi(3) + x[1] * x[1] - 1.0,
                x[0] * x[0] * x[3] - x[2],
                x[3] * x[3] - x[1]
            ]
        ),
        hs!(
            "HS43",
            x0 = vec![0.0; 4],
            xl = l4.clone(),
            xu = u4.clone(),
            cl = vec![0.0; 3],
            cu = vec![INF; 3],
            fstar = -44.0,
            f = |x| x[0] * x[0] + x[1] * x[1] + x[2] * x[2] * 2.0 + x[3] * x[3]
                - x[0] * 5.0
                - x[1] * 5.0
                - x[2] * 21.0
                + x[3] * 7.0,
            c = |x| vec![
                k::<D>(8.0) - x[0] * x[0] - x[1] * x[1] - x[2] * x[2] - x[3] * x[3] - x[0] + x[1]
                    - x[2]
                    + x[3],
                k::<D>(10.0) - x[0] * x[0] - x[1] * x[1] * 2.0 - x[2] * x[2] - x[3] * x[3] * 2.0
                    + x[0]
                    + x[3],
                k::<D>(5.0) - x[0] * x[0] * 2.0 - x[1] * x[1] - x[2] * x[2] - x[0] * 2.0
                    + x[1]
                    + x[3],
            ]
        ),
        hs!(
            "HS65",
            x0 = vec![-5.0, 5.0, 0.0],
            xl = vec![-4.5, -4.5, -5.0],
            xu = vec![4.5, 4.5, 5.0],
            cl = vec![0.0],
            cu = vec![INF],
            fstar = 0.953_528_856_7,
            f = |x| (x[0] - x[1]).powi(2)
                + (x[0] + x[1] - 10.0).powi(2) / 9.0
                + (x[2] - 5.0).powi(2),
            c = |x| vec![k::<D>(48.0) - x[0] * x[0] - x[1] * x[1] - x[2] * x[2]]
        ),
        hs!(
            "HS71",
            x0 = vec![1.0, 5.0, 5.0, 1.0],
            xl = vec![1.0; 4],
            xu = vec![5.0; 4],
            cl = vec![0.0, 0.0],
            cu = vec![INF, 0.0],
            fstar = 17.014_017_3,
            f = |x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
            c = |x| vec![
                x[0] * x[1] * x[2] * x[3] - 25.0,
                x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3] - 40.0
            ]
        ),
        hs!(
            "HS76",
            x0 = vec![0.5; 4],
            xl = vec![0.0; 4],
            xu = vec![INF; 4],
            cl = vec![0.0; 3],
            cu = vec![INF; 3],
            fstar = -103.0 / 22.0,
            f = |x| x[0] * x[0] + x[1] * x[1] * 0.5 + x[2] * x[2] + x[3] * x[3] * 0.5 - x[0] * x[2]
                + x[2] * x[3]
                - x[0]
                - x[1] * 3.0
                + x[2]
                - x[3],
            c = |x| vec![
                k::<D>(5.0) - x[0] - x[1] * 2.0 - x[2] - x[3],
                k::<D>(4.0) - x[0] * 3.0 - x[1] - x[2] * 2.0 + x[3],
                x[1] + x[2] * 4.0 - 1.5,
            ]
        ),
        hs!(
            "HS100",
            x0 = vec![1.0, 2.0, 0.0, 4.0, 0.0, 1.0, 1.0],
            xl = l7.clone(),
            xu = u7.clone(),
            cl = vec![0.0; 4],
            cu = vec![INF; 4],
            fstar = 680.630_057_3,
            f = |x| (x[0] - 10.0).powi(2)
                + (x[1] - 12.0).powi(2) * 5.0
                + x[2].powi(4)
                + (x[3] - 11.0).powi(2) * 3.0
                + x[4].powi(6) * 10.0
                + x[5] * x[5] * 7.0
                + x[6].powi(4)
                - x[5] * x[6] * 4.0
                - x[5] * 10.0
                - x[6] * 8.0,
            c = |x| vec![
                k::<D>(127.0)
                    - x[0] * x[0] * 2.0
                    - x[1].powi(4) * 3.0
                    - x[2]
                    - x[3] * x[3] * 4.0
                    - x[4] * 5.0,
                k::<D>(282.0) - x[0] * 7.0 - x[1] * 3.0 - x[2] * x[2] * 10.0 - x[3] + x[4],
                k::<D>(196.0) - x[0] * 23.0 - x[1] * x[1] - x[5] * x[5] * 6.0 + x[6] * 8.0,
                -(x[0] * x[0] * 4.0) - x[1] * x[1] + x[0] * x[1] * 3.0
                    - x[2] * x[2] * 2.0
                    - x[5] * 5.0
                    + x[6] * 11.0,
            ]
        ),
    ]
}

fn to_nlp(p: &Hs) -> DenseNlp {
    let n = p.x0.len();
    let m = p.cl.len();
    let (f0, f1, f2, c0, c1, c2) = (p.f0, p.f1, p.f2, p.c0, p.c1, p.c2);
    let grad = move |x: &[f64], g: &mut [f64]| {
        for i in 0..n {
            let xd: Vec<Dual64> = (0..n)
                .map(|j| Dual64::new(x[j], if i == j { 1.0 } else { 0.0 }))
                .collect();
            g[i] = f1(&xd).eps;
        }
    };
    let jac = move |x: &[f64], jv: &mut [f64]| {
        for j in 0..n {
            let xd: Vec<Dual64> = (0..n)
                .map(|k| Dual64::new(x[k], if k == j { 1.0 } else { 0.0 }))
                .collect();
            let c = c1(&xd);
            for i in 0..m {
                jv[i * n + j] = c[i].eps;
            }
        }
    };
    let hess = move |x: &[f64], sigma: f64, lam: &[f64], h: &mut [f64]| {
        for a in 0..n {
            for b in 0..n {
                let xd: Vec<HyperDual64> = (0..n)
                    .map(|k| HyperDual64::new(x[k], f64::from(k == a), f64::from(k == b), 0.0))
                    .collect();
                let mut l = f2(&xd) * sigma;
                for (ci, li) in c2(&xd).into_iter().zip(lam) {
                    l += ci * *li;
                }
                h[a * n + b] = l.eps1eps2;
            }
        }
    };
    DenseNlp::new(
        p.x0.clone(),
        (p.xl.clone(), p.xu.clone()),
        (p.cl.clone(), p.cu.clone()),
        Box::new(f0),
        Box::new(grad),
        Box::new(move |x, c| c.copy_from_slice(&c0(x))),
        Box::new(jac),
        Box::new(hess),
    )
}

fn run(mode: HessianMode) {
    let mut failures = Vec::new();
    for qp_name in backends() {
        for p in problems() {
            let nlp = to_nlp(&p);
            let mut qp = backend(qp_name).unwrap();
            // BFGS converges superlinearly at best: ask it for less
            let tol = if mode == HessianMode::Exact {
                1e-9
            } else {
                1e-7
            };
            let settings = SqpSettings {
                tol,
                constr_tol: tol,
                max_iter: 500,
                hessian: mode,
                ..SqpSettings::default()
            };
            let r = solve(&nlp, &p.x0, &settings, qp.as_mut());
            // relative 1e-6 (absolute where the optimum is 0)
            let err = (r.objective - p.fstar).abs() / p.fstar.abs().max(1.0);
            eprintln!(
                "{:6} {:9} {:?}: f = {:.10} (published {:.10}), {} iterations, status {}",
                p.name, qp_name, mode, r.objective, p.fstar, r.iterations, r.status
            );
            if !r.status.is_success() || err > 1e-6 {
                failures.push(format!(
                    "{} with {qp_name}: {} f = {} vs {}",
                    p.name, r.status, r.objective, p.fstar
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn hock_schittkowski_exact_hessian() {
    run(HessianMode::Exact);
}

#[test]
fn hock_schittkowski_bfgs() {
    run(HessianMode::Bfgs);
}

#[test]
fn infeasible_problem_is_reported() {
    // x^2 + 1 = 0 has no solution; so does x >= 1 with x <= 0
    let p = hs!(
        "infeasible",
        x0 = vec![0.5, 0.5],
        xl = vec![-INF; 2],
        xu = vec![INF; 2],
        cl = vec![1.0, -INF],
        cu = vec![INF, 0.0],
        fstar = 0.0,
        f = |x| x[0] * x[0] + x[1] * x[1],
        c = |x| vec![x[0] + x[1], x[0] + x[1]]
    );
    for qp_name in backends() {
        let nlp = to_nlp(&p);
        let r = solve(
            &nlp,
            &p.x0,
            &SqpSettings {
                ..SqpSettings::default()
            },
            backend(qp_name).unwrap().as_mut(),
        );
        assert_eq!(r.status, SqpStatus::LocallyInfeasible, "{qp_name}");
        assert!(!r.worst_constraints.is_empty());
    }
}

#[test]
fn nan_at_the_start_names_the_function() {
    let p = hs!(
        "nan",
        x0 = vec![-1.0, 1.0],
        xl = vec![-INF; 2],
        xu = vec![INF; 2],
        cl = vec![0.0],
        cu = vec![0.0],
        fstar = 0.0,
        f = |x| x[0].sqrt() + x[1],
        c = |x| vec![x[0] - x[1]]
    );
    let nlp = to_nlp(&p);
    let r = solve(
        &nlp,
        &p.x0,
        &SqpSettings {
            ..SqpSettings::default()
        },
        backend("clarabel").unwrap().as_mut(),
    );
    assert_eq!(r.status, SqpStatus::NumericalError);
    let msg = r.message.unwrap();
    assert!(msg.contains("objective"), "{msg}");
}

/// A KKT point that is a saddle: min (x1^2 - 1)^2 + x0^2 + x2^2 subject to
/// x0 + x1 x2 = 0, from x = 0. Every gradient vanishes there along x1 (the
/// objective's curvature in x1 is -4, the convexified QP sees none), so the
/// SQP stops at f = 1; the minima are x1 = +-1, x0 = x2 = 0 with f = 0.
/// The second-order check finds the negative curvature and the solve from
/// beside the saddle reaches a minimum.
#[test]
fn a_saddle_point_is_left_for_a_minimum() {
    let p = hs!(
        "saddle",
        x0 = vec![0.0, 0.0, 0.0],
        xl = vec![-INF; 3],
        xu = vec![INF; 3],
        cl = vec![0.0],
        cu = vec![0.0],
        fstar = 0.0,
        f = |x| (x[1] * x[1] - 1.0) * (x[1] * x[1] - 1.0) + x[0] * x[0] + x[2] * x[2],
        c = |x| vec![x[0] + x[1] * x[2]]
    );
    for qp_name in backends() {
        let nlp = to_nlp(&p);
        let run = |second_order| {
            let settings = SqpSettings {
                second_order,
                ..SqpSettings::default()
            };
            solve(&nlp, &p.x0, &settings, backend(qp_name).unwrap().as_mut())
        };
        let stuck = run(false);
        assert!(stuck.status.is_success(), "{qp_name}: {:?}", stuck.status);
        assert!(
            (stuck.objective - 1.0).abs() < 1e-9,
            "{qp_name}: {}",
            stuck.objective
        );
        let r = run(true);
        assert!(r.status.is_success(), "{qp_name}: {:?}", r.status);
        assert!(r.objective.abs() < 1e-9, "{qp_name}: f = {}", r.objective);
        assert!(
            (r.x[1].abs() - 1.0).abs() < 1e-6,
            "{qp_name}: x = {:?}",
            r.x
        );
        assert!(r.saddle.is_none());
    }
}
