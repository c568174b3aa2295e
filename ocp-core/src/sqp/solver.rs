//! The SQP driver: a filter line-search SQP with a proximal term, a
//! second-order correction, an elastic QP when the linearized constraints
//! are inconsistent, a feasibility restoration, and Newton steps on the
//! QP's active set for the local phase. Every QP answer is checked (its
//! status, and that the step is finite) before it is used.

use super::elastic::restart_if_elastic;
use super::line_search::Judge;
use super::log::Log;
use super::result::SqpResult;
use super::saddle::escape_saddles;
use super::workspace::{Stop, Workspace};
use super::{HessianMode, SqpSettings, SqpStatus};
use crate::nlp::Nlp;
use crate::observe::{Event, Observer, Silent};
use crate::qp::QpSolver;
use crate::sparse::norm_inf;
use std::time::Instant;

/// A trial or current point: the variables, the objective, the constraints.
pub(super) struct Point {
    pub(super) x: Vec<f64>,
    pub(super) f: f64,
    pub(super) c: Vec<f64>,
}

/// Violation of `cl <= c <= cu`: (l1 sum, max).
pub(super) fn violation(c: &[f64], cl: &[f64], cu: &[f64]) -> (f64, f64) {
    let mut s = 0.0;
    let mut m: f64 = 0.0;
    for i in 0..c.len() {
        let v = (cl[i] - c[i]).max(c[i] - cu[i]).max(0.0);
        s += v;
        m = m.max(v);
    }
    (s, m)
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves the NLP from `x0` with the given QP backend, reporting nothing.
pub fn solve(
    nlp: &dyn Nlp,
    x0: &[f64],
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
) -> SqpResult {
    solve_from(nlp, x0, Start::Estimated, settings, qp, &Silent)
}

/// The constraint multipliers a solve starts from.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// Least-squares estimates at the initial point.
    Estimated,
    /// Multipliers near the initial point's (a previous mesh's mapped onto
    /// this one): the first QP starts from the working set they say.
    Near(&'a [f64]),
    /// An answer's multipliers on this same NLP, or on one that differs
    /// only in its data (a solve continued to a tighter tolerance, a
    /// re-plan): Newton's step on the active set they say is tried before
    /// any QP, where near such an answer it is the whole iteration.
    Answer(&'a [f64]),
}

impl<'a> Start<'a> {
    /// The multipliers, if given.
    pub fn lambda(self) -> Option<&'a [f64]> {
        match self {
            Start::Estimated => None,
            Start::Near(l) | Start::Answer(l) => Some(l),
        }
    }
}

/// [`solve`] from `x0` with the constraint multipliers `start` says (an
/// unusable vector, of the wrong length or not finite, counts as none:
/// least-squares estimates). Each iteration and each note goes to
/// `observer`.
pub fn solve_from(
    nlp: &dyn Nlp,
    x0: &[f64],
    lambda0: Start<'_>,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> SqpResult {
    let start = Instant::now();
    let log = Log { observer, start };
    let r = solve_once(nlp, x0, lambda0, settings, qp, observer);
    let mut r = restart_if_elastic(nlp, x0, lambda0, settings, qp, &log, r);
    if !settings.second_order || settings.hessian == HessianMode::Bfgs || r.second_order_shown {
        r.seconds = start.elapsed().as_secs_f64();
        return r;
    }
    let mut r = escape_saddles(nlp, r, settings, qp, &log);
    // the checks' time too
    r.seconds = start.elapsed().as_secs_f64();
    r
}

/// [`solve_from`] without the second-order check: the iterations of the
/// filter line-search SQP on a [`Workspace`].
pub(super) fn solve_once(
    nlp: &dyn Nlp,
    x0: &[f64],
    lambda0: Start<'_>,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> SqpResult {
    let log = Log {
        observer,
        start: Instant::now(),
    };
    let mut ws = match Workspace::try_new(nlp, x0, lambda0.lambda(), settings, log) {
        Ok(ws) => ws,
        Err(stop) => return *stop,
    };
    observer.observe(&Event::SqpStart);
    // multipliers of a previous answer (a re-plan, a refined mesh, a
    // solve continued) say its working set: the first QP starts there
    if lambda0.lambda().is_some_and(|l| l.len() == ws.m) {
        let (rows, vars) = ws.working_set();
        qp.hint_working_set(&rows, &vars);
        // and an answer's set gets Newton's step before any QP (multipliers
        // mapped from another mesh say that mesh's active set only roughly:
        // there the QP picks the set)
        if !ws.bfgs && matches!(lambda0, Start::Answer(_)) {
            ws.newton_act = Some(ws.answer_set());
            ws.answer_act = true;
        }
    }
    match iterate(&mut ws, qp) {
        Ok(never) => match never {},
        Err(stop) => *stop,
    }
}

/// The iterations, until one of them stops the solve.
fn iterate(ws: &mut Workspace, qp: &mut dyn QpSolver) -> Result<std::convert::Infallible, Stop> {
    let settings = ws.settings;
    for iter in 0..=settings.max_iter {
        let k = ws.measure(iter);
        ws.stop_test(&k, iter)?;
        ws.second_order_shown = false;
        let near = ws.near(&k);
        // the local phase (Newton's step on the QP's active set with the
        // exact Hessian) is tried after a full step
        let try_newton = !ws.bfgs && (ws.last_step.1 >= 1.0 || ws.answer_act);
        ws.update_hessian(try_newton)?;
        let judge = Judge::new(ws, &k);
        let early = ws.newton_first(&judge, &k, try_newton);
        let given = early
            .as_ref()
            .map(|((_, le, _, _), de, _)| (de.clone(), le.clone(), false));
        let step = ws.qp_in_box(qp, k.theta, given);
        ws.elastic_streak_stop(&step, iter)?;
        let Some((d, lam_qp, elastic)) = step.found else {
            let status = if near {
                SqpStatus::SolvedAcceptable
            } else {
                SqpStatus::QpFailed
            };
            return Err(ws.stop_best(status, Some(step.message)));
        };
        let mut jd = vec![0.0; ws.m];
        ws.jac.matrix.mul_add(&d, &mut jd);
        let clin: Vec<f64> = (0..ws.m).map(|i| ws.cur.c[i] + jd[i]).collect();
        let (theta_lin, _) = violation(&clin, &ws.cl, &ws.cu);
        ws.infeasible_stop(k.theta, theta_lin, elastic)?;
        let gd = dot(&ws.g, &d);
        let tiny = norm_inf(&d) <= 1e-14 * (1.0 + norm_inf(&ws.cur.x));
        let qd = (d.as_slice(), lam_qp.as_slice(), jd.as_slice());
        let mut accepted = if let Some((a, _, act)) = early {
            ws.flags.push('n');
            ws.prev_act = Some(act.clone());
            ws.newton_act = Some(act);
            Some(a)
        } else {
            ws.newton_on_qp_set(&judge, qd, step.bound, elastic, try_newton, tiny)
        };
        if accepted.is_none() {
            accepted = ws.backtrack(qp, &judge, qd, (&step.lb, &step.ub), gd, elastic, tiny);
        }
        match accepted {
            Some(a) => ws.accept(&k, a, &d, step.bound)?,
            None => ws.no_point_found(&k, near)?,
        }
    }
    unreachable!("the loop returns at max_iter")
}
