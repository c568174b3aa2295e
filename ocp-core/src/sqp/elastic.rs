//! The elastic QP, for steps whose linearized constraints are
//! inconsistent, and the restart of a solve whose elastic phase ran long.

use super::log::Log;
use super::result::SqpResult;
use super::solver::{solve_once, violation, Start};
use super::workspace::{Stop, Workspace};
use super::{SqpSettings, SqpStatus};
use crate::nlp::Nlp;
use crate::observe::{Event, Observer};
use crate::qp::{QpData, QpSolver};
use crate::sparse::{norm_inf, Csc};

/// Elastic QPs in a row (with steps inside the safety box) after which a
/// solve started with an elastic penalty below [`RESTART_PENALTY`] starts
/// again from its initial point with that penalty: successful solves have
/// short elastic runs, solves lost to an early trade of feasibility for
/// the objective have long ones (docs/benchmarks.md has the counts).
pub const ELASTIC_STREAK: usize = 10;
/// The elastic penalty of a solve started again after [`ELASTIC_STREAK`].
pub const RESTART_PENALTY: f64 = 1e4;
/// Elastic steps in a row that together cut the violation by less than
/// [`STALL_DECREASE`] (relative) end a solve that cannot start again as
/// `LocallyInfeasible`: the iterates sit at a stationary point of the
/// violation, or creep along a valley of it that no step count will cross.
pub const STALL_STEPS: usize = 10;
/// See [`STALL_STEPS`].
pub const STALL_DECREASE: f64 = 0.01;
/// Elastic steps in a row, with the penalty at least [`RESTART_PENALTY`]
/// (the objective weighed next to nothing), in which neither
/// the elastic QP's linearized violation nor the step cut the violation
/// by [`FLAT_DECREASE`] (relative): `LocallyInfeasible` without waiting for
/// [`STALL_STEPS`], since the first-order model itself says no step can.
pub const FLAT_STEPS: usize = 3;
/// See [`FLAT_STEPS`].
pub const FLAT_DECREASE: f64 = 0.05;
/// The elastic penalty's cap: the objective weighed nothing.
pub const PENALTY_CAP: f64 = 1e8;
/// Elastic steps in a row, with the penalty at least [`RESTART_PENALTY`],
/// whose QPs put the least violation a step can reach to first order at
/// one positive value (within [`SETTLED_CHANGE`], relative) and at least
/// [`SETTLED_SHARE`] of the violation itself, the last of them with the
/// penalty at [`PENALTY_CAP`]: `LocallyInfeasible`. The iterates then only
/// close in on that value, a few percent a step, which the rules above
/// would wait out.
pub const SETTLED_STEPS: usize = 5;
/// See [`SETTLED_STEPS`].
pub const SETTLED_CHANGE: f64 = 0.01;
/// See [`SETTLED_STEPS`].
pub const SETTLED_SHARE: f64 = 0.4;
/// Plain QPs in a row found inconsistent after which the elastic QP is
/// solved directly, [`SKIP_PLAIN`] times before the plain QP is tried
/// again: in a long elastic run each plain try costs a full QP solve to
/// learn what the last ones said, and trying it every third iteration keeps
/// the full steps to feasibility once the constraints are consistent.
const SKIP_PLAIN_AFTER: usize = 5;
/// See [`SKIP_PLAIN_AFTER`].
const SKIP_PLAIN: usize = 2;
/// The elastic QP: `min q'd + rho (1'v + 1'w)` with `l <= J d + v - w <= u`,
/// a `v` only on rows with a finite lower side and a `w` only on rows with
/// a finite upper one (the other would only raise the cost and the
/// violation, so it is zero at the answer: a path constraint `g >= 0`
/// needs one slack, not two).
struct Elastic {
    p: Csc,
    a: Csc,
    /// Elastic variables.
    k: usize,
}

