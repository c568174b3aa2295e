//! The QP backends on QPs with known solutions, and against each other.

use ocp_core::qp::{backend, backends, QpData, QpStatus};
use ocp_core::sparse::Assembler;

fn dense_to_csc(rows: usize, cols: usize, m: &[f64], upper_only: bool) -> ocp_core::sparse::Csc {
    let mut e = Vec::new();
    let mut v = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if m[r * cols + c] != 0.0 && (!upper_only || r <= c) {
                e.push((r, c));
                v.push(m[r * cols + c]);
            }
        }
    }
    let mut a = Assembler::new(rows, cols, &e);
    a.fill(&v);
    a.matrix
}

#[test]
fn known_solution_with_equalities_inequalities_and_bounds() {
    // min (d1-1)^2 + (d2-2)^2  s.t. d1 + d2 = 1, d1 - d2 <= 0.5, -10 <= d <= 10
    // KKT: (1, 2) projected on d1 + d2 = 1 is d = (0, 1); d1 - d2 = -1 <= 0.5 is inactive
    let p = dense_to_csc(2, 2, &[2.0, 0.0, 0.0, 2.0], true);
    let a = dense_to_csc(2, 2, &[1.0, 1.0, 1.0, -1.0], false);
    for name in backends() {
        let mut qp = backend(name).unwrap();
        let s = qp.solve(&QpData {
            p: &p,
            q: &[-2.0, -4.0],
            a: &a,
            l: &[1.0, f64::NEG_INFINITY],
            u: &[1.0, 0.5],
            lb: &[-10.0, -10.0],
            ub: &[10.0, 10.0],
        });
        assert_eq!(s.status, QpStatus::Solved, "{name}");
        assert!(
            s.d[0].abs() < 1e-7 && (s.d[1] - 1.0).abs() < 1e-7,
            "{name}: {:?}",
            s.d
        );
        // P d + q + A'y = 0: (-2, -2) + y_1 (1, 1) = 0, so y_1 = 2
        assert!(
            (s.y[0] - 2.0).abs() < 1e-6 && s.y[1].abs() < 1e-6,
            "{name}: {:?}",
            s.y
        );
    }
}

#[test]
fn active_bound_has_the_right_multiplier_sign() {
    // min -d  s.t. d <= 2 (bound): z = +1 at the upper bound
    let p = dense_to_csc(1, 1, &[0.0], true);
    let a = dense_to_csc(0, 1, &[], false);
    for name in backends() {
        let s = backend(name).unwrap().solve(&QpData {
            p: &p,
            q: &[-1.0],
            a: &a,
            l: &[],
            u: &[],
            lb: &[-5.0],
            ub: &[2.0],
        });
        assert!(s.status.usable(), "{name}: {:?}", s.status);
        assert!((s.d[0] - 2.0).abs() < 1e-6, "{name}: {:?}", s.d);
        assert!((s.z[0] - 1.0).abs() < 1e-6, "{name}: z {:?}", s.z);
    }
}

#[test]
fn infeasible_qp_is_reported() {
    let p = dense_to_csc(1, 1, &[1.0], true);
    let a = dense_to_csc(2, 1, &[1.0, 1.0], false);
    for name in backends() {
        let s = backend(name).unwrap().solve(&QpData {
            p: &p,
            q: &[0.0],
            a: &a,
            l: &[1.0, f64::NEG_INFINITY],
            u: &[f64::INFINITY, 0.0],
            lb: &[-5.0],
            ub: &[5.0],
        });
        assert_eq!(s.status, QpStatus::Infeasible, "{name}");
    }
}

/// A xorshift generator of numbers in [-1, 1]: random QPs that are the
/// same on every run.
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % 20001) as f64 / 10000.0 - 1.0
    }
}

/// `B'B + 0.1 I` (row-major `n x n`) for a random `B`: a convex Hessian.
fn convex_hessian(n: usize, rnd: &mut impl FnMut() -> f64) -> Vec<f64> {
    let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
    let mut pd = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            pd[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                + if i == j { 0.1 } else { 0.0 };
        }
    }
    pd
}

