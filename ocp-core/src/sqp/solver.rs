//! The SQP driver: a line-search SQP on the l1 merit function with a step
//! bound, second-order correction and an elastic QP when the linearized
//! constraints are inconsistent. Every QP answer is checked (its status, and
//! that the step is finite) before it is used.

use super::hessian::{bfgs_update, convexify, HessianAssembly};
use super::{HessianMode, SqpSettings, SqpStatus};
use crate::nlp::{EvalError, HessianElement, Nlp};
use crate::qp::{QpData, QpSolver};
use crate::sparse::{Assembler, Csc};
use std::io::Write;
use std::time::Instant;

/// The outcome of a solve: the status and the best iterate, never only an error.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SqpResult {
    pub status: SqpStatus,
    /// The final (or best) point of the NLP.
    pub x: Vec<f64>,
    /// Constraint multipliers (`L = f + lambda'c + z'x`).
    pub lambda: Vec<f64>,
    /// Bound multipliers.
    pub z: Vec<f64>,
    pub objective: f64,
    pub iterations: usize,
    pub qp_iterations: usize,
    pub primal_infeasibility: f64,
    pub dual_infeasibility: f64,
    pub complementarity: f64,
    pub seconds: f64,
    /// The constraints with the largest violation at `x`: (name, violation).
    pub worst_constraints: Vec<(String, f64)>,
    /// The error behind a `NumericalError` or `QpFailed`.
    pub message: Option<String>,
}

struct Point {
    x: Vec<f64>,
    f: f64,
    c: Vec<f64>,
}

/// Violation of `cl <= c <= cu`: (l1 sum, max).
fn violation(c: &[f64], cl: &[f64], cu: &[f64]) -> (f64, f64) {
    let mut s = 0.0;
    let mut m: f64 = 0.0;
    for i in 0..c.len() {
        let v = (cl[i] - c[i]).max(c[i] - cu[i]).max(0.0);
        s += v;
        m = m.max(v);
    }
    (s, m)
}

fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The elastic QP: `min q'd + rho (1'v + 1'w)` with `l <= J d + v - w <= u`.
struct Elastic {
    p: Csc,
    a: Csc,
}

impl Elastic {
    /// `reg` is a small curvature on the elastic variables: it keeps the
    /// QP strictly convex, which interior-point and ADMM solvers need here.
    fn new(p: &Csc, j: &Csc, reg: f64) -> Elastic {
        let (n, m) = (p.ncols, j.nrows);
        let mut pc = p.clone();
        pc.ncols = n + 2 * m;
        pc.nrows = n + 2 * m;
        for k in 0..2 * m {
            pc.rowval.push(n + k);
            pc.nzval.push(reg);
            pc.colptr.push(pc.rowval.len());
        }
        let mut a = j.clone();
        a.ncols = n + 2 * m;
        for sign in [1.0, -1.0] {
            for i in 0..m {
                a.rowval.push(i);
                a.nzval.push(sign);
                a.colptr.push(a.rowval.len());
            }
        }
        Elastic { p: pc, a }
    }
}

struct Log {
    on: bool,
    start: Instant,
}

impl Log {
    fn line(&self, s: &str) {
        if self.on {
            let mut e = std::io::stderr().lock();
            let _ = writeln!(e, "{s}");
        }
    }
}

fn debug() -> bool {
    std::env::var_os("OCP_SQP_DEBUG").is_some()
}

