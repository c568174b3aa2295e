//! The local phase: Newton's step with the exact Hessian on the QP's
//! active set, tried after full steps once the active set has settled, and
//! first of all after a Newton step that halved the KKT error or, on a
//! solve started from a previous answer's multipliers, on the active set
//! they say (then no QP is solved that iteration: a QP costs 10-12
//! factorizations, a Newton step one).

use super::eqp::{newton_step, ActiveSet};
use super::kkt::Kkt;
use super::line_search::{Accepted, Judge};
use super::solver::dot;
use super::workspace::Workspace;
use crate::sparse::norm_inf;

/// Most differences between two consecutive QPs' active sets for the
/// local phase to be tried.
const SETTLED_CHANGES: usize = 3;
/// Rounds of active-set changes in one Newton attempt, and the most
/// changes in all: beyond them the attempt is given up.
const NEWTON_ROUNDS: usize = 6;
const NEWTON_CHANGES: usize = 8;

/// Longest Newton step (relative, infinity norm) whose positive definite
/// reduced Hessian stands for the second-order check at the point it
/// reaches.
const CERTIFY_STEP: f64 = 1e-6;

/// Largest violation (in the NLP's scaled units) at which a rejected
/// Newton step gets a second-order correction.
const SOC_VIOLATION: f64 = 1e-3;

/// A Newton step the line search took in full: the accepted point, the
/// step, and the active set it ended with.
pub(super) type NewtonStep = (Accepted, Vec<f64>, ActiveSet);

impl Workspace<'_> {
    /// Newton's step on `act` (a few rounds of changes to it), if it fits
    /// the box `bound` and the line search takes it in full.
    fn newton_on(
        &self,
        judge: &Judge,
        act: &mut ActiveSet,
        bound: f64,
        from_answer: bool,
    ) -> Option<(Accepted, Vec<f64>, bool)> {
        let mut step = None;
        // the last round's factors serve the correction below
        let mut kept = None;
        for _ in 0..NEWTON_ROUNDS {
            if act.changes > NEWTON_CHANGES {
                break;
            }
            match newton_step(
                &self.hess_raw.assembler.matrix,
                &self.g,
                &self.jac.matrix,
                &self.cur.c,
                (&self.cl, &self.cu),
                &self.cur.x,
                (&self.xl, &self.xu),
                act,
                &mut kept,
            ) {
                Ok(s) => {
                    step = Some(s);
                    break;
                }
                Err(true) => continue,
                Err(false) => break,
            }
        }
        let (de, le, positive) = step?;
        if norm_inf(&de) > bound {
            return None;
        }
        let (p, th) = self.trial(&de, 1.0)?;
        let gd = dot(&self.g, &de);
        if let Some(f_type) = judge.accepts(self, th, p.f, 1.0, gd) {
            return Some(((p, le, 1.0, f_type), de, positive));
        }
        // near a feasible point Newton's full step is rejected mostly for
        // the curvature of the constraints, which grows its violation
        // quadratically; a second-order correction on the same active set
        // removes that term at the cost of one more solve with the same
        // matrix. Far from a feasible point a corrected step only leaps
        // further, and one that raises the objective (taken by the filter
        // for a smaller violation) can settle on an active set that is not
        // the answer's. Both guards are for an active set still being
        // found: on a previous answer's, the change of the problem is the
        // violation and the objective rises with it.
        if th < judge.theta || (judge.theta > SOC_VIOLATION && !from_answer) {
            return None;
        }
        let mut jd = vec![0.0; self.m];
        self.jac.matrix.mul_add(&de, &mut jd);
        let c_soc: Vec<f64> = p.c.iter().zip(&jd).map(|(c, j)| c - j).collect();
        // a correction that would change the active set is not taken (the
        // callers drop the set when no step comes back)
        let (ds, ls, positive) = newton_step(
            &self.hess_raw.assembler.matrix,
            &self.g,
            &self.jac.matrix,
            &c_soc,
            (&self.cl, &self.cu),
            &self.cur.x,
            (&self.xl, &self.xu),
            act,
            &mut kept,
        )
        .ok()?;
        if norm_inf(&ds) > bound {
            return None;
        }
        let (ps, ths) = self.trial(&ds, 1.0)?;
        if ps.f > self.cur.f && !from_answer {
            return None;
        }
        let f_type = judge.accepts(self, ths, ps.f, 1.0, gd)?;
        Some(((ps, ls, 1.0, f_type), ds, positive))
    }

    /// Records whether the Newton step `de` about to be taken shows the
    /// point it reaches to pass the second-order check: its reduced Hessian
    /// was positive definite on its active set (which the point keeps, so
    /// the check's own active set is at least as large and its null space
    /// at most as large), and the step is short enough for the Hessian at
    /// the new point to be the same to the check's tolerance.
    fn certify(&mut self, de: &[f64], positive: bool) {
        self.second_order_shown =
            positive && norm_inf(de) <= CERTIFY_STEP * (1.0 + norm_inf(&self.cur.x));
    }

    /// After an accepted Newton step, when the KKT error fell by half, the
    /// next Newton step on the active set that step ended with.
    pub fn newton_first(&mut self, judge: &Judge, k: &Kkt, try_newton: bool) -> Option<NewtonStep> {
        let err = k.pr.max(k.du).max(k.comp);
        let converging = err <= 0.5 * self.last_err;
        self.last_err = err;
        // the last Newton step's active set serves this iteration only
        let prev = self.newton_act.take();
        let from_answer = std::mem::take(&mut self.answer_act);
        if !(try_newton && converging && !self.restoring) {
            return None;
        }
        let mut act = prev?;
        act.changes = 0;
        act.pinned_rows.iter_mut().for_each(|p| *p = false);
        act.pinned_vars.iter_mut().for_each(|p| *p = false);
        let bound = self.settings.initial_step_bound;
        let (accepted, de, positive) = self.newton_on(judge, &mut act, bound, from_answer)?;
        self.certify(&de, positive);
        Some((accepted, de, act))
    }

    /// Newton's step on the active set of the QP step `d` (multipliers
    /// `lam_qp`, `jd = J d`) when that set differs from the last QP's in at
    /// most [`SETTLED_CHANGES`] places: Newton's step on an active set that
    /// is still moving is rarely accepted, and an accepted one can be far
    /// off. Records the QP's active set for the next iteration.
    #[allow(clippy::too_many_arguments)]
    pub fn newton_on_qp_set(
        &mut self,
        judge: &Judge,
        (d, lam_qp, jd): (&[f64], &[f64], &[f64]),
        bound: f64,
        elastic: bool,
        try_newton: bool,
        tiny: bool,
    ) -> Option<Accepted> {
        let qp_act = (!elastic && !self.restoring).then(|| {
            ActiveSet::of_qp(
                &self.cur.c,
                jd,
                (&self.cl, &self.cu),
                lam_qp,
                &self.cur.x,
                d,
                (&self.xl, &self.xu),
            )
        });
        let settled = match (&qp_act, &self.prev_act) {
            (Some(a), Some(p)) => a.differences(p) <= SETTLED_CHANGES,
            _ => false,
        };
        let mut accepted = None;
        if let (true, Some(qa)) = (try_newton && settled && !tiny, &qp_act) {
            let mut act = qa.clone();
            if let Some((a, de, positive)) = self.newton_on(judge, &mut act, bound, false) {
                self.certify(&de, positive);
                self.flags.push('n');
                accepted = Some(a);
                self.newton_act = Some(act);
            }
        }
        self.prev_act = qp_act;
        accepted
    }
}