#[test]
fn backends_agree_on_random_qps() {
    let names = backends();
    let mut rnd = uniform(42);
    for trial in 0..20 {
        let n = 6 + trial % 5;
        let m = 4;
        let pd = convex_hessian(n, &mut rnd);
        let ad: Vec<f64> = (0..m * n).map(|_| rnd()).collect();
        let p = dense_to_csc(n, n, &pd, true);
        let a = dense_to_csc(m, n, &ad, false);
        let q: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let l = vec![-0.3, 0.1, f64::NEG_INFINITY, -0.2];
        let u = vec![0.3, 0.1, 0.4, f64::INFINITY];
        let lb = vec![-1.0; n];
        let ub = vec![1.0; n];
        let data = QpData {
            p: &p,
            q: &q,
            a: &a,
            l: &l,
            u: &u,
            lb: &lb,
            ub: &ub,
        };
        let sols: Vec<_> = names
            .iter()
            .map(|nm| backend(nm).unwrap().solve(&data))
            .collect();
        for (nm, s) in names.iter().zip(&sols) {
            assert!(s.status.usable(), "trial {trial} {nm}: {:?}", s.status);
            assert!(
                data.violation(&s.d) < 1e-6,
                "trial {trial} {nm}: violation {}",
                data.violation(&s.d)
            );
        }
        for w in sols.windows(2) {
            let diff = w[0]
                .d
                .iter()
                .zip(&w[1].d)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let fo = (data.objective(&w[0].d) - data.objective(&w[1].d)).abs();
            assert!(
                diff < 1e-5 && fo < 1e-7,
                "trial {trial}: solutions differ by {diff}, objectives by {fo}"
            );
        }
    }
}

#[test]
fn one_solver_reused_on_qps_of_one_pattern() {
    // min (d1-c1)^2 + w (d2-c2)^2  s.t. d1 + d2 = s, -10 <= d <= 10: the
    // same pattern with new values each time (as the SQP's QPs are), solved
    // by one backend instance. On d1 + d2 = s: d1 = (w (s - c2) + c1)/(1 + w).
    for name in backends() {
        let mut qp = backend(name).unwrap();
        for &(w, c1, c2, s) in &[
            (1.0, 1.0, 2.0, 1.0),
            (4.0, -3.0, 0.5, 2.0),
            (0.25, 5.0, -1.0, -3.0),
        ] {
            let p = dense_to_csc(2, 2, &[2.0, 0.0, 0.0, 2.0 * w], true);
            let a = dense_to_csc(1, 2, &[1.0, 1.0], false);
            let r = qp.solve(&QpData {
                p: &p,
                q: &[-2.0 * c1, -2.0 * w * c2],
                a: &a,
                l: &[s],
                u: &[s],
                lb: &[-10.0, -10.0],
                ub: &[10.0, 10.0],
            });
            let d1 = (w * (s - c2) + c1) / (1.0 + w);
            assert_eq!(r.status, QpStatus::Solved, "{name}");
            assert!(
                (r.d[0] - d1).abs() < 1e-6 && (r.d[1] - (s - d1)).abs() < 1e-6,
                "{name} w={w}: {:?}, want ({d1}, {})",
                r.d,
                s - d1
            );
        }
    }
}