/// Solves the NLP from `x0` with the given QP backend.
pub fn solve(
    nlp: &dyn Nlp,
    x0: &[f64],
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
) -> SqpResult {
    let start = Instant::now();
    let log = Log {
        on: settings.print,
        start,
    };
    let (n, m) = (nlp.n(), nlp.m());
    let (xl, xu) = {
        let (a, b) = nlp.variable_bounds();
        (a.to_vec(), b.to_vec())
    };
    let (cl, cu) = {
        let (a, b) = nlp.constraint_bounds();
        (a.to_vec(), b.to_vec())
    };
    let mut result = SqpResult {
        status: SqpStatus::NumericalError,
        x: x0.to_vec(),
        lambda: vec![0.0; m],
        z: vec![0.0; n],
        objective: f64::NAN,
        iterations: 0,
        qp_iterations: 0,
        primal_infeasibility: f64::INFINITY,
        dual_infeasibility: f64::INFINITY,
        complementarity: 0.0,
        seconds: 0.0,
        worst_constraints: vec![],
        message: None,
    };
    if let Err(e) = settings.validate() {
        result.message = Some(e.to_string());
        return result;
    }
    let fail = |mut r: SqpResult, e: EvalError, start: Instant| {
        r.status = SqpStatus::NumericalError;
        r.message = Some(e.to_string());
        r.seconds = start.elapsed().as_secs_f64();
        r
    };
    let x: Vec<f64> = (0..n).map(|j| x0[j].max(xl[j]).min(xu[j])).collect();
    if let Some(j) = x.iter().position(|v| !v.is_finite()) {
        result.message = Some(format!(
            "the initial point is not finite at {}",
            nlp.variable_name(j)
        ));
        return result;
    }
    let eval = |x: Vec<f64>| -> Result<Point, EvalError> {
        let f = nlp.objective(&x)?;
        let mut c = vec![0.0; m];
        nlp.constraints(&x, &mut c)?;
        Ok(Point { x, f, c })
    };
    let mut cur = match eval(x) {
        Ok(p) => p,
        Err(e) => return fail(result, e, start),
    };
    let mut g = vec![0.0; n];
    if let Err(e) = nlp.gradient(&cur.x, &mut g) {
        return fail(result, e, start);
    }
    let mut jac = Assembler::new(m, n, nlp.jacobian_structure());
    let mut jv = vec![0.0; nlp.jacobian_structure().len()];
    if let Err(e) = nlp.jacobian(&cur.x, &mut jv) {
        return fail(result, e, start);
    }
    jac.fill(&jv);

    let bfgs = settings.hessian == HessianMode::Bfgs;
    let all = [HessianElement {
        indices: (0..n).collect(),
    }];
    let elements: &[HessianElement] = if bfgs { &all } else { nlp.hessian_elements() };
    let mut hvals: Vec<Vec<f64>> = elements
        .iter()
        .map(|e| vec![0.0; e.indices.len().pow(2)])
        .collect();
    if bfgs {
        for j in 0..n {
            hvals[0][j * n + j] = 1.0;
        }
    }
    let mut hess = HessianAssembly::new(n, elements);
    let mut lambda = vec![0.0; m];
    let mut zb = vec![0.0; n];
    let mut delta = settings.initial_step_bound;
    let mut nu: f64 = settings.elastic_penalty;
    let mut acceptable = 0;
    let mut infeasible_steps = 0;
    let mut best: Option<(f64, f64, Vec<f64>, Vec<f64>)> = None; // (theta, f, x, lambda)
    let mut last_step = (0.0, 0.0);
    let mut flags = String::new();
    log.line(" iter     objective      inf_pr    inf_du    ||d||     alpha   qp   time(s)");
    for iter in 0..=settings.max_iter {
        // --- optimality at the current point
        let mut r = g.clone();
        jac.matrix.tr_mul_add(&lambda, &mut r);
        // a bound counts as active within 1e-6 (relative); the complementarity
        // measure below charges |z| times the distance, so this cannot hide anything
        let act = 1e-6;
        let mut bound_comp: f64 = 0.0;
        for j in 0..n {
            let at_lo = xl[j].is_finite() && cur.x[j] - xl[j] <= act * (1.0 + xl[j].abs());
            let at_hi = xu[j].is_finite() && xu[j] - cur.x[j] <= act * (1.0 + xu[j].abs());
            zb[j] = match (at_lo, at_hi) {
                (true, true) => -r[j],
                (true, false) => (-r[j]).min(0.0),
                (false, true) => (-r[j]).max(0.0),
                _ => 0.0,
            };
            if zb[j] < 0.0 {
                bound_comp = bound_comp.max(-zb[j] * (cur.x[j] - xl[j]));
            } else if zb[j] > 0.0 {
                bound_comp = bound_comp.max(zb[j] * (xu[j] - cur.x[j]));
            }
        }
        let dual: Vec<f64> = r.iter().zip(&zb).map(|(a, b)| a + b).collect();
        let smax = 100.0;
        let sd = ((lambda.iter().map(|v| v.abs()).sum::<f64>()
            + zb.iter().map(|v| v.abs()).sum::<f64>())
            / (n + m).max(1) as f64)
            .max(smax)
            / smax;
        let du = norm_inf(&dual) / sd;
        let (theta, pr) = violation(&cur.c, &cl, &cu);
        let mut comp: f64 = 0.0;
        for i in 0..m {
            if lambda[i] > 0.0 && cu[i].is_finite() {
                comp = comp.max(lambda[i] * (cu[i] - cur.c[i]).max(0.0));
            } else if lambda[i] < 0.0 && cl[i].is_finite() {
                comp = comp.max(-lambda[i] * (cur.c[i] - cl[i]).max(0.0));
            }
        }
        let comp = comp.max(bound_comp) / sd;
        let better = match &best {
            None => true,
            Some((bt, bf, _, _)) => {
                let feas = pr <= settings.constr_tol;
                let bfeas = *bt <= settings.constr_tol;
                if feas {
                    !bfeas || cur.f < *bf
                } else {
                    !bfeas && pr < *bt
                }
            }
        };
        if better {
            best = Some((pr, cur.f, cur.x.clone(), lambda.clone()));
        }
        result.iterations = iter;
        result.primal_infeasibility = pr;
        result.dual_infeasibility = du;
        result.complementarity = comp;
        log.line(&format!(
            "{iter:5}  {:>14.8e}  {pr:8.2e}  {du:8.2e}  {:8.2e}  {:7.1e}  {:4}  {:7.3}{flags}",
            nlp.objective_display(cur.f),
            last_step.0,
            last_step.1,
            result.qp_iterations,
            log.start.elapsed().as_secs_f64()
        ));
        flags.clear();
        let done = |status: SqpStatus,
                    mut result: SqpResult,
                    x: Vec<f64>,
                    f: f64,
                    lam: &[f64],
                    z: &[f64]| {
            result.status = status;
            result.x = x;
            result.objective = f;
            result.lambda = lam.to_vec();
            result.z = z.to_vec();
            result.seconds = start.elapsed().as_secs_f64();
            result
        };
        if pr <= settings.constr_tol && du <= settings.tol && comp <= settings.tol {
            let r = done(SqpStatus::Solved, result, cur.x, cur.f, &lambda, &zb);
            return finish(nlp, r, &cl, &cu, &log);
        }
        if pr <= 100.0 * settings.constr_tol
            && du <= 100.0 * settings.tol
            && comp <= 100.0 * settings.tol
        {
            acceptable += 1;
            if acceptable >= settings.acceptable_iter {
                let r = done(
                    SqpStatus::SolvedAcceptable,
                    result,
                    cur.x,
                    cur.f,
                    &lambda,
                    &zb,
                );
                return finish(nlp, r, &cl, &cu, &log);
            }
        } else {
            acceptable = 0;
        }
        if iter == settings.max_iter {
            let r = done_best(
                SqpStatus::MaxIterations,
                None,
                result,
                &best,
                cur,
                &lambda,
                &zb,
                start,
            );
            return finish(nlp, r, &cl, &cu, &log);
        }
        if start.elapsed().as_secs_f64() > settings.time_limit {
            let r = done_best(
                SqpStatus::TimeLimit,
                None,
                result,
                &best,
                cur,
                &lambda,
                &zb,
                start,
            );
            return finish(nlp, r, &cl, &cu, &log);
        }

        // --- the QP's Hessian
        if !bfgs {
            if let Err(e) = nlp.hessian(&cur.x, 1.0, &lambda, &mut hvals) {
                let r = done_best(
                    SqpStatus::NumericalError,
                    Some(e.to_string()),
                    result,
                    &best,
                    cur,
                    &lambda,
                    &zb,
                    start,
                );
                return finish(nlp, r, &cl, &cu, &log);
            }
            for (el, v) in elements.iter().zip(hvals.iter_mut()) {
                convexify(v, el.indices.len(), settings.min_eigenvalue);
            }
        }
        hess.fill(elements, &hvals, settings.min_eigenvalue);

        // --- a trust-region step: the QP (elastic with the merit's penalty
        // when its constraints are inconsistent), accepted when the l1 merit
        // decreases by a fair share of the model's prediction, with a
        // second-order correction before the region shrinks
        let lo: Vec<f64> = (0..m).map(|i| cl[i] - cur.c[i]).collect();
        let hi: Vec<f64> = (0..m).map(|i| cu[i] - cur.c[i]).collect();
        let mut accepted: Option<(Point, Vec<f64>)> = None;
        let mut qp_message = String::new();
        let mut rejections = 0;
        while accepted.is_none() {
            if delta < 1e-12 || rejections > 30 {
                break;
            }
            let lb: Vec<f64> = (0..n).map(|j| (xl[j] - cur.x[j]).max(-delta)).collect();
            let ub: Vec<f64> = (0..n).map(|j| (xu[j] - cur.x[j]).min(delta)).collect();
            let data = QpData {
                p: &hess.assembler.matrix,
                q: &g,
                a: &jac.matrix,
                l: &lo,
                u: &hi,
                lb: &lb,
                ub: &ub,
            };
            let s0 = qp.solve(&data);
            if debug() {
                eprintln!(
                    "  qp: {:?} after {} iterations (step bound {delta:.3e})",
                    s0.status, s0.iterations
                );
            }
            result.qp_iterations += s0.iterations;
            let (d, lam_qp, elastic) = if s0.status.usable() {
                // the penalty follows the multipliers: up at once, down gradually
                // (a penalty left high after an elastic phase stalls the steps)
                let want = (1.1 * norm_inf(&s0.y) + 1e-6).min(1e12);
                nu = if want > nu { want } else { want.max(0.5 * nu) };
                (s0.d, s0.y, false)
            } else {
                // elastic QP with penalty nu, raised until the violation drops
                let mut found = None;
                for _ in 0..5 {
                    // scaled by 1/nu: min (d'Bd/2 + g'd)/nu + 1'v + 1'w
                    let mut el = Elastic::new(&hess.assembler.matrix, &jac.matrix, 1e-8);
                    let nnz_p = hess.assembler.matrix.nnz();
                    el.p.nzval[..nnz_p].iter_mut().for_each(|v| *v /= nu);
                    let mut q: Vec<f64> = g.iter().map(|v| v / nu).collect();
                    q.extend(std::iter::repeat_n(1.0, 2 * m));
                    let big = 1e3 * (1.0 + theta);
                    let mut lbe = lb.clone();
                    lbe.extend(std::iter::repeat_n(0.0, 2 * m));
                    let mut ube = ub.clone();
                    ube.extend(std::iter::repeat_n(big, 2 * m));
                    let data = QpData {
                        p: &el.p,
                        q: &q,
                        a: &el.a,
                        l: &lo,
                        u: &hi,
                        lb: &lbe,
                        ub: &ube,
                    };
                    let mut s1 = qp.solve(&data);
                    if debug() {
                        eprintln!(
                            "  elastic qp: {:?} after {} iterations (penalty {nu:.1e})",
                            s1.status, s1.iterations
                        );
                    }
                    result.qp_iterations += s1.iterations;
                    if !s1.status.usable() {
                        qp_message =
                            format!("the {} QP (elastic) ended with {:?}", qp.name(), s1.status);
                        break;
                    }
                    s1.d.truncate(n);
                    s1.y.iter_mut().for_each(|v| *v *= nu);
                    let mut jd = vec![0.0; m];
                    jac.matrix.mul_add(&s1.d, &mut jd);
                    let clin: Vec<f64> = (0..m).map(|i| cur.c[i] + jd[i]).collect();
                    let (th_lin, _) = violation(&clin, &cl, &cu);
                    let enough = th_lin <= 0.5 * theta || nu >= 1e8;
                    found = Some((s1.d, s1.y));
                    if enough {
                        break;
                    }
                    nu = (nu * 10.0).min(1e8);
                }
                match found {
                    Some((d, y)) => (d, y, true),
                    None => {
                        delta *= 0.25;
                        rejections += 1;
                        continue;
                    }
                }
            };
            let mut jd = vec![0.0; m];
            jac.matrix.mul_add(&d, &mut jd);
            let clin: Vec<f64> = (0..m).map(|i| cur.c[i] + jd[i]).collect();
            let (theta_lin, _) = violation(&clin, &cl, &cu);
            let qd = dot(&g, &d) + 0.5 * hess.assembler.matrix.sym_upper_quad(&d);
            let lin_red = theta - theta_lin;
            if elastic {
                flags.push('e');
                if theta > settings.constr_tol && lin_red <= 1e-8 * theta.max(1.0) && nu >= 1e8 {
                    infeasible_steps += 1;
                    if infeasible_steps >= 3 {
                        let r = done_best(SqpStatus::LocallyInfeasible, Some("the linearized constraints are inconsistent and no step reduces their violation".into()), result,
                            &best,
                            cur,
                            &lambda,
                            &zb,
                            start,
                        );
                        return finish(nlp, r, &cl, &cu, &log);
                    }
                }
            } else {
                infeasible_steps = 0;
            }
            let pred = -qd + nu * lin_red;
            let dn = norm_inf(&d);
            let phi0 = cur.f + nu * theta;
            if dn <= 1e-15 * (1.0 + norm_inf(&cur.x)) || pred <= 1e-15 * (1.0 + phi0.abs()) {
                // the model sees no progress: take the (tiny) step and let the test above decide
                if let Ok(p) = eval(cur.x.iter().zip(&d).map(|(x, dx)| x + dx).collect()) {
                    accepted = Some((p, lam_qp));
                } else {
                    delta *= 0.25;
                    rejections += 1;
                }
                continue;
            }
            let trial = |d: &[f64]| -> Option<(Point, f64)> {
                let xt: Vec<f64> = (0..n)
                    .map(|j| (cur.x[j] + d[j]).max(xl[j]).min(xu[j]))
                    .collect();
                let p = eval(xt).ok()?;
                let (th, _) = violation(&p.c, &cl, &cu);
                let phi = p.f + nu * th;
                Some((p, phi))
            };
            let eta = 1e-4f64.max(settings.armijo);
            if let Some((p, phi)) = trial(&d) {
                let ratio = (phi0 - phi) / pred;
                if ratio >= eta {
                    if ratio > 0.75 && dn >= 0.9 * delta {
                        delta = (2.0 * delta).min(1e6);
                    } else if ratio < 0.25 {
                        delta = (0.5 * delta).max(1e-12);
                    }
                    accepted = Some((p, lam_qp));
                    continue;
                }
                // second-order correction with the constraint values at x + d
                if !elastic {
                    let lo2: Vec<f64> = (0..m).map(|i| cl[i] - p.c[i] + jd[i]).collect();
                    let hi2: Vec<f64> = (0..m).map(|i| cu[i] - p.c[i] + jd[i]).collect();
                    let data = QpData {
                        p: &hess.assembler.matrix,
                        q: &g,
                        a: &jac.matrix,
                        l: &lo2,
                        u: &hi2,
                        lb: &lb,
                        ub: &ub,
                    };
                    let s2 = qp.solve(&data);
                    result.qp_iterations += s2.iterations;
                    if s2.status.usable() {
                        if let Some((ps, phis)) = trial(&s2.d) {
                            let ratio = (phi0 - phis) / pred;
                            if ratio >= eta {
                                if ratio > 0.5 && dn >= 0.9 * delta {
                                    delta = (2.0 * delta).min(1e6);
                                }
                                flags.push('s');
                                accepted = Some((ps, s2.y));
                                continue;
                            }
                        }
                    }
                }
            }
            delta = (0.25 * dn).max(1e-13);
            rejections += 1;
            flags.push('r');
        }
        let Some((next, lam_new)) = accepted else {
            let near = pr <= 100.0 * settings.constr_tol
                && du <= 100.0 * settings.tol
                && comp <= 100.0 * settings.tol;
            if near {
                let mut r = result;
                r.status = SqpStatus::SolvedAcceptable;
                r.objective = cur.f;
                r.x = cur.x;
                r.lambda = lambda.clone();
                r.z = zb.clone();
                r.seconds = start.elapsed().as_secs_f64();
                return finish(nlp, r, &cl, &cu, &log);
            }
            let status = if qp_message.is_empty() {
                SqpStatus::LineSearchFailed
            } else {
                SqpStatus::QpFailed
            };
            let message = (!qp_message.is_empty()).then_some(qp_message);
            let r = done_best(status, message, result, &best, cur, &lambda, &zb, start);
            return finish(nlp, r, &cl, &cu, &log);
        };
        let step: Vec<f64> = (0..n).map(|j| next.x[j] - cur.x[j]).collect();
        let sn = norm_inf(&step);
        // the multipliers take the QP's (full) estimate
        lambda.copy_from_slice(&lam_new);
        last_step = (sn, 1.0);
        let g_old = g.clone();
        let jt_old = {
            let mut v = vec![0.0; n];
            jac.matrix.tr_mul_add(&lambda, &mut v);
            v
        };
        cur = next;
        if let Err(e) = nlp
            .gradient(&cur.x, &mut g)
            .and_then(|_| nlp.jacobian(&cur.x, &mut jv))
        {
            let r = done_best(
                SqpStatus::NumericalError,
                Some(e.to_string()),
                result,
                &best,
                cur,
                &lambda,
                &zb,
                start,
            );
            return finish(nlp, r, &cl, &cu, &log);
        }
        jac.fill(&jv);
        // skip updates from steps at rounding level: their y is noise
        if bfgs && sn > 1e-8 * (1.0 + norm_inf(&cur.x)) {
            let mut jt = vec![0.0; n];
            jac.matrix.tr_mul_add(&lambda, &mut jt);
            let y: Vec<f64> = (0..n)
                .map(|j| g[j] + jt[j] - g_old[j] - jt_old[j])
                .collect();
            bfgs_update(&mut hvals[0], n, &step, &y);
        }
    }
    unreachable!("the loop returns at max_iter")
}

