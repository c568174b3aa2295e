//! The SQP's workspace: the problem's bounds, the current iterate with its
//! derivatives and multipliers, and what the iterations carry from one to
//! the next (the filter, the penalty, the proximal weight, the active sets).
//! The driver in `solver.rs` calls its steps in order; each safeguard is a
//! method in the file named after it.

use super::eqp::{least_squares_multipliers, ActiveSet};
use super::filter::filter_accepts;
use super::hessian::{bfgs_update, convexify, HessianAssembly};
use super::kkt::{self, Kkt};
use super::log::Log;
use super::result::{done_at, finish, SqpResult};
use super::solver::{violation, Point};
use super::{HessianMode, SqpSettings, SqpStatus};
use crate::nlp::{EvalError, HessianElement, Nlp};
use crate::observe::{Event, SqpIterate};
use crate::sparse::{norm_inf, Assembler};

/// The proximal weight on the Hessian's diagonal at a cold start: it
/// shrinks tenfold with each full step and grows when steps are cut.
const COLD_MU: f64 = 10.0;
/// The scaled violation below which (times `constr_tol`) the one in the
/// user's units is not asked for as well (see [`Workspace::stop_test`]).
const RESOLVED: f64 = 1e-3;
/// The proximal weight at a start from a previous solve's multipliers.
const WARM_MU: f64 = 1e-4;

/// Rows or variables at a side: (index, +1 upper or -1 lower).
pub(super) type Sided = Vec<(usize, i8)>;

/// A stop of the solve: its result, boxed to keep `Result`s small.
pub(super) type Stop = Box<SqpResult>;

pub(super) struct Workspace<'a> {
    pub nlp: &'a dyn Nlp,
    pub settings: &'a SqpSettings,
    pub log: Log<'a>,
    pub n: usize,
    pub m: usize,
    pub xl: Vec<f64>,
    pub xu: Vec<f64>,
    pub cl: Vec<f64>,
    pub cu: Vec<f64>,
    /// Filled as the solve goes; returned at the end.
    pub result: SqpResult,
    pub cur: Point,
    pub g: Vec<f64>,
    pub jac: Assembler,
    jv: Vec<f64>,
    pub bfgs: bool,
    elements: Vec<HessianElement>,
    hvals: Vec<Vec<f64>>,
    /// The convexified Hessian plus the proximal term: the QP's.
    pub hess: HessianAssembly,
    /// The exact Hessian, for Newton's steps of the local phase.
    pub hess_raw: HessianAssembly,
    pub lambda: Vec<f64>,
    /// Bound multipliers, from the KKT measure.
    pub zb: Vec<f64>,
    /// The merit's penalty on the violation (the elastic QP's weight).
    pub nu: f64,
    /// Elastic QPs in a row (the restoration's counted) whose steps stay
    /// inside the safety box.
    pub elastic_streak: usize,
    acceptable: usize,
    pub infeasible_steps: usize,
    /// Plain QPs in a row found inconsistent, and the plain QPs skipped
    /// since the last one tried.
    pub inconsistent_run: usize,
    pub plain_skipped: usize,
    /// The violation an elastic run last cut by [`STALL_DECREASE`], and the
    /// elastic steps since.
    ///
    /// [`STALL_DECREASE`]: super::elastic::STALL_DECREASE
    pub stall: (f64, usize),
    /// The last elastic step's violation, and the elastic steps in a row
    /// that neither their model nor their step cut much (see
    /// [`FLAT_STEPS`](super::elastic::FLAT_STEPS)).
    pub flat: (f64, usize),
    /// The last elastic QP's linearized violation with the penalty at its
    /// cap, and how many such steps in a row kept it within
    /// [`SETTLED_CHANGE`](super::elastic::SETTLED_CHANGE).
    pub settled: (f64, usize),
    /// (violation, objective) pairs no trial point may be dominated by.
    pub filter: Vec<(f64, f64)>,
    pub restoring: bool,
    /// Proximal term `mu * I` added to the QP's Hessian: large while the
    /// model is poor (steps cut back), driven to zero by full steps.
    mu: f64,
    restore_from: f64,
    /// Whether the restoration started within the constraint tolerance.
    restore_feasible: bool,
    /// The violation at the initial point, which scales the filter's limits.
    pub theta0: f64,
    /// The best iterate so far: (violation, objective, x, lambda).
    best: Option<(f64, f64, Vec<f64>, Vec<f64>)>,
    /// The last step's length and line-search step.
    pub last_step: (f64, f64),
    pub flags: String,
    /// The last QP's active set.
    pub prev_act: Option<ActiveSet>,
    /// The active set of the last iteration's Newton step, if it took one.
    pub newton_act: Option<ActiveSet>,
    /// The largest of the KKT errors at the last iteration.
    pub last_err: f64,
    /// Whether `newton_act` is a previous answer's active set, not yet tried.
    pub answer_act: bool,
    /// Whether `hvals` holds the exact Hessian of this iteration, not yet
    /// convexified into `hess`.
    hess_pending: bool,
    /// Whether the step that reached the current point shows it to pass
    /// the second-order check (see [`SqpResult::second_order_shown`]).
    pub second_order_shown: bool,
}