#[test]
fn interior_point_method_alone_solves_known_qps() {
    use ocp_core::qp::IpmQp;
    // the QP of known_solution_...: d = (0, 1), y = (2, 0)
    let p = dense_to_csc(2, 2, &[2.0, 0.0, 0.0, 2.0], true);
    let a = dense_to_csc(2, 2, &[1.0, 1.0, 1.0, -1.0], false);
    let mut ipm = IpmQp::default();
    let s = ipm.solve_own(&QpData {
        p: &p,
        q: &[-2.0, -4.0],
        a: &a,
        l: &[1.0, f64::NEG_INFINITY],
        u: &[1.0, 0.5],
        lb: &[-10.0, -10.0],
        ub: &[10.0, 10.0],
    });
    assert_eq!(s.status, QpStatus::Solved);
    assert!(
        s.d[0].abs() < 1e-7 && (s.d[1] - 1.0).abs() < 1e-7,
        "{:?}",
        s.d
    );
    assert!(
        (s.y[0] - 2.0).abs() < 1e-6 && s.y[1].abs() < 1e-6,
        "{:?}",
        s.y
    );
    // an LP-like QP with an active row and an active bound, and a fixed
    // variable: min -d1 - 2 d2 + 1e-8 |d|^2/2  s.t. d1 + d2 <= 3,
    // 0 <= d1 <= 10, 0 <= d2 <= 2, d3 = 0.5 (lb = ub): d = (1, 2, 0.5);
    // P d + q + A'y + z = 0 gives y = 1 (upper side), z2 = 1, z1 = 0
    let p = dense_to_csc(
        3,
        3,
        &[1e-8, 0.0, 0.0, 0.0, 1e-8, 0.0, 0.0, 0.0, 1e-8],
        true,
    );
    let a = dense_to_csc(1, 3, &[1.0, 1.0, 0.0], false);
    let s = ipm.solve_own(&QpData {
        p: &p,
        q: &[-1.0, -2.0, 0.0],
        a: &a,
        l: &[f64::NEG_INFINITY],
        u: &[3.0],
        lb: &[0.0, 0.0, 0.5],
        ub: &[10.0, 2.0, 0.5],
    });
    assert!(s.status.usable(), "{:?}", s.status);
    let want = [1.0, 2.0, 0.5];
    for j in 0..3 {
        assert!((s.d[j] - want[j]).abs() < 1e-6, "{:?}", s.d);
    }
    assert!((s.y[0] - 1.0).abs() < 1e-5, "{:?}", s.y);
    assert!(
        (s.z[1] - 1.0).abs() < 1e-5 && s.z[0].abs() < 1e-5,
        "{:?}",
        s.z
    );
}

#[test]
fn interior_point_method_reports_an_infeasible_qp_infeasible() {
    use ocp_core::qp::{IpmQp, QpSolver};
    // d1 + d2 = 5 with both in [0, 1]: no point; the method alone does not
    // claim a solution, and the backend's answer (its own verdict, or its
    // fallback's when it stalls) is Infeasible
    let p = dense_to_csc(2, 2, &[1.0, 0.0, 0.0, 1.0], true);
    let a = dense_to_csc(1, 2, &[1.0, 1.0], false);
    let qp = QpData {
        p: &p,
        q: &[0.0, 0.0],
        a: &a,
        l: &[5.0],
        u: &[5.0],
        lb: &[0.0, 0.0],
        ub: &[1.0, 1.0],
    };
    let mut ipm = IpmQp::default();
    assert!(!ipm.solve_own(&qp).status.usable());
    assert_eq!(ipm.solve(&qp).status, QpStatus::Infeasible);
}

