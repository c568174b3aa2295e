//! The SQP driver: a filter line-search SQP with a proximal term, a
//! second-order correction, an elastic QP when the linearized constraints
//! are inconsistent, a feasibility restoration, and Newton steps on the
//! QP's active set for the local phase. Every QP answer is checked (its
//! status, and that the step is finite) before it is used.

use super::curvature::{negative_curvature, NegativeCurvature};
use super::eqp::{least_squares_multipliers, newton_step, ActiveSet};
use super::hessian::{bfgs_update, convexify, HessianAssembly};
use super::{HessianMode, SqpSettings, SqpStatus};
use crate::nlp::{EvalError, HessianElement, Nlp};
use crate::observe::{Event, Observer, Silent, SqpIterate};
use crate::qp::{QpData, QpSolver};
use crate::sparse::{norm_inf, Assembler, Csc};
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
    /// The most negative eigenvalue of the reduced Hessian when `x` is a
    /// saddle point the solve could not leave: a point beside it along
    /// that direction has a lower merit, and the solve from there did not
    /// end lower (see [`SqpSettings::second_order`]).
    #[serde(default)]
    pub saddle: Option<f64>,
    /// The solve was started again from its initial point with the elastic
    /// penalty 1e4 after 10 elastic QPs in a row (the iterations count both
    /// attempts).
    #[serde(default)]
    pub elastic_restart: bool,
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

/// Most differences between two consecutive QPs' active sets for the
/// local phase to be tried (the accepted Newton steps of the AUV from its
/// three guesses came with 0 to 3).
const SETTLED_CHANGES: usize = 3;
/// Elastic QPs in a row (with steps inside the safety box) after which a
/// solve started with an elastic penalty below [`RESTART_PENALTY`] starts
/// again from its initial point with that penalty. Among the validation
/// suite's and the AUV's solves the longest such runs are 18 (orbit
/// raising, which then takes 55 iterations over its meshes instead of
/// 260), 7 (the linear hyper-sensitive problem) and at most 4 (the rest);
/// the planar quadrotor's failing solves had 172-180, a ship's past a
/// moving disc 114 of its 183 iterations. With 20 the quadrotor took 36-44
/// iterations, with 10 26-34.
pub const ELASTIC_STREAK: usize = 10;
/// The elastic penalty of a solve started again after [`ELASTIC_STREAK`].
pub const RESTART_PENALTY: f64 = 1e4;
/// Rounds of active-set changes in one Newton attempt, and the most
/// changes in all: beyond them the attempt is given up.
const NEWTON_ROUNDS: usize = 6;
const NEWTON_CHANGES: usize = 8;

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

/// The solve's clock and where its reports go.
struct Log<'o> {
    observer: &'o dyn Observer,
    start: Instant,
}

impl Log<'_> {
    fn line(&self, s: &str) {
        self.observer.observe(&Event::SqpNote(s));
    }
}

/// Solves the NLP from `x0` with the given QP backend, reporting nothing.
pub fn solve(
    nlp: &dyn Nlp,
    x0: &[f64],
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
) -> SqpResult {
    solve_from(nlp, x0, None, settings, qp, &Silent)
}