impl<'a> Workspace<'a> {
    /// The workspace at `x0` (clamped to its bounds), or the result of a
    /// stop before the first iteration: invalid settings, a non-finite
    /// point, a function that cannot be evaluated there.
    pub fn try_new(
        nlp: &'a dyn Nlp,
        x0: &[f64],
        lambda0: Option<&[f64]>,
        settings: &'a SqpSettings,
        log: Log<'a>,
    ) -> Result<Workspace<'a>, Stop> {
        let (n, m) = (nlp.n(), nlp.m());
        let (xl, xu) = {
            let (a, b) = nlp.variable_bounds();
            (a.to_vec(), b.to_vec())
        };
        let (cl, cu) = {
            let (a, b) = nlp.constraint_bounds();
            (a.to_vec(), b.to_vec())
        };
        let result = SqpResult {
            x: x0.to_vec(),
            lambda: vec![0.0; m],
            z: vec![0.0; n],
            ..empty_result()
        };
        // a stop before the first iteration, said in the log too
        let early = |mut r: SqpResult, status: SqpStatus, why: String| {
            log.line(&format!("SQP: {status} at the initial point: {why}"));
            r.status = status;
            r.message = Some(why);
            r.seconds = log.start.elapsed().as_secs_f64();
            Box::new(r)
        };
        if let Err(e) = settings.validate() {
            let status = result.status;
            return Err(early(result, status, e.to_string()));
        }
        let fail = |r: SqpResult, e: EvalError| early(r, SqpStatus::NumericalError, e.to_string());
        let x: Vec<f64> = (0..n).map(|j| x0[j].max(xl[j]).min(xu[j])).collect();
        if let Some(j) = x.iter().position(|v| !v.is_finite()) {
            let status = result.status;
            let why = format!(
                "the initial point is not finite at {}",
                nlp.variable_name(j)
            );
            return Err(early(result, status, why));
        }
        let cur = match evaluate(nlp, x) {
            Ok(p) => p,
            Err(e) => return Err(fail(result, e)),
        };
        let mut g = vec![0.0; n];
        if let Err(e) = nlp.gradient(&cur.x, &mut g) {
            return Err(fail(result, e));
        }
        let mut jac = Assembler::new(m, n, nlp.jacobian_structure());
        let mut jv = vec![0.0; nlp.jacobian_structure().len()];
        if let Err(e) = nlp.jacobian(&cur.x, &mut jv) {
            return Err(fail(result, e));
        }
        jac.fill(&jv);