/// A sequence of QPs of one pattern whose data drift as an SQP's do, with
/// many active bounds and rows, each solved by `solve` (a backend alone,
/// `None` when it would hand the QP on): every one solved, and matching
/// Clarabel's answer.
fn drifting_sequence(solve: &mut dyn FnMut(&QpData) -> Option<ocp_core::qp::QpSolution>) {
    use ocp_core::qp::{ClarabelQp, QpSolver};
    let mut rnd = uniform(7);
    let (n, m) = (30, 20);
    let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
    let ad0: Vec<f64> = (0..m * n).map(|_| rnd()).collect();
    let q0: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
    for step in 0..12 {
        let t = 0.02 * step as f64;
        let mut pd = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                pd[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>() / n as f64
                    + if i == j { 0.05 + t } else { 0.0 };
            }
        }
        let ad: Vec<f64> = ad0
            .iter()
            .enumerate()
            .map(|(k, v)| v + t * ((k % 7) as f64 - 3.0) / 10.0)
            .collect();
        let p = dense_to_csc(n, n, &pd, true);
        let a = dense_to_csc(m, n, &ad, false);
        let q: Vec<f64> = q0.iter().map(|v| v + t).collect();
        // rows: five equalities, the rest one- or two-sided
        let l: Vec<f64> = (0..m)
            .map(|i| match i % 4 {
                0 => 0.1 * t,
                1 => f64::NEG_INFINITY,
                _ => -0.5,
            })
            .collect();
        let u: Vec<f64> = (0..m)
            .map(|i| match i % 4 {
                0 => 0.1 * t,
                2 => f64::INFINITY,
                _ => 0.4,
            })
            .collect();
        let lb = vec![-0.3; n];
        let mut ub = vec![0.3; n];
        ub[n - 1] = -0.3; // a fixed variable
        let data = QpData {
            p: &p,
            q: &q,
            a: &a,
            l: &l,
            u: &u,
            lb: &lb,
            ub: &ub,
        };
        let s = solve(&data).unwrap_or_else(|| panic!("step {step}: the method gave up"));
        assert_eq!(s.status, QpStatus::Solved, "step {step}");
        let r = ClarabelQp::default().solve(&data);
        assert!(r.status.usable());
        let diff =
            s.d.iter()
                .zip(&r.d)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        assert!(
            data.violation(&s.d) < 1e-8,
            "step {step}: violation {}",
            data.violation(&s.d)
        );
        let (fs, fr) = (data.objective(&s.d), data.objective(&r.d));
        assert!(
            diff < 1e-6 || fs <= fr,
            "step {step}: differs from Clarabel by {diff}, objectives {fs} and {fr}"
        );
        // stationarity with the sign convention of every backend
        let mut res = q.clone();
        p.sym_upper_mul_add(&s.d, &mut res);
        a.tr_mul_add(&s.y, &mut res);
        res.iter_mut().zip(&s.z).for_each(|(v, z)| *v += z);
        assert!(
            res[..n - 1].iter().all(|v| v.abs() < 1e-8),
            "step {step}: {res:?}"
        );
    }
}

#[test]
fn active_set_alone_hot_starts_a_sequence_of_qps() {
    use ocp_core::qp::ActiveSetQp;
    let mut active = ActiveSetQp::default();
    // the budget after which the SQP hands a QP on is a cost policy; this
    // test is about the answers
    active.max_iter = 1000;
    drifting_sequence(&mut |qp| active.solve_own(qp));
    assert_eq!(active.stats.fallbacks, 0);
    assert_eq!(active.stats.hot_starts, 11);
}

#[test]
fn condensed_alone_hot_starts_a_sequence_of_qps() {
    use ocp_core::qp::CondensedQp;
    let mut condensed = CondensedQp::default();
    drifting_sequence(&mut |qp| condensed.solve_own(qp));
    assert_eq!(condensed.stats.hot_starts, 11);
}