fn done_best(
    status: SqpStatus,
    message: Option<String>,
    mut r: SqpResult,
    best: &Option<(f64, f64, Vec<f64>, Vec<f64>)>,
    cur: Point,
    lambda: &[f64],
    z: &[f64],
    start: Instant,
) -> SqpResult {
    r.status = status;
    r.message = message;
    match best {
        Some((_, f, x, l)) => {
            r.x = x.clone();
            r.objective = *f;
            r.lambda = l.clone();
        }
        None => {
            r.x = cur.x;
            r.objective = cur.f;
            r.lambda = lambda.to_vec();
        }
    }
    r.z = z.to_vec();
    r.seconds = start.elapsed().as_secs_f64();
    r
}

fn finish(nlp: &dyn Nlp, mut r: SqpResult, cl: &[f64], cu: &[f64], log: &Log) -> SqpResult {
    let mut c = vec![0.0; nlp.m()];
    if nlp.constraints(&r.x, &mut c).is_ok() {
        let mut v: Vec<(usize, f64)> = (0..c.len())
            .map(|i| (i, (cl[i] - c[i]).max(c[i] - cu[i]).max(0.0)))
            .filter(|(_, v)| *v > 0.0)
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        r.primal_infeasibility = v.first().map(|x| x.1).unwrap_or(0.0);
        r.worst_constraints = v
            .iter()
            .take(5)
            .map(|&(i, x)| (nlp.constraint_name(i), x))
            .collect();
    }
    log.line(&format!(
        "SQP: {} ({}) after {} iterations, {:.3} s",
        r.status,
        r.status.describe(),
        r.iterations,
        r.seconds
    ));
    if let Some(msg) = &r.message {
        log.line(&format!("SQP: {msg}"));
    }
    if !r.status.is_success() && !r.worst_constraints.is_empty() {
        log.line("SQP: largest constraint violations:");
        for (name, v) in &r.worst_constraints {
            log.line(&format!("  {v:10.3e}  {name}"));
        }
    }
    r
}