        let bfgs = settings.hessian == HessianMode::Bfgs;
        // BFGS keeps one dense element over every variable
        let elements: Vec<HessianElement> = if bfgs {
            vec![HessianElement {
                indices: (0..n).collect(),
            }]
        } else {
            nlp.hessian_elements().to_vec()
        };
        let mut hvals: Vec<Vec<f64>> = elements
            .iter()
            .map(|e| vec![0.0; e.indices.len().pow(2)])
            .collect();
        if bfgs {
            for j in 0..n {
                hvals[0][j * n + j] = 1.0;
            }
        }
        let hess = HessianAssembly::new(n, &elements);
        let hess_raw = HessianAssembly::new(n, &elements);
        let lambda0 = lambda0.filter(|l| l.len() == m && l.iter().all(|v| v.is_finite()));
        // a start with a previous solve's multipliers is near an answer, where
        // the proximal weight of a cold start would only shorten the steps
        let mu = if lambda0.is_some() { WARM_MU } else { COLD_MU };
        let lambda = match lambda0 {
            Some(l) => l.to_vec(),
            None => least_squares_multipliers(&g, &jac.matrix, (&cl, &cu), 1e3),
        };
        let theta0 = violation(&cur.c, &cl, &cu).0;
        Ok(Workspace {
            nlp,
            settings,
            log,
            n,
            m,
            xl,
            xu,
            cl,
            cu,
            result,
            cur,
            g,
            jac,
            jv,
            bfgs,
            elements,
            hvals,
            hess,
            hess_raw,
            lambda,
            zb: vec![0.0; n],
            nu: settings.elastic_penalty,
            elastic_streak: 0,
            acceptable: 0,
            infeasible_steps: 0,
            inconsistent_run: 0,
            plain_skipped: 0,
            stall: (f64::INFINITY, 0),
            flat: (f64::INFINITY, 0),
            settled: (f64::INFINITY, 0),
            filter: vec![],
            restoring: false,
            mu,
            restore_from: 0.0,
            restore_feasible: false,
            theta0,
            best: None,
            last_step: (0.0, 0.0),
            flags: String::new(),
            prev_act: None,
            newton_act: None,
            last_err: f64::INFINITY,
            answer_act: false,
            hess_pending: false,
            second_order_shown: false,
        })
    }

    /// The current point's active set read as a QP answer's (a zero step).
    fn point_set(&self) -> ActiveSet {
        ActiveSet::of_qp(
            &self.cur.c,
            &vec![0.0; self.m],
            (&self.cl, &self.cu),
            &self.lambda,
            &self.cur.x,
            &vec![0.0; self.n],
            (&self.xl, &self.xu),
        )
    }

    /// The working set the point and the multipliers say, read as a QP
    /// answer's is: the inequality rows and the variables at a side (to
    /// 1e-6, relative) with a multiplier of that side's sign or none, as
    /// (index, side).
    pub fn working_set(&self) -> (Sided, Sided) {
        let act = self.point_set();
        let sided = |v: &[i8]| -> Sided {
            (v.iter().enumerate())
                .filter(|&(_, &s)| s == 1 || s == -1)
                .map(|(i, &s)| (i, s))
                .collect()
        };
        (sided(&act.rows), sided(&act.vars))
    }

    /// The active set a previous answer's multipliers say, for a Newton
    /// step before the first QP: a row with a multiplier stays on its side
    /// even where the changed problem moved it off its bound (an obstacle
    /// moved, a target changed), since that is the constraint the answer
    /// rests on; the rest as [`Workspace::working_set`] reads them.
    pub fn answer_set(&self) -> ActiveSet {
        let mut act = self.point_set();
        for (i, side) in act.rows.iter_mut().enumerate() {
            let y = self.lambda[i];
            if *side == 0 && y > 0.0 && self.cu[i].is_finite() {
                *side = 1;
            } else if *side == 0 && y < 0.0 && self.cl[i].is_finite() {
                *side = -1;
            }
        }
        act
    }

    /// `x` with its objective and constraints.
    pub fn eval(&self, x: Vec<f64>) -> Result<Point, EvalError> {
        evaluate(self.nlp, x)
    }

    /// The KKT error at the current point; keeps the best iterate and
    /// reports the iteration.
    pub fn measure(&mut self, iter: usize) -> Kkt {
        let k = kkt::measure(
            &self.g,
            &self.jac.matrix,
            &self.lambda,
            &self.cur,
            (&self.xl, &self.xu),
            (&self.cl, &self.cu),
            &mut self.zb,
        );
        let tol = self.settings.constr_tol;
        let better = match &self.best {
            None => true,
            Some((bt, bf, _, _)) => {
                let feas = k.pr <= tol;
                let bfeas = *bt <= tol;
                if feas {
                    !bfeas || self.cur.f < *bf
                } else {
                    !bfeas && k.pr < *bt
                }
            }
        };
        if better {
            self.best = Some((k.pr, self.cur.f, self.cur.x.clone(), self.lambda.clone()));
        }
        self.result.iterations = iter;
        self.result.primal_infeasibility = k.pr;
        self.result.dual_infeasibility = k.du;
        self.result.complementarity = k.comp;
        self.log.observer.observe(&Event::SqpIteration(&SqpIterate {
            iteration: iter,
            objective: self.nlp.objective_display(self.cur.f),
            primal_infeasibility: k.pr,
            dual_infeasibility: k.du,
            step: self.last_step.0,
            alpha: self.last_step.1,
            qp_iterations: self.result.qp_iterations,
            seconds: self.log.start.elapsed().as_secs_f64(),
            flags: self.flags.clone(),
        }));
        self.flags.clear();
        k
    }

    /// Whether `k` is within 100 x the tolerances ("acceptable").
    pub fn near(&self, k: &Kkt) -> bool {
        let s = self.settings;
        k.pr <= 100.0 * s.constr_tol && k.du <= 100.0 * s.tol && k.comp <= 100.0 * s.tol
    }

    /// The stopping tests at iteration `iter`: solved, acceptable for
    /// `acceptable_iter` iterations in a row, the iteration or time limit.
    pub fn stop_test(&mut self, k: &Kkt, iter: usize) -> Result<(), Stop> {
        let s = self.settings;
        // the violation in the user's units too, unless the scaled one is
        // far below the tolerance: the rows are then met as far as the
        // scaled problem resolves them, and the user's units only magnify
        // that roundoff by the state's size (a launch vehicle's radius in
        // metres)
        if k.pr <= s.constr_tol
            && k.du <= s.tol
            && k.comp <= s.tol
            && (k.pr <= RESOLVED * s.constr_tol || self.unscaled_violation() <= s.constr_tol)
        {
            return Err(self.stop_here(SqpStatus::Solved));
        }
        if self.near(k) {
            self.acceptable += 1;
            if self.acceptable >= s.acceptable_iter {
                return Err(self.stop_here(SqpStatus::SolvedAcceptable));
            }
        } else {
            self.acceptable = 0;
        }
        if iter == s.max_iter {
            return Err(self.stop_best(SqpStatus::MaxIterations, None));
        }
        if self.log.start.elapsed().as_secs_f64() > s.time_limit {
            return Err(self.stop_best(SqpStatus::TimeLimit, None));
        }
        Ok(())
    }

    /// The largest constraint violation at the current point in the
    /// user's units (the NLP's row scaling undone).
    fn unscaled_violation(&self) -> f64 {
        let Some(scales) = self.nlp.constraint_scales() else {
            return violation(&self.cur.c, &self.cl, &self.cu).1;
        };
        (0..self.m)
            .map(|i| {
                let v = (self.cl[i] - self.cur.c[i]).max(self.cur.c[i] - self.cu[i]);
                if scales[i] > 0.0 {
                    v.max(0.0) / scales[i]
                } else {
                    v.max(0.0)
                }
            })
            .fold(0.0, f64::max)
    }

    /// Ends the solve at the current point with `status`.
    fn stop_here(&mut self, status: SqpStatus) -> Stop {
        let r = std::mem::replace(&mut self.result, empty_result());
        let point = (self.cur.x.clone(), self.cur.f);
        let multipliers = (self.lambda.clone(), self.zb.clone());
        let mut r = done_at(r, (status, None), point, multipliers, self.log.start);
        r.second_order_shown = self.second_order_shown;
        Box::new(finish(self.nlp, r, &self.cl, &self.cu, &self.log))
    }

    /// Ends the solve with `status` and the best iterate seen.
    pub fn stop_best(&mut self, status: SqpStatus, message: Option<String>) -> Stop {
        let r = self.best_result(status, message);
        Box::new(finish(self.nlp, r, &self.cl, &self.cu, &self.log))
    }

    /// The best iterate seen (the current one before any) as a result with
    /// `status`, without the closing report.
    pub fn best_result(&mut self, status: SqpStatus, message: Option<String>) -> SqpResult {
        let r = std::mem::replace(&mut self.result, empty_result());
        let (point, lambda) = match &self.best {
            Some((_, f, x, l)) => ((x.clone(), *f), l.clone()),
            None => ((self.cur.x.clone(), self.cur.f), self.lambda.clone()),
        };
        let multipliers = (lambda, self.zb.clone());
        done_at(r, (status, message), point, multipliers, self.log.start)
    }

    /// The Hessian at the current point: the exact one (kept for Newton's
    /// steps when `keep_exact`; convexified element by element for the QP
    /// by [`Workspace::convexified_hessian`]), or the BFGS approximation
    /// plus the proximal term.
    pub fn update_hessian(&mut self, keep_exact: bool) -> Result<(), Stop> {
        let s = self.settings;
        if !self.bfgs {
            if let Err(e) = self
                .nlp
                .hessian(&self.cur.x, 1.0, &self.lambda, &mut self.hvals)
            {
                return Err(self.stop_best(SqpStatus::NumericalError, Some(e.to_string())));
            }
            if keep_exact {
                self.hess_raw.fill(&self.elements, &self.hvals, 0.0);
            }
            // the QP's convexified Hessian waits for a QP: an iteration
            // that takes Newton's step first solves none
            self.hess_pending = true;
            return Ok(());
        }
        self.hess
            .fill(&self.elements, &self.hvals, s.min_eigenvalue + self.mu);
        Ok(())
    }

    /// The QP's Hessian (see [`Workspace::update_hessian`]) made, if it
    /// waits: each element convexified, the proximal weight added.
    pub fn convexified_hessian(&mut self) {
        if !std::mem::take(&mut self.hess_pending) {
            return;
        }
        let s = self.settings;
        for (el, v) in self.elements.iter().zip(self.hvals.iter_mut()) {
            convexify(v, el.indices.len(), s.min_eigenvalue);
        }
        self.hess
            .fill(&self.elements, &self.hvals, s.min_eigenvalue + self.mu);
    }

    /// No acceptable point along the step: the feasibility restoration
    /// starts (`Ok`), or the solve stops.
    pub fn no_point_found(&mut self, k: &Kkt, near: bool) -> Result<(), Stop> {
        if near {
            return Err(self.stop_best(SqpStatus::SolvedAcceptable, None));
        }
        if !self.restoring && k.theta > 0.0 {
            // this point goes into the filter so the restoration cannot return to it
            self.filter.push((k.theta, self.cur.f));
            self.restoring = true;
            self.restore_from = k.theta;
            self.restore_feasible = k.pr <= self.settings.constr_tol;
            self.flags.push('R');
            return Ok(());
        }
        // a restoration that started within the constraint tolerance says
        // nothing about infeasibility
        let infeasible = self.restoring && !self.restore_feasible;
        let message = if infeasible {
            "the feasibility restoration found no point that reduces the violation"
        } else if self.restoring {
            "the line search found no acceptable point along the step, and the restoration none with a smaller violation (the point satisfies the constraints to the tolerance)"
        } else {
            "the line search found no acceptable point along the step"
        };
        let status = if infeasible {
            SqpStatus::LocallyInfeasible
        } else {
            SqpStatus::LineSearchFailed
        };
        Err(self.stop_best(status, Some(message.into())))
    }

    /// Takes the trial point `next` with multipliers `lam_new` after a step
    /// `d` with line-search step `alpha` inside the safety box `bound`:
    /// the proximal weight, the filter or the restoration, the multipliers,
    /// the derivatives at the new point and the BFGS update.
    pub fn accept(
        &mut self,
        k: &Kkt,
        (next, lam_new, alpha, f_type): (Point, Vec<f64>, f64, bool),
        d: &[f64],
        bound: f64,
    ) -> Result<(), Stop> {
        let (gamma_t, gamma_f) = super::line_search::GAMMA;
        // a step that reaches the box says the QP's model is flat there (an
        // LP-like QP, its multipliers taken by the box): more proximal weight
        let at_box = norm_inf(d) >= 0.99 * bound;
        let mu = self.mu;
        self.mu = if at_box {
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
        if self.restoring {
            let th = violation(&next.c, &self.cl, &self.cu).0;
            if th <= 0.9 * self.restore_from && filter_accepts(&self.filter, th, next.f) {
                self.restoring = false;
            }
        } else if !f_type {
            self.filter
                .push(((1.0 - gamma_t) * k.theta, self.cur.f - gamma_f * k.theta));
        }
        let n = self.n;
        let step: Vec<f64> = (0..n).map(|j| next.x[j] - self.cur.x[j]).collect();
        let sn = norm_inf(&step);
        // the multipliers take the QP's (full) estimate
        for (l, ln) in self.lambda.iter_mut().zip(&lam_new) {
            *l += alpha * (ln - *l);
        }
        self.last_step = (sn, alpha);
        let g_old = self.g.clone();
        let jt_old = {
            let mut v = vec![0.0; n];
            self.jac.matrix.tr_mul_add(&self.lambda, &mut v);
            v
        };
        self.cur = next;
        if let Err(e) = self
            .nlp
            .gradient(&self.cur.x, &mut self.g)
            .and_then(|_| self.nlp.jacobian(&self.cur.x, &mut self.jv))
        {
            return Err(self.stop_best(SqpStatus::NumericalError, Some(e.to_string())));
        }
        self.jac.fill(&self.jv);
        // skip updates from steps at rounding level: their y is noise
        if self.bfgs && sn > 1e-8 * (1.0 + norm_inf(&self.cur.x)) {
            let mut jt = vec![0.0; n];
            self.jac.matrix.tr_mul_add(&self.lambda, &mut jt);
            let y: Vec<f64> = (0..n)
                .map(|j| self.g[j] + jt[j] - g_old[j] - jt_old[j])
                .collect();
            bfgs_update(&mut self.hvals[0], n, &step, &y);
        }
        Ok(())
    }
}

/// `x` with the objective and constraints of `nlp` there.
fn evaluate(nlp: &dyn Nlp, x: Vec<f64>) -> Result<Point, EvalError> {
    let f = nlp.objective(&x)?;
    let mut c = vec![0.0; nlp.m()];
    nlp.constraints(&x, &mut c)?;
    Ok(Point { x, f, c })
}

/// A result with no point yet: the start of a solve's, and the placeholder
/// left in the workspace once its result is taken.
fn empty_result() -> SqpResult {
    SqpResult {
        status: SqpStatus::NumericalError,
        x: vec![],
        lambda: vec![],
        z: vec![],
        objective: f64::NAN,
        iterations: 0,
        qp_iterations: 0,
        primal_infeasibility: f64::INFINITY,
        dual_infeasibility: f64::INFINITY,
        complementarity: 0.0,
        seconds: 0.0,
        worst_constraints: vec![],
        blocking: vec![],
        message: None,
        saddle: None,
        elastic_restart: false,
        second_order_shown: false,
    }
}