#[test]
fn condensed_alone_solves_known_qps() {
    use ocp_core::qp::CondensedQp;
    // the QP of known_solution_...: d = (0, 1), y = (2, 0)
    let p = dense_to_csc(2, 2, &[2.0, 0.0, 0.0, 2.0], true);
    let a = dense_to_csc(2, 2, &[1.0, 1.0, 1.0, -1.0], false);
    let mut qp = CondensedQp::default();
    let s = qp
        .solve_own(&QpData {
            p: &p,
            q: &[-2.0, -4.0],
            a: &a,
            l: &[1.0, f64::NEG_INFINITY],
            u: &[1.0, 0.5],
            lb: &[-10.0, -10.0],
            ub: &[10.0, 10.0],
        })
        .expect("condensed");
    assert_eq!(s.status, QpStatus::Solved);
    assert!(
        s.d[0].abs() < 1e-9 && (s.d[1] - 1.0).abs() < 1e-9,
        "{:?}",
        s.d
    );
    assert!(
        (s.y[0] - 2.0).abs() < 1e-9 && s.y[1].abs() < 1e-9,
        "{:?}",
        s.y
    );
    // an active row, an active bound and a fixed variable, as in
    // interior_point_method_alone_solves_known_qps: d = (1, 2, 0.5),
    // y = 1, z2 = 1, z1 = 0 and z3 = -5e-9 (the curvature at d3 = 0.5)
    let p = dense_to_csc(
        3,
        3,
        &[1e-8, 0.0, 0.0, 0.0, 1e-8, 0.0, 0.0, 0.0, 1e-8],
        true,
    );
    let a = dense_to_csc(1, 3, &[1.0, 1.0, 0.0], false);
    let s = qp
        .solve_own(&QpData {
            p: &p,
            q: &[-1.0, -2.0, 0.0],
            a: &a,
            l: &[f64::NEG_INFINITY],
            u: &[3.0],
            lb: &[0.0, 0.0, 0.5],
            ub: &[10.0, 2.0, 0.5],
        })
        .expect("condensed");
    assert_eq!(s.status, QpStatus::Solved);
    let want = [1.0, 2.0, 0.5];
    for j in 0..3 {
        assert!((s.d[j] - want[j]).abs() < 1e-9, "{:?}", s.d);
    }
    assert!((s.y[0] - 1.0).abs() < 1e-7, "{:?}", s.y);
    let zw = [0.0, 1.0, -0.5e-8];
    for j in 0..3 {
        assert!((s.z[j] - zw[j]).abs() < 1e-7, "{:?}", s.z);
    }
    // a target outside the equality's reach is infeasible
    let p = dense_to_csc(2, 2, &[1.0, 0.0, 0.0, 1.0], true);
    let a = dense_to_csc(1, 2, &[1.0, 1.0], false);
    let s = qp
        .solve_own(&QpData {
            p: &p,
            q: &[0.0, 0.0],
            a: &a,
            l: &[5.0],
            u: &[5.0],
            lb: &[0.0, 0.0],
            ub: &[1.0, 1.0],
        })
        .expect("condensed");
    assert_eq!(s.status, QpStatus::Infeasible);
}