/// [`solve`] from `x0` with the constraint multipliers `lambda0` (of this
/// NLP, at or near `x0`: a previous solve's, to continue it to tighter
/// tolerances), or, with `None` or an unusable vector, least-squares
/// estimates. Each iteration and each note goes to `observer`.
pub fn solve_from(
    nlp: &dyn Nlp,
    x0: &[f64],
    lambda0: Option<&[f64]>,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> SqpResult {
    let start = Instant::now();
    let log = Log { observer, start };
    let mut r = solve_once(nlp, x0, lambda0, settings, qp, observer);
    let left = settings.time_limit - start.elapsed().as_secs_f64();
    if r.elastic_restart && left <= 0.0 {
        // no time to start again: the first attempt's best point, as what it is
        r.elastic_restart = false;
        r.status = SqpStatus::TimeLimit;
        log.line(&format!(
            "SQP: {ELASTIC_STREAK} elastic QPs in a row and no time left to start again"
        ));
    }
    if r.elastic_restart {
        log.line(&format!(
            "SQP: {ELASTIC_STREAK} elastic QPs in a row with the elastic penalty started at {:.0e}: starting again from the initial point with {RESTART_PENALTY:.0e}",
            settings.elastic_penalty
        ));
        let again = SqpSettings {
            elastic_penalty: RESTART_PENALTY,
            time_limit: left,
            max_iter: settings.max_iter.saturating_sub(r.iterations),
            ..settings.clone()
        };
        let mut r2 = solve_once(nlp, x0, lambda0, &again, qp, observer);
        r2.iterations += r.iterations;
        r2.qp_iterations += r.qp_iterations;
        r2.elastic_restart = true;
        r = r2;
    }
    if !settings.second_order || settings.hessian == HessianMode::Bfgs {
        r.seconds = start.elapsed().as_secs_f64();
        return r;
    }
    for escape in 0..=SADDLE_ESCAPES {
        if !r.status.is_success() {
            break;
        }
        let nc = match negative_curvature(nlp, &r.x, &r.lambda) {
            Ok(Some(nc)) => nc,
            _ => break,
        };
        let what = format!(
            "negative curvature at the solution (eigenvalue {:.3e} of the reduced Hessian, largest {:.3e})",
            nc.eigenvalue, nc.scale
        );
        // a direction that a bound or row just off its side (an
        // interior-point QP leaves active ones 1e-6 to 1e-5 away) blocks
        // finds no lower point: only then is the point known not to be a minimum
        let Some(x1) = leave_saddle(nlp, &r, &nc) else {
            log.line(&format!(
                "SQP: {what}, but no point along it lowers the merit (a bound or row just off its side may block it): kept"
            ));
            break;
        };
        r.saddle = Some(nc.eigenvalue);
        let left = settings.time_limit - start.elapsed().as_secs_f64();
        let iters_left = settings.max_iter.saturating_sub(r.iterations);
        if escape == SADDLE_ESCAPES || left <= 0.0 || iters_left == 0 {
            log.line(&format!(
                "SQP: {what}, with a lower point beside it; kept (no solves left)"
            ));
            break;
        }
        log.line(&format!(
            "SQP: {what}; solving again from a point along its direction"
        ));
        let again = SqpSettings {
            time_limit: left,
            max_iter: iters_left,
            ..settings.clone()
        };
        let r2 = solve_once(nlp, &x1, Some(&r.lambda), &again, qp, observer);
        let lower = r2.objective < r.objective - 1e-9 * (1.0 + r.objective.abs());
        let (iterations, qp_iterations) = (
            r.iterations + r2.iterations,
            r.qp_iterations + r2.qp_iterations,
        );
        let left_it = r2.status.is_success() && lower;
        if left_it {
            log.line(&format!(
                "SQP: left the saddle: objective {:.10e} (was {:.10e})",
                nlp.objective_display(r2.objective),
                nlp.objective_display(r.objective)
            ));
            r = r2;
        } else {
            log.line(&format!(
                "SQP: the solve from beside the saddle ended {} at {:.10e}: the saddle point is kept",
                r2.status,
                nlp.objective_display(r2.objective)
            ));
        }
        r.iterations = iterations;
        r.qp_iterations = qp_iterations;
        if !left_it {
            break;
        }
    }
    // the checks' time too
    r.seconds = start.elapsed().as_secs_f64();
    r
}

/// How many times a solve may leave a saddle point.
const SADDLE_ESCAPES: usize = 2;

/// A point beside the saddle `r.x` along the negative curvature (either
/// way) with a lower l1 merit `f + nu * violation` (`nu` above the largest
/// multiplier): for the largest of the steps 1, 1/2, ... 1/256 (scaled
/// variables, the direction of unit length) that has one, the lowest-merit
/// point among the step and up to three least-norm corrections of it back
/// onto the active constraints. Along the direction alone the merit rises
/// with the constraints' curvature; back on them the objective falls by
/// about the eigenvalue times step^2 / 2.
fn leave_saddle(nlp: &dyn Nlp, r: &SqpResult, nc: &NegativeCurvature) -> Option<Vec<f64>> {
    let (n, m) = (nlp.n(), nlp.m());
    let (xl, xu) = nlp.variable_bounds();
    let (cl, cu) = nlp.constraint_bounds();
    let nu = 1.0 + norm_inf(&r.lambda);
    // the merit and the constraint values at x
    let merit = |x: &[f64]| -> Option<(f64, Vec<f64>)> {
        let f = nlp.objective(x).ok()?;
        let mut c = vec![0.0; m];
        nlp.constraints(x, &mut c).ok()?;
        let v = f + nu * violation(&c, cl, cu).0;
        v.is_finite().then_some((v, c))
    };
    let m0 = merit(&r.x)?.0;
    let mut a = 1.0;
    for _ in 0..9 {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for sign in [1.0, -1.0] {
            let mut x: Vec<f64> = (0..n)
                .map(|j| (r.x[j] + sign * a * nc.direction[j]).clamp(xl[j], xu[j]))
                .collect();
            for round in 0..=3 {
                let Some((v, c)) = merit(&x) else { break };
                if v < m0 && best.as_ref().is_none_or(|b| v < b.0) {
                    best = Some((v, x.clone()));
                }
                if round == 3 {
                    break;
                }
                let res: Vec<f64> = nc.active.iter().map(|&(i, b)| c[i] - b).collect();
                let dx = nc.correction(&res, n);
                for j in 0..n {
                    x[j] = (x[j] + dx[j]).clamp(xl[j], xu[j]);
                }
            }
        }
        if let Some((_, x)) = best {
            return Some(x);
        }
        a *= 0.5;
    }
    None
}

/// [`solve_from`] without the second-order check.
fn solve_once(
    nlp: &dyn Nlp,
    x0: &[f64],
    lambda0: Option<&[f64]>,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> SqpResult {
    let start = Instant::now();
    let log = Log { observer, start };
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
        saddle: None,
        elastic_restart: false,
    };
    // a stop before the first iteration, said in the log too
    let early = |mut r: SqpResult, status: SqpStatus, why: String| {
        log.line(&format!("SQP: {status} at the initial point: {why}"));
        r.status = status;
        r.message = Some(why);
        r.seconds = start.elapsed().as_secs_f64();
        r
    };
    if let Err(e) = settings.validate() {
        let status = result.status;
        return early(result, status, e.to_string());
    }
    let fail = |r: SqpResult, e: EvalError| early(r, SqpStatus::NumericalError, e.to_string());
    let x: Vec<f64> = (0..n).map(|j| x0[j].max(xl[j]).min(xu[j])).collect();
    if let Some(j) = x.iter().position(|v| !v.is_finite()) {
        let status = result.status;
        let why = format!(
            "the initial point is not finite at {}",
            nlp.variable_name(j)
        );
        return early(result, status, why);
    }
    let eval = |x: Vec<f64>| -> Result<Point, EvalError> {
        let f = nlp.objective(&x)?;
        let mut c = vec![0.0; m];
        nlp.constraints(&x, &mut c)?;
        Ok(Point { x, f, c })
    };
    let mut cur = match eval(x) {
        Ok(p) => p,
        Err(e) => return fail(result, e),
    };
    let mut g = vec![0.0; n];
    if let Err(e) = nlp.gradient(&cur.x, &mut g) {
        return fail(result, e);
    }
    let mut jac = Assembler::new(m, n, nlp.jacobian_structure());
    let mut jv = vec![0.0; nlp.jacobian_structure().len()];
    if let Err(e) = nlp.jacobian(&cur.x, &mut jv) {
        return fail(result, e);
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
    let mut hess_raw = HessianAssembly::new(n, elements);
    let lambda0 = lambda0.filter(|l| l.len() == m && l.iter().all(|v| v.is_finite()));
    let mut lambda = match lambda0 {
        Some(l) => l.to_vec(),
        None => least_squares_multipliers(&g, &jac.matrix, (&cl, &cu), 1e3),
    };
    let mut zb = vec![0.0; n];
    let mut nu: f64 = settings.elastic_penalty;
    // elastic QPs in a row (the restoration's counted) whose steps stay
    // inside the safety box
    let mut elastic_streak = 0usize;
    let mut acceptable = 0;
    let mut infeasible_steps = 0;
    // the filter: (violation, objective) pairs no trial point may be dominated by
    let mut filter: Vec<(f64, f64)> = vec![];
    let mut restoring = false;
    // proximal term mu * I added to the QP's Hessian: large while the
    // model is poor (steps cut back), driven to zero by full steps
    let mut mu: f64 = 10.0;
    let mut restore_from = 0.0;
    // whether the restoration started within the constraint tolerance
    let mut restore_feasible = false;
    let theta0 = violation(&cur.c, &cl, &cu).0;
    let mut best: Option<(f64, f64, Vec<f64>, Vec<f64>)> = None; // (theta, f, x, lambda)
    let mut last_step = (0.0, 0.0);
    let mut flags = String::new();
    let mut prev_act: Option<ActiveSet> = None;
    // the active set of the last iteration's Newton step, if it took one
    let mut newton_act: Option<ActiveSet> = None;
    // the largest of the KKT errors at the last iteration
    let mut last_err = f64::INFINITY;
    // ends the solve with `status` and the best iterate seen
    macro_rules! stop_best {
        ($status:expr, $message:expr) => {{
            let r = done_best($status, $message, result, &best, cur, &lambda, &zb, start);
            return finish(nlp, r, &cl, &cu, &log);
        }};
    }
    observer.observe(&Event::SqpStart);
    for iter in 0..=settings.max_iter {
        // --- optimality at the current point
        let mut r = g.clone();
        jac.matrix.tr_mul_add(&lambda, &mut r);
        // Each bound's multiplier is the one that makes its share of the KKT
        // error smallest. Within 1e-6 (relative) of a bound it is -r (its
        // sign permitting). Within 1e-3 (WIDE) it is still -r when r pushes
        // the variable into that bound: the complementarity below charges
        // |r| times the distance, a thousandth of the |r| the dual
        // infeasibility would charge with none. Bryson-Denham's last mesh
        // with tol 1e-8: its bounds on the constrained arc sat 1e-6 to 1e-5
        // from the QP's (interior-point) answers, and the dual infeasibility
        // counted their multipliers in full (2e-7 to 4e-6, 10 iterations
        // without reaching 1e-8; Solved in 5 now). Any distance below 1
        // would lower the error measure, but with 1 the PROPT Goddard
        // stopped sooner on its ill-conditioned singular arc, 3.4e-6 from
        // its reference instead of 9e-7.
        let act = 1e-6;
        const WIDE: f64 = 1e-3;
        let mut bound_comp: f64 = 0.0;
        for j in 0..n {
            // within 1e-6 of bound `b`, or within WIDE with r pushing into it
            let at = |dist: f64, b: f64, pushed: bool| {
                b.is_finite()
                    && (dist <= act * (1.0 + b.abs()) || (pushed && dist < WIDE * (1.0 + b.abs())))
            };
            let at_lo = at(cur.x[j] - xl[j], xl[j], r[j] > 0.0);
            let at_hi = at(xu[j] - cur.x[j], xu[j], r[j] < 0.0);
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
        observer.observe(&Event::SqpIteration(&SqpIterate {
            iteration: iter,
            objective: nlp.objective_display(cur.f),
            primal_infeasibility: pr,
            dual_infeasibility: du,
            step: last_step.0,
            alpha: last_step.1,
            qp_iterations: result.qp_iterations,
            seconds: log.start.elapsed().as_secs_f64(),
            flags: flags.clone(),
        }));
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
        // within 100 x the tolerances: "acceptable"
        let near = pr <= 100.0 * settings.constr_tol
            && du <= 100.0 * settings.tol
            && comp <= 100.0 * settings.tol;
        if near {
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
            stop_best!(SqpStatus::MaxIterations, None);
        }
        if start.elapsed().as_secs_f64() > settings.time_limit {
            stop_best!(SqpStatus::TimeLimit, None);
        }

        // the local phase (Newton's step on the QP's active set with the
        // exact Hessian) is tried after a full step
        let try_newton = !bfgs && last_step.1 >= 1.0;
        // --- the QP's Hessian
        if !bfgs {
            if let Err(e) = nlp.hessian(&cur.x, 1.0, &lambda, &mut hvals) {
                stop_best!(SqpStatus::NumericalError, Some(e.to_string()));
            }
            if try_newton {
                hess_raw.fill(elements, &hvals, 0.0);
            }
            for (el, v) in elements.iter().zip(hvals.iter_mut()) {
                convexify(v, el.indices.len(), settings.min_eigenvalue);
            }
        }
        hess.fill(elements, &hvals, settings.min_eigenvalue + mu);

        // --- filter line search (Waechter and Biegler): a trial point is
        // taken when it is acceptable to the filter and improves the
        // violation or the objective enough; when the step promises descent
        // and the point is nearly feasible, the Armijo condition on f decides.
        // A second-order correction is tried before the full step is cut.
        let theta_max = 1e4 * theta0.max(1.0);
        let theta_min = 1e-4 * theta0.max(1.0);
        let eta = settings.armijo;
        let (gamma_t, gamma_f) = (1e-5, 1e-5);
        let trial = |d: &[f64], alpha: f64| -> Option<(Point, f64)> {
            let xt: Vec<f64> = (0..n)
                .map(|j| (cur.x[j] + alpha * d[j]).max(xl[j]).min(xu[j]))
                .collect();
            let p = eval(xt).ok()?;
            let (th, _) = violation(&p.c, &cl, &cu);
            (th.is_finite() && p.f.is_finite()).then_some((p, th))
        };
        // Some(f_type) when the trial point may be taken
        let judge = |th: f64, f: f64, alpha: f64, gd: f64| -> Option<bool> {
            if restoring {
                return (th <= (1.0 - 1e-4 * alpha) * theta).then_some(false);
            }
            if th > theta_max || !filter_accepts(&filter, th, f) {
                return None;
            }
            let switching = gd < 0.0 && alpha * (-gd).powf(2.3) > theta.powf(1.1);
            if switching && theta <= theta_min {
                return (f <= cur.f + eta * alpha * gd).then_some(true);
            }
            (th <= (1.0 - gamma_t) * theta || f <= cur.f - gamma_f * theta).then_some(false)
        };
        // Newton's step on an active set (a few rounds of changes to it),
        // if it fits the box and the line search takes it in full
        let newton_on =
            |act: &mut ActiveSet, bound: f64| -> Option<(Point, Vec<f64>, bool, Vec<f64>)> {
                let mut step = None;
                for _ in 0..NEWTON_ROUNDS {
                    if act.changes > NEWTON_CHANGES {
                        break;
                    }
                    match newton_step(
                        &hess_raw.assembler.matrix,
                        &g,
                        &jac.matrix,
                        &cur.c,
                        (&cl, &cu),
                        &cur.x,
                        (&xl, &xu),
                        act,
                    ) {
                        Ok(s) => {
                            step = Some(s);
                            break;
                        }
                        Err(true) => continue,
                        Err(false) => break,
                    }
                }
                let (de, le) = step?;
                if norm_inf(&de) > bound {
                    return None;
                }
                let (p, th) = trial(&de, 1.0)?;
                let f_type = judge(th, p.f, 1.0, dot(&g, &de))?;
                Some((p, le, f_type, de))
            };
        // after an accepted Newton step the next one is tried first, on the
        // active set that step ended with: when the line search takes it,
        // no QP is solved this iteration (each QP costs 10-12
        // factorizations, a Newton step one)
        let mut early = None;
        let err = pr.max(du).max(comp);
        let converging = err <= 0.1 * last_err;
        last_err = err;
        if let (true, Some(prev)) = (try_newton && converging && !restoring, newton_act.take()) {
            let mut act = prev;
            act.changes = 0;
            act.pinned_rows.iter_mut().for_each(|p| *p = false);
            act.pinned_vars.iter_mut().for_each(|p| *p = false);
            if let Some(found) = newton_on(&mut act, settings.initial_step_bound) {
                early = Some((found, act));
            }
        }
        // --- the step: the QP (elastic with the penalty nu when its
        // constraints are inconsistent) inside the safety box, cut tenfold
        // while the QP has no usable answer
        let lo: Vec<f64> = (0..m).map(|i| cl[i] - cur.c[i]).collect();
        let hi: Vec<f64> = (0..m).map(|i| cu[i] - cur.c[i]).collect();
        let mut qp_message = String::new();
        let mut found: Option<(Vec<f64>, Vec<f64>, bool)> = early
            .as_ref()
            .map(|((_, le, _, de), _)| (de.clone(), le.clone(), false));
        let mut bound = settings.initial_step_bound;
        // the restoration's elastic QP weighs the objective next to nothing
        let mut nu_restore = 1e6;
        let mut lb: Vec<f64> = vec![];
        let mut ub: Vec<f64> = vec![];
        for _ in 0..if found.is_some() { 0 } else { 6 } {
            lb = (0..n).map(|j| (xl[j] - cur.x[j]).max(-bound)).collect();
            ub = (0..n).map(|j| (xu[j] - cur.x[j]).min(bound)).collect();
            match qp_step(
                qp,
                &hess.assembler.matrix,
                &g,
                &jac.matrix,
                (&lo, &hi),
                (&lb, &ub),
                theta,
                (&cur.c, &cl, &cu),
                if restoring { &mut nu_restore } else { &mut nu },
                restoring,
                &mut result.qp_iterations,
                observer,
            ) {
                Ok(step) => {
                    found = Some(step);
                    break;
                }
                Err(msg) => {
                    qp_message = msg;
                    bound *= 0.1;
                }
            }
        }
        // a step at the safety box is a scaling matter (a state that must
        // travel far in scaled units: the steps reach the box whatever the
        // penalty), not one of the penalty
        if found
            .as_ref()
            .is_some_and(|f| f.2 && norm_inf(&f.0) < 0.99 * bound)
        {
            elastic_streak += 1;
        } else {
            elastic_streak = 0;
        }
        // a long elastic phase on a small initial penalty: the early steps
        // traded feasibility for the objective and left it where the
        // linearizations stay inconsistent; `solve_from` starts again
        if elastic_streak >= ELASTIC_STREAK
            && settings.elastic_penalty < RESTART_PENALTY
            && iter + ELASTIC_STREAK < settings.max_iter
        {
            // the steps taken so far count; the result is only a signal
            // (not reported: `solve_from` says why it starts again)
            result.elastic_restart = true;
            result.iterations = iter + 1;
            return done_best(
                SqpStatus::LocallyInfeasible,
                None,
                result,
                &best,
                cur,
                &lambda,
                &zb,
                start,
            );
        }
        let Some((d, lam_qp, elastic)) = found else {
            let status = if near {
                SqpStatus::SolvedAcceptable
            } else {
                SqpStatus::QpFailed
            };
            stop_best!(status, Some(qp_message));
        };
        let mut jd = vec![0.0; m];
        jac.matrix.mul_add(&d, &mut jd);
        let clin: Vec<f64> = (0..m).map(|i| cur.c[i] + jd[i]).collect();
        let (theta_lin, _) = violation(&clin, &cl, &cu);
        if elastic {
            flags.push('e');
            if theta > settings.constr_tol
                && theta - theta_lin <= 1e-8 * theta.max(1.0)
                && nu >= 1e8
            {
                infeasible_steps += 1;
                if infeasible_steps >= 3 {
                    let why = "the linearized constraints are inconsistent and no step reduces their violation";
                    stop_best!(SqpStatus::LocallyInfeasible, Some(why.into()));
                }
            }
        } else {
            infeasible_steps = 0;
        }
        let gd = dot(&g, &d);
        let tiny = norm_inf(&d) <= 1e-14 * (1.0 + norm_inf(&cur.x));
        let mut accepted: Option<(Point, Vec<f64>, f64, bool)> = None;
        if let Some(((p, le, f_type, _), act)) = early {
            flags.push('n');
            accepted = Some((p, le, 1.0, f_type));
            prev_act = Some(act.clone());
            newton_act = Some(act);
        } else {
            // the QP's active set, and whether it has settled: Newton's step on
            // an active set that is still moving is rarely accepted, and an
            // accepted one can be far off (from the PSO seed one took tf to its
            // bound with violations of 6e3); each attempt costs factorizations
            let qp_act = (!elastic && !restoring).then(|| {
                ActiveSet::of_qp(&cur.c, &jd, (&cl, &cu), &lam_qp, &cur.x, &d, (&xl, &xu))
            });
            let settled = match (&qp_act, &prev_act) {
                (Some(a), Some(p)) => a.differences(p) <= SETTLED_CHANGES,
                _ => false,
            };
            if let (true, Some(qa)) = (try_newton && settled && !tiny, &qp_act) {
                let mut act = qa.clone();
                if let Some((p, le, f_type, _)) = newton_on(&mut act, bound) {
                    flags.push('n');
                    accepted = Some((p, le, 1.0, f_type));
                    newton_act = Some(act);
                }
            }
            prev_act = qp_act;
        }
        let mut alpha = 1.0;
        while accepted.is_none() && alpha >= 1e-8 {
            if let Some((p, th)) = trial(&d, alpha) {
                if tiny {
                    accepted = Some((p, lam_qp.clone(), alpha, true));
                    break;
                }
                if let Some(f_type) = judge(th, p.f, alpha, gd) {
                    accepted = Some((p, lam_qp.clone(), alpha, f_type));
                    break;
                }
                // second-order correction with the constraint values at x + d
                if alpha == 1.0 && !elastic && th >= theta {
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
                    if s2.status.usable() && s2.d.iter().all(|v| v.is_finite()) {
                        if let Some((ps, ths)) = trial(&s2.d, 1.0) {
                            if let Some(f_type) = judge(ths, ps.f, 1.0, gd) {
                                flags.push('s');
                                accepted = Some((ps, s2.y, 1.0, f_type));
                                break;
                            }
                        }
                    }
                }
            }
            alpha *= 0.5;
        }
        let Some((next, lam_new, alpha, f_type)) = accepted else {
            if near {
                stop_best!(SqpStatus::SolvedAcceptable, None);
            }
            if !restoring && theta > 0.0 {
                // no acceptable point along d: restore feasibility, taking
                // this point into the filter so the restoration cannot return to it
                filter.push((theta, cur.f));
                restoring = true;
                restore_from = theta;
                restore_feasible = pr <= settings.constr_tol;
                flags.push('R');
                continue;
            }
            // a restoration that started within the constraint tolerance
            // says nothing about infeasibility: its failure there was
            // reported as LocallyInfeasible (the AUV's ninth hp mesh, from a
            // violation of 7e-13)
            stop_best!(
                if restoring && !restore_feasible {
                    SqpStatus::LocallyInfeasible
                } else {
                    SqpStatus::LineSearchFailed
                },
                Some(if restoring && !restore_feasible {
                    "the feasibility restoration found no point that reduces the violation".into()
                } else if restoring {
                    "the line search found no acceptable point along the step, and the restoration none with a smaller violation (the point satisfies the constraints to the tolerance)".into()
                } else {
                    "the line search found no acceptable point along the step".into()
                })
            );
        };
        // a step that reaches the box says the QP's model is flat there (an
        // LP-like QP, its multipliers taken by the box): more proximal weight
        let at_box = norm_inf(&d) >= 0.99 * bound;
        mu = if at_box {
            (mu.max(1e-4) * 10.0).min(1e8)
        } else if alpha >= 1.0 {
            if mu * 0.1 < 1e-12 {
                0.0
            } else {
                mu * 0.1
            }
        } else {
            (mu * if alpha < 0.1 { 10.0 } else { 3.0 }).clamp(1e-4, 1e8)
        };
        if restoring {
            let th = violation(&next.c, &cl, &cu).0;
            if th <= 0.9 * restore_from && filter_accepts(&filter, th, next.f) {
                restoring = false;
            }
        } else if !f_type {
            filter.push(((1.0 - gamma_t) * theta, cur.f - gamma_f * theta));
        }
        let step: Vec<f64> = (0..n).map(|j| next.x[j] - cur.x[j]).collect();
        let sn = norm_inf(&step);
        // the multipliers take the QP's (full) estimate
        for (l, ln) in lambda.iter_mut().zip(&lam_new) {
            *l += alpha * (ln - *l);
        }
        last_step = (sn, alpha);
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
            stop_best!(SqpStatus::NumericalError, Some(e.to_string()));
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

/// One QP step: the plain QP, or when it has no usable answer the elastic
/// QP with the penalty raised until the linearized violation at least
/// halves. Returns (step, multipliers, elastic) and updates the merit's
/// penalty `nu` from the multipliers: up at once, down gradually (a penalty
/// left high after an elastic phase stalls the steps).
#[allow(clippy::too_many_arguments)]
fn qp_step(
    qp: &mut dyn QpSolver,
    p: &Csc,
    g: &[f64],
    jac: &Csc,
    (lo, hi): (&[f64], &[f64]),
    (lb, ub): (&[f64], &[f64]),
    theta: f64,
    (c, cl, cu): (&[f64], &[f64], &[f64]),
    nu: &mut f64,
    restoring: bool,
    qp_iterations: &mut usize,
    observer: &dyn Observer,
) -> Result<(Vec<f64>, Vec<f64>, bool), String> {
    let (n, m) = (g.len(), lo.len());
    if !restoring {
        let data = QpData {
            p,
            q: g,
            a: jac,
            l: lo,
            u: hi,
            lb,
            ub,
        };
        let s0 = qp.solve(&data);
        observer.observe(&Event::SqpDebug(&format!(
            "qp: {:?} after {} iterations",
            s0.status, s0.iterations
        )));
        *qp_iterations += s0.iterations;
        if s0.status.usable() && s0.d.iter().all(|v| v.is_finite()) {
            let want = (1.1 * norm_inf(&s0.y) + 1e-6).min(1e12);
            *nu = if want > *nu {
                want
            } else {
                want.max(0.5 * *nu)
            };
            return Ok((s0.d, s0.y, false));
        }
    }
    let mut found = None;
    for _ in 0..5 {
        // scaled by 1/nu: min (d'Bd/2 + g'd)/nu + 1'v + 1'w
        let mut el = Elastic::new(p, jac, 1e-8);
        let nnz_p = p.nnz();
        el.p.nzval[..nnz_p].iter_mut().for_each(|v| *v /= *nu);
        let mut q: Vec<f64> = g.iter().map(|v| v / *nu).collect();
        q.extend(std::iter::repeat_n(1.0, 2 * m));
        let big = 1e3 * (1.0 + theta);
        let mut lbe = lb.to_vec();
        lbe.extend(std::iter::repeat_n(0.0, 2 * m));
        let mut ube = ub.to_vec();
        ube.extend(std::iter::repeat_n(big, 2 * m));
        let data = QpData {
            p: &el.p,
            q: &q,
            a: &el.a,
            l: lo,
            u: hi,
            lb: &lbe,
            ub: &ube,
        };
        let mut s1 = qp.solve(&data);
        observer.observe(&Event::SqpDebug(&format!(
            "elastic qp: {:?} after {} iterations (penalty {:.1e})",
            s1.status, s1.iterations, *nu
        )));
        *qp_iterations += s1.iterations;
        if !s1.status.usable() || s1.d.iter().any(|v| !v.is_finite()) {
            return match found {
                Some(f) => Ok(f),
                None => Err(format!(
                    "the {} QP (elastic) ended with {:?}",
                    qp.name(),
                    s1.status
                )),
            };
        }
        s1.d.truncate(n);
        s1.y.iter_mut().for_each(|v| *v *= *nu);
        let mut jd = vec![0.0; m];
        jac.mul_add(&s1.d, &mut jd);
        let clin: Vec<f64> = (0..m).map(|i| c[i] + jd[i]).collect();
        let (th_lin, _) = violation(&clin, cl, cu);
        let enough = th_lin <= 0.5 * theta || *nu >= 1e8;
        found = Some((s1.d, s1.y, true));
        if enough {
            break;
        }
        *nu = (*nu * 10.0).min(1e8);
    }
    found.ok_or_else(|| format!("the {} QP (elastic) found no step", qp.name()))
}

/// True if no filter entry dominates `(theta, f)`.
fn filter_accepts(filter: &[(f64, f64)], theta: f64, f: f64) -> bool {
    filter.iter().all(|&(t, g)| theta < t || f < g)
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