impl Elastic {
    /// `reg` is a small curvature on the elastic variables: it keeps the
    /// QP strictly convex, which interior-point and ADMM solvers need here.
    fn new(p: &Csc, j: &Csc, (lo, hi): (&[f64], &[f64]), reg: f64) -> Elastic {
        let (n, m) = (p.ncols, j.nrows);
        let slacks: Vec<(usize, f64)> = (0..m)
            .filter(|&i| lo[i].is_finite())
            .map(|i| (i, 1.0))
            .chain((0..m).filter(|&i| hi[i].is_finite()).map(|i| (i, -1.0)))
            .collect();
        let k = slacks.len();
        let mut pc = p.clone();
        pc.ncols = n + k;
        pc.nrows = n + k;
        for q in 0..k {
            pc.rowval.push(n + q);
            pc.nzval.push(reg);
            pc.colptr.push(pc.rowval.len());
        }
        let mut a = j.clone();
        a.ncols = n + k;
        for &(i, sign) in &slacks {
            a.rowval.push(i);
            a.nzval.push(sign);
            a.colptr.push(a.rowval.len());
        }
        Elastic { p: pc, a, k }
    }
}

/// One QP step: the plain QP, or when it has no usable answer (or
/// `elastic_only`) the elastic QP with the penalty raised until the
/// linearized violation at least halves, or until raising it no longer
/// lowers that violation by [`FLAT_DECREASE`]. Returns (step, multipliers,
/// elastic) and updates the merit's penalty `nu` from the multipliers: up
/// at once, down gradually (a penalty left high after an elastic phase
/// stalls the steps).
#[allow(clippy::too_many_arguments)]
pub(super) fn qp_step(
    qp: &mut dyn QpSolver,
    p: &Csc,
    g: &[f64],
    jac: &Csc,
    (lo, hi): (&[f64], &[f64]),
    (lb, ub): (&[f64], &[f64]),
    theta: f64,
    (c, cl, cu): (&[f64], &[f64], &[f64]),
    nu: &mut f64,
    elastic_only: bool,
    qp_iterations: &mut usize,
    observer: &dyn Observer,
) -> Result<(Vec<f64>, Vec<f64>, bool), String> {
    let (n, m) = (g.len(), lo.len());
    if !elastic_only {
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
        observer.observe(&Event::QpSolved {
            status: s0.status,
            iterations: s0.iterations,
            elastic_penalty: None,
        });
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
    let mut last_lin: Option<f64> = None;
    for _ in 0..5 {
        // scaled by 1/nu: min (d'Bd/2 + g'd)/nu + 1'v + 1'w. With the
        // penalty at RESTART_PENALTY or more the steps are about
        // feasibility, and a backend with its own elastic method (the
        // condensed one: rows relaxed, the dynamics met) solves it without
        // the slacks; below it, the slack on every row lets the first
        // steps from a poor guess leave the dynamics unmet, which gets such
        // solves going in fewer iterations (docs/benchmarks.md)
        let mut pn = p.clone();
        pn.nzval.iter_mut().for_each(|v| *v /= *nu);
        let qn: Vec<f64> = g.iter().map(|v| v / *nu).collect();
        let native = if *nu >= RESTART_PENALTY {
            qp.solve_elastic(&QpData {
                p: &pn,
                q: &qn,
                a: jac,
                l: lo,
                u: hi,
                lb,
                ub,
            })
        } else {
            None
        };
        let mut s1 = match native {
            Some(s) => s,
            None => {
                let el = Elastic::new(&pn, jac, (lo, hi), 1e-8);
                let mut q = qn;
                q.extend(std::iter::repeat_n(1.0, el.k));
                let big = 1e3 * (1.0 + theta);
                let mut lbe = lb.to_vec();
                lbe.extend(std::iter::repeat_n(0.0, el.k));
                let mut ube = ub.to_vec();
                ube.extend(std::iter::repeat_n(big, el.k));
                qp.solve(&QpData {
                    p: &el.p,
                    q: &q,
                    a: &el.a,
                    l: lo,
                    u: hi,
                    lb: &lbe,
                    ub: &ube,
                })
            }
        };
        observer.observe(&Event::QpSolved {
            status: s1.status,
            iterations: s1.iterations,
            elastic_penalty: Some(*nu),
        });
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
        // a larger penalty that left the linearized violation where it was
        // says the constraints cannot do better in this box: raising it
        // again would only solve the same QP again
        let flat = last_lin.is_some_and(|l| th_lin >= (1.0 - FLAT_DECREASE) * l);
        last_lin = Some(th_lin);
        let enough = th_lin <= 0.5 * theta || *nu >= PENALTY_CAP || flat;
        found = Some((s1.d, s1.y, true));
        if enough {
            break;
        }
        *nu = (*nu * 10.0).min(PENALTY_CAP);
    }
    found.ok_or_else(|| format!("the {} QP (elastic) found no step", qp.name()))
}

/// Starts the solve `r` again from its initial point with the elastic
/// penalty [`RESTART_PENALTY`] when it stopped after [`ELASTIC_STREAK`]
/// elastic QPs in a row (and time is left), counting both attempts.
pub(super) fn restart_if_elastic(
    nlp: &dyn Nlp,
    x0: &[f64],
    lambda0: Start<'_>,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    log: &Log,
    mut r: SqpResult,
) -> SqpResult {
    let left = settings.time_limit - log.start.elapsed().as_secs_f64();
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
        let mut r2 = solve_once(nlp, x0, lambda0, &again, qp, log.observer);
        r2.iterations += r.iterations;
        r2.qp_iterations += r.qp_iterations;
        r2.elastic_restart = true;
        r = r2;
    }
    r
}