/// The condensed method's own elastic QP (a row relaxed when its
/// multiplier reaches 1) against the same problem written with a slack per
/// row side and solved by the interior-point method: random convex QPs
/// whose rows contradict each other (the first two ask for `a'd >= 0.5`
/// and `a'd <= -0.5`), so every answer violates some. The elastic
/// objective `d'Pd/2 + q'd + sum of violations` must agree.
#[test]
fn the_condensed_elastic_qp_matches_the_slack_formulation() {
    use ocp_core::qp::{CondensedQp, IpmQp, QpSolver};
    let mut rnd = uniform(7);
    for trial in 0..20 {
        let (n, m) = (5 + trial % 4, 5);
        let pd = convex_hessian(n, &mut rnd);
        let mut ad: Vec<f64> = (0..m * n).map(|_| rnd()).collect();
        let first: Vec<f64> = ad[..n].to_vec();
        ad[n..2 * n].copy_from_slice(&first);
        let l = vec![0.5, f64::NEG_INFINITY, -0.2, f64::NEG_INFINITY, -0.1];
        let u = vec![f64::INFINITY, -0.5, 0.3, 0.2, 0.1];
        let q: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let (lb, ub) = (vec![-2.0; n], vec![2.0; n]);
        let p = dense_to_csc(n, n, &pd, true);
        let a = dense_to_csc(m, n, &ad, false);
        let data = QpData {
            p: &p,
            q: &q,
            a: &a,
            l: &l,
            u: &u,
            lb: &lb,
            ub: &ub,
        };
        let elastic_value = |d: &[f64]| {
            let mut ad = vec![0.0; m];
            a.mul_add(d, &mut ad);
            let viol: f64 = (0..m)
                .map(|i| (l[i] - ad[i]).max(0.0) + (ad[i] - u[i]).max(0.0))
                .sum();
            data.objective(d) + viol
        };
        let native = CondensedQp::default()
            .solve_elastic(&data)
            .expect("the condensed elastic QP");
        assert_eq!(native.status, QpStatus::Solved, "trial {trial}");
        // the slack formulation: a slack per finite side, cost 1
        let sides: Vec<(usize, f64)> = (0..m)
            .filter(|&i| l[i].is_finite())
            .map(|i| (i, 1.0))
            .chain((0..m).filter(|&i| u[i].is_finite()).map(|i| (i, -1.0)))
            .collect();
        let k = sides.len();
        let mut pe = vec![0.0; (n + k) * (n + k)];
        for i in 0..n {
            for j in 0..n {
                pe[i * (n + k) + j] = pd[i * n + j];
            }
        }
        for s in 0..k {
            pe[(n + s) * (n + k) + n + s] = 1e-10;
        }
        let mut ae = vec![0.0; m * (n + k)];
        for i in 0..m {
            ae[i * (n + k)..i * (n + k) + n].copy_from_slice(&ad[i * n..(i + 1) * n]);
        }
        for (s, &(i, sign)) in sides.iter().enumerate() {
            ae[i * (n + k) + n + s] = sign;
        }
        let (pe, ae) = (
            dense_to_csc(n + k, n + k, &pe, true),
            dense_to_csc(m, n + k, &ae, false),
        );
        let mut qe = q.clone();
        qe.extend(std::iter::repeat_n(1.0, k));
        let mut lbe = lb.clone();
        lbe.extend(std::iter::repeat_n(0.0, k));
        let mut ube = ub.clone();
        ube.extend(std::iter::repeat_n(1e3, k));
        let slack = IpmQp::default().solve(&QpData {
            p: &pe,
            q: &qe,
            a: &ae,
            l: &l,
            u: &u,
            lb: &lbe,
            ub: &ube,
        });
        assert!(slack.status.usable(), "trial {trial}: {:?}", slack.status);
        let (f1, f2) = (elastic_value(&native.d), elastic_value(&slack.d[..n]));
        assert!(
            (f1 - f2).abs() < 1e-7 * (1.0 + f2.abs()),
            "trial {trial}: condensed {f1}, slacks {f2}"
        );
        assert!(
            data.violation(&native.d) > 0.1,
            "trial {trial}: the rows contradict"
        );
    }
}

/// A random QP's dense positive definite Hessian (row-major), rows and
/// gradient, from `seed`.
fn hessian_rows_gradient(
    seed: u64,
    n: usize,
    m: usize,
) -> (Vec<f64>, ocp_core::sparse::Csc, Vec<f64>) {
    let mut rnd = uniform(seed);
    let pd = convex_hessian(n, &mut rnd);
    let ad: Vec<f64> = (0..m * n).map(|_| rnd()).collect();
    let q: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
    (pd, dense_to_csc(m, n, &ad, false), q)
}