/// How many times an iteration's safety box may grow tenfold when its
/// elastic QP step is held at the box.
const BOX_GROWTHS: usize = 2;

/// A QP step inside the safety box: (step, multipliers, elastic), the box
/// it was found in, its bounds on the step, and the last QP failure.
pub(super) struct BoxedStep {
    pub found: Option<(Vec<f64>, Vec<f64>, bool)>,
    pub bound: f64,
    pub lb: Vec<f64>,
    pub ub: Vec<f64>,
    pub message: String,
}

impl Workspace<'_> {
    /// The QP step (elastic with the penalty `nu` when its constraints are
    /// inconsistent) inside the safety box, cut tenfold while the QP has no
    /// usable answer; `given` (a Newton step already taken) skips the QP.
    pub fn qp_in_box(
        &mut self,
        qp: &mut dyn QpSolver,
        theta: f64,
        given: Option<(Vec<f64>, Vec<f64>, bool)>,
    ) -> BoxedStep {
        let (n, m) = (self.n, self.m);
        let lo: Vec<f64> = (0..m).map(|i| self.cl[i] - self.cur.c[i]).collect();
        let hi: Vec<f64> = (0..m).map(|i| self.cu[i] - self.cur.c[i]).collect();
        let mut message = String::new();
        let mut found = given;
        if found.is_none() {
            self.convexified_hessian();
        }
        let mut bound = self.settings.initial_step_bound;
        // the restoration's elastic QP weighs the objective next to nothing
        let mut nu_restore = 1e6;
        let (mut lb, mut ub) = (vec![], vec![]);
        let mut grown = 0;
        for _ in 0..if found.is_some() { 0 } else { 6 + BOX_GROWTHS } {
            lb = (0..n)
                .map(|j| (self.xl[j] - self.cur.x[j]).max(-bound))
                .collect();
            ub = (0..n)
                .map(|j| (self.xu[j] - self.cur.x[j]).min(bound))
                .collect();
            let nu = if self.restoring {
                &mut nu_restore
            } else {
                &mut self.nu
            };
            let skip = self.inconsistent_run >= SKIP_PLAIN_AFTER && self.plain_skipped < SKIP_PLAIN;
            let elastic_only = self.restoring || skip;
            match qp_step(
                qp,
                &self.hess.assembler.matrix,
                &self.g,
                &self.jac.matrix,
                (&lo, &hi),
                (&lb, &ub),
                theta,
                (&self.cur.c, &self.cl, &self.cu),
                nu,
                elastic_only,
                &mut self.result.qp_iterations,
                self.log.observer,
            ) {
                Ok(step) => {
                    // an elastic step held at the box: the linearized
                    // constraints may be consistent in a larger one (a
                    // linear problem whose answer is far away), so the box
                    // grows before the constraints are relaxed
                    let at_box = step.2
                        && !self.restoring
                        && grown < BOX_GROWTHS
                        && step.0.iter().zip(lb.iter().zip(&ub)).any(|(d, (l, u))| {
                            (*d >= 0.999 * bound && *u >= bound)
                                || (*d <= -0.999 * bound && *l <= -bound)
                        });
                    if at_box {
                        grown += 1;
                        bound *= 10.0;
                        continue;
                    }
                    if !self.restoring {
                        if skip {
                            self.plain_skipped += 1;
                        } else {
                            // the plain QP was tried: elastic means it failed
                            self.plain_skipped = 0;
                            self.inconsistent_run =
                                if step.2 { self.inconsistent_run + 1 } else { 0 };
                        }
                    }
                    found = Some(step);
                    break;
                }
                Err(msg) => {
                    message = msg;
                    bound *= 0.1;
                }
            }
        }
        BoxedStep {
            found,
            bound,
            lb,
            ub,
            message,
        }
    }

    /// Counts elastic steps inside the box (a step at the box is a scaling
    /// matter: a state that must travel far in scaled units reaches the box
    /// whatever the penalty). After [`ELASTIC_STREAK`] in a row on a small
    /// initial penalty the early steps traded feasibility for the objective
    /// and left it where the linearizations stay inconsistent: the solve
    /// stops with `elastic_restart` set, and `solve_from` starts again.
    pub fn elastic_streak_stop(&mut self, step: &BoxedStep, iter: usize) -> Result<(), Stop> {
        if step
            .found
            .as_ref()
            .is_some_and(|f| f.2 && norm_inf(&f.0) < 0.99 * step.bound)
        {
            self.elastic_streak += 1;
        } else {
            self.elastic_streak = 0;
        }
        let s = self.settings;
        if self.elastic_streak >= ELASTIC_STREAK
            && s.elastic_penalty < RESTART_PENALTY
            && iter + ELASTIC_STREAK < s.max_iter
        {
            // the steps taken so far count; the result is only a signal
            // (not reported: `solve_from` says why it starts again)
            self.result.elastic_restart = true;
            self.result.iterations = iter + 1;
            return Err(Box::new(
                self.best_result(SqpStatus::LocallyInfeasible, None),
            ));
        }
        Ok(())
    }

    /// After an elastic step that no longer reduces the linearized
    /// violation with the penalty at its cap, three times in a row, after
    /// [`FLAT_STEPS`] whose model and step hardly reduce it, or after
    /// [`STALL_STEPS`] elastic steps that together hardly reduce the
    /// violation (the last two in a solve that will not start again): the
    /// problem is locally infeasible.
    pub fn infeasible_stop(
        &mut self,
        theta: f64,
        theta_lin: f64,
        elastic: bool,
    ) -> Result<(), Stop> {
        let tol = self.settings.constr_tol;
        if !elastic {
            self.infeasible_steps = 0;
            self.stall = (f64::INFINITY, 0);
            self.flat = (f64::INFINITY, 0);
            self.settled = (f64::INFINITY, 0);
            return Ok(());
        }
        self.flags.push('e');
        if theta > tol && theta - theta_lin <= 1e-8 * theta.max(1.0) && self.nu >= PENALTY_CAP {
            self.infeasible_steps += 1;
            if self.infeasible_steps >= 3 {
                let why = "the linearized constraints are inconsistent and no step reduces their violation";
                return Err(self.stop_best(SqpStatus::LocallyInfeasible, Some(why.into())));
            }
        }
        if theta < (1.0 - STALL_DECREASE) * self.stall.0 {
            self.stall = (theta, 0);
        } else {
            self.stall.1 += 1;
        }
        let will_restart = self.settings.elastic_penalty < RESTART_PENALTY;
        // with the objective weighed next to nothing, the elastic QP's
        // linearized violation is the least a step in the box can reach to
        // first order: when neither it nor the last step cuts the violation
        // by FLAT_DECREASE, the point is a stationary point of the violation
        let flat = theta > tol
            && self.nu >= RESTART_PENALTY
            && self.elastic_streak > 0
            && theta_lin >= (1.0 - FLAT_DECREASE) * theta
            && theta >= (1.0 - FLAT_DECREASE) * self.flat.0;
        self.flat = (theta, if flat { self.flat.1 + 1 } else { 0 });
        if self.flat.1 >= FLAT_STEPS && !will_restart {
            let why = format!(
                "over {FLAT_STEPS} elastic steps neither the linearized constraints nor the steps cut the violation by {:.0}%: a stationary point of the violation",
                100.0 * FLAT_DECREASE
            );
            return Err(self.stop_best(SqpStatus::LocallyInfeasible, Some(why)));
        }
        let settled = theta_lin > tol
            && self.nu >= RESTART_PENALTY
            && theta_lin >= SETTLED_SHARE * theta
            && (theta_lin - self.settled.0).abs() <= SETTLED_CHANGE * theta_lin;
        self.settled = (theta_lin, if settled { self.settled.1 + 1 } else { 0 });
        if self.settled.1 >= SETTLED_STEPS && !will_restart {
            if self.nu < PENALTY_CAP {
                // settled with the objective still weighed a little: one
                // more step with it weighed nothing says whether the
                // constraints could do better, instead of the tenfold rises
                // to the cap
                self.nu = PENALTY_CAP;
                self.settled.1 = SETTLED_STEPS - 1;
            } else {
                let why = format!(
                    "over {SETTLED_STEPS} elastic steps with the penalty at its cap the least violation a step can reach stayed at {theta_lin:.3e}: the linearized constraints cannot be met"
                );
                return Err(self.stop_best(SqpStatus::LocallyInfeasible, Some(why)));
            }
        }
        if self.stall.1 >= STALL_STEPS && theta > tol && !will_restart {
            let why = format!(
                "over {STALL_STEPS} elastic steps the violation fell by less than {:.0}%: a stationary point of the violation",
                100.0 * STALL_DECREASE
            );
            return Err(self.stop_best(SqpStatus::LocallyInfeasible, Some(why)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::Assembler;

    #[test]
    fn each_row_gets_a_slack_per_side_it_can_violate() {
        // rows: g <= 1, g >= 0, g = 2, and a free row, over one variable
        let mut j = Assembler::new(4, 1, &[(0, 0), (1, 0), (2, 0), (3, 0)]);
        j.fill(&[1.0; 4]);
        let mut p = Assembler::new(1, 1, &[(0, 0)]);
        p.fill(&[1.0]);
        let (inf, ninf) = (f64::INFINITY, f64::NEG_INFINITY);
        let lo = [ninf, 0.0, 2.0, ninf];
        let hi = [1.0, inf, 2.0, inf];
        let el = Elastic::new(&p.matrix, &j.matrix, (&lo, &hi), 1e-8);
        // one for each one-sided row, two for the equality, none for the free row
        assert_eq!(el.k, 4);
        assert_eq!((el.a.ncols, el.p.ncols), (5, 5));
        // each slack column holds one entry: +1 on a lower side, -1 on an upper
        let columns: Vec<(usize, f64)> = (1..5)
            .map(|c| {
                let at = el.a.colptr[c];
                assert_eq!(el.a.colptr[c + 1] - at, 1);
                (el.a.rowval[at], el.a.nzval[at])
            })
            .collect();
        assert_eq!(columns, vec![(1, 1.0), (2, 1.0), (0, -1.0), (2, -1.0)]);
    }
}