/// A working set handed to the condensed method as a hint (a re-plan's
/// first QP) gives the QP's answer without a change of the working set,
/// where a cold start needs several, and the same answer as that cold
/// start.
#[test]
fn condensed_takes_a_hinted_working_set_as_its_start() {
    use ocp_core::qp::{CondensedQp, QpSolver};
    let (n, m) = (30, 20);
    let (pd, a, q) = hessian_rows_gradient(11, n, m);
    let p = dense_to_csc(n, n, &pd, true);
    // rows: four equalities, the rest one-sided
    let l: Vec<f64> = (0..m)
        .map(|i| if i % 5 == 0 { 0.0 } else { -0.5 })
        .collect();
    let u: Vec<f64> = (0..m)
        .map(|i| if i % 5 == 0 { 0.0 } else { f64::INFINITY })
        .collect();
    let (lb, ub) = (vec![-0.3; n], vec![0.3; n]);
    let data = QpData {
        p: &p,
        q: &q,
        a: &a,
        l: &l,
        u: &u,
        lb: &lb,
        ub: &ub,
    };
    let cold = CondensedQp::default().solve(&data);
    assert_eq!(cold.status, QpStatus::Solved);
    assert!(cold.iterations >= 3, "{} changes", cold.iterations);
    let side = |v: f64| if v > 0.0 { 1 } else { -1 };
    let rows: Vec<(usize, i8)> = (0..m)
        .filter(|&i| l[i] < u[i] && cold.y[i] != 0.0)
        .map(|i| (i, side(cold.y[i])))
        .collect();
    let vars: Vec<(usize, i8)> = (0..n)
        .filter(|&j| cold.z[j] != 0.0)
        .map(|j| (j, side(cold.z[j])))
        .collect();
    let mut hinted = CondensedQp::default();
    hinted.hint_working_set(&rows, &vars);
    let warm = hinted.solve(&data);
    assert_eq!(warm.status, QpStatus::Solved);
    assert_eq!(warm.iterations, 0, "the hinted set is the answer's");
    let diff = (cold.d.iter().zip(&warm.d))
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-9, "the hinted answer differs by {diff}");
}

/// Two QPs with the same matrices and gradient and other row bounds (a
/// second-order correction's pair): the condensed method eliminates the
/// equality rows once and answers the second as a fresh solver does; a
/// QP with another Hessian is eliminated anew.
#[test]
fn condensed_reuses_its_elimination_across_bounds() {
    use ocp_core::qp::{CondensedQp, QpSolver};
    let (n, m) = (24, 16);
    let (pd, a, q) = hessian_rows_gradient(23, n, m);
    let p = dense_to_csc(n, n, &pd, true);
    let bounds = |shift: f64| -> (Vec<f64>, Vec<f64>) {
        let l = (0..m)
            .map(|i| if i % 4 == 0 { shift } else { -0.5 + shift })
            .collect();
        let u = (0..m)
            .map(|i| if i % 4 == 0 { shift } else { f64::INFINITY })
            .collect();
        (l, u)
    };
    let (lb, ub) = (vec![-0.3; n], vec![0.3; n]);
    let (l1, u1) = bounds(0.0);
    let (l2, u2) = bounds(0.05);
    let data = |l: &[f64], u: &[f64], p: &ocp_core::sparse::Csc, solver: &mut CondensedQp| {
        solver.solve(&QpData {
            p,
            q: &q,
            a: &a,
            l,
            u,
            lb: &lb,
            ub: &ub,
        })
    };
    let mut reused = CondensedQp::default();
    let first = data(&l1, &u1, &p, &mut reused);
    let second = data(&l2, &u2, &p, &mut reused);
    assert_eq!(reused.stats.factorizations, 1, "one elimination for both");
    let fresh = data(&l2, &u2, &p, &mut CondensedQp::default());
    for s in [&first, &second, &fresh] {
        assert_eq!(s.status, QpStatus::Solved);
    }
    let diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        diff(&second.d, &fresh.d) < 1e-9,
        "{}",
        diff(&second.d, &fresh.d)
    );
    assert!(
        diff(&second.y, &fresh.y) < 1e-8,
        "{}",
        diff(&second.y, &fresh.y)
    );
    assert!(
        diff(&first.d, &second.d) > 1e-3,
        "the bounds moved the answer"
    );
    // another Hessian: eliminated again
    let mut pd2 = pd.clone();
    pd2[0] += 1.0;
    let p2 = dense_to_csc(n, n, &pd2, true);
    let third = data(&l2, &u2, &p2, &mut reused);
    assert_eq!(third.status, QpStatus::Solved);
    assert_eq!(reused.stats.factorizations, 2);
}
