//! Convex quadratic programs and the [`QpSolver`] trait with its backends
//! ([`AutoQp`], the default, choosing between [`CondensedQp`] and
//! [`IpmQp`]; [`ActiveSetQp`]; [`ClarabelQp`]; `OsqpQp` with the feature):
//!
//! ```text
//! min 1/2 d'Pd + q'd   s.t.   l <= A d <= u,   lb <= d <= ub
//! ```
//!
//! `P` holds the upper triangle of a positive semidefinite matrix; `l`, `u`
//! may be infinite, `lb`, `ub` must be finite (the SQP always bounds its
//! steps). Multipliers follow one sign convention for every backend: the
//! KKT conditions are `P d + q + A'y + z = 0`, with `y_i > 0` (`z_j > 0`)
//! when the upper side is active and `< 0` when the lower side is.

mod active_set;
mod clarabel;
mod condensed;
mod ipm;
mod kkt;
#[cfg(feature = "osqp")]
mod osqp;
mod scaling;

pub use self::active_set::ActiveSetQp;
pub use self::clarabel::ClarabelQp;
pub use self::condensed::CondensedQp;
pub use self::ipm::IpmQp;
#[cfg(feature = "osqp")]
pub use self::osqp::OsqpQp;

use crate::sparse::Csc;

/// One QP instance.
#[derive(Clone, Copy, Debug)]
pub struct QpData<'a> {
    /// Upper triangle of the Hessian `P` of `0.5 d'Pd + q'd`.
    pub p: &'a Csc,
    /// The linear term `q`.
    pub q: &'a [f64],
    /// The constraint matrix `A` of `l <= A d <= u`.
    pub a: &'a Csc,
    /// Lower bounds of the rows (`-inf` for none).
    pub l: &'a [f64],
    /// Upper bounds of the rows (`+inf` for none).
    pub u: &'a [f64],
    /// Lower bounds on `d`.
    pub lb: &'a [f64],
    /// Upper bounds on `d`.
    pub ub: &'a [f64],
}

impl QpData<'_> {
    /// Number of unknowns.
    pub fn n(&self) -> usize {
        self.q.len()
    }
    /// Number of rows of `A`.
    pub fn m(&self) -> usize {
        self.l.len()
    }
    /// The objective at `d`.
    pub fn objective(&self, d: &[f64]) -> f64 {
        0.5 * self.p.sym_upper_quad(d) + self.q.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()
    }
    /// The status of a QP no backend should try: `Failed` for non-finite
    /// data, `Infeasible` for a row or bound with its sides crossed (or an
    /// equality to an infinite value).
    pub fn invalid(&self) -> Option<QpStatus> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(self.q)
            || !finite(&self.p.nzval)
            || !finite(&self.a.nzval)
            || !finite(self.lb)
            || !finite(self.ub)
            || self.l.iter().chain(self.u).any(|v| v.is_nan())
        {
            return Some(QpStatus::Failed);
        }
        let empty_row =
            |i: usize| self.l[i] > self.u[i] || (self.l[i] == self.u[i] && !self.l[i].is_finite());
        if (0..self.m()).any(empty_row) || (0..self.n()).any(|j| self.lb[j] > self.ub[j]) {
            return Some(QpStatus::Infeasible);
        }
        None
    }

    /// Largest violation of the constraints and bounds at `d`.
    pub fn violation(&self, d: &[f64]) -> f64 {
        self.violation_where(d, |_| true)
    }

    /// Largest violation of the bounds and of the rows `row` picks at `d`.
    pub fn violation_where(&self, d: &[f64], row: impl Fn(usize) -> bool) -> f64 {
        let mut ad = vec![0.0; self.m()];
        self.a.mul_add(d, &mut ad);
        let mut v: f64 = 0.0;
        for i in (0..self.m()).filter(|&i| row(i)) {
            v = v.max(self.l[i] - ad[i]).max(ad[i] - self.u[i]);
        }
        for j in 0..self.n() {
            v = v.max(self.lb[j] - d[j]).max(d[j] - self.ub[j]);
        }
        v.max(0.0)
    }
}

/// How a QP solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum QpStatus {
    /// Solved to the backend's tolerances.
    Solved,
    /// Solved to a reduced accuracy.
    Inaccurate,
    /// The constraints cannot all hold.
    Infeasible,
    /// The iteration limit was reached.
    MaxIterations,
    /// The backend failed (numerical trouble, bad data).
    Failed,
}

impl QpStatus {
    /// True if the solution may be used as a step.
    pub fn usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::Inaccurate)
    }
}

/// A QP's answer, with the multipliers the SQP needs.
#[derive(Clone, Debug)]
pub struct QpSolution {
    /// How the solve ended.
    pub status: QpStatus,
    /// The step.
    pub d: Vec<f64>,
    /// Multipliers of the rows of `A`.
    pub y: Vec<f64>,
    /// Multipliers of the bounds on `d`.
    pub z: Vec<f64>,
    /// Iterations the backend took.
    pub iterations: usize,
}

impl QpSolution {
    /// An answer of zeros with the status `status`, for a solve that did not run.
    pub fn failed(n: usize, m: usize, status: QpStatus) -> QpSolution {
        QpSolution {
            status,
            d: vec![0.0; n],
            y: vec![0.0; m],
            z: vec![0.0; n],
            iterations: 0,
        }
    }
}

/// A convex QP solver. A backend may keep its factorization or workspace
/// between calls when the sparsity pattern stays the same, and may use the
/// previous solution as a warm start.
pub trait QpSolver {
    /// The backend's name, as `qp = NAME` writes it.
    fn name(&self) -> &'static str;
    /// Solves `qp`; never panics, a failure is a status.
    fn solve(&mut self, qp: &QpData) -> QpSolution;
    /// Counts over this solver's solves so far, for the bench (zeros for
    /// the backends that keep none).
    fn stats(&self) -> QpStats {
        QpStats::default()
    }
    /// Told before an SQP solve how many mesh intervals its QPs' rows come
    /// from, for a backend that picks its method by the structure (the
    /// others ignore it).
    fn set_intervals(&mut self, _intervals: usize) {}
    /// The elastic QP of `qp` solved natively: `qp`'s objective plus 1 per
    /// unit of violation of each inequality row, its equality rows and
    /// bounds hard. `None` (the default) when the backend has no such
    /// method or this QP has no solution so; the caller then solves the
    /// elastic QP with slack variables through [`QpSolver::solve`].
    fn solve_elastic(&mut self, _qp: &QpData) -> Option<QpSolution> {
        None
    }
    /// The working set of a previous answer that the coming QPs start
    /// near (a re-plan from a solution): the rows and variables at a side
    /// (`+1` upper, `-1` lower), by index. A backend that hot-starts takes
    /// it as the first QP's working set; the others (the default) ignore it.
    fn hint_working_set(&mut self, _rows: &[(usize, i8)], _vars: &[(usize, i8)]) {}
}

/// `qp = auto`: the condensed method where the mesh is one interval (its
/// collocation matrix couples every node, so the sparse factors are dense
/// anyway and few variables are left once the defects are eliminated), the
/// interior-point method on meshes of several intervals, whose banded KKT
/// matrices it factors in time linear in the mesh.
#[derive(Debug, Default)]
pub struct AutoQp {
    condensed: CondensedQp,
    ipm: IpmQp,
    one_interval: bool,
}

impl QpSolver for AutoQp {
    fn name(&self) -> &'static str {
        "auto"
    }

    fn solve(&mut self, qp: &QpData) -> QpSolution {
        if self.one_interval {
            self.condensed.solve(qp)
        } else {
            self.ipm.solve(qp)
        }
    }

    fn stats(&self) -> QpStats {
        self.condensed.stats() + self.ipm.stats()
    }

    fn solve_elastic(&mut self, qp: &QpData) -> Option<QpSolution> {
        if self.one_interval {
            self.condensed.solve_elastic(qp)
        } else {
            None
        }
    }

    fn set_intervals(&mut self, intervals: usize) {
        self.one_interval = intervals == 1;
    }

    fn hint_working_set(&mut self, rows: &[(usize, i8)], vars: &[(usize, i8)]) {
        self.condensed.hint_working_set(rows, vars);
    }
}

/// Counts over the solves of one QP solver, for the bench.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct QpStats {
    /// QPs solved.
    pub solves: usize,
    /// Solves started from the previous QP's working set.
    pub hot_starts: usize,
    /// Numeric factorizations of a KKT matrix (the interior-point method's:
    /// one per iteration).
    pub factorizations: usize,
    /// Changes of the active-set method's Schur complement (a border
    /// column added or removed).
    pub schur_updates: usize,
    /// Solves the active-set method handed to the interior-point method.
    pub fallbacks: usize,
}

impl std::ops::Add for QpStats {
    type Output = QpStats;
    fn add(self, o: QpStats) -> QpStats {
        QpStats {
            solves: self.solves + o.solves,
            hot_starts: self.hot_starts + o.hot_starts,
            factorizations: self.factorizations + o.factorizations,
            schur_updates: self.schur_updates + o.schur_updates,
            fallbacks: self.fallbacks + o.fallbacks,
        }
    }
}

/// The available backends by name: `auto` (the default), `ipm` (our
/// interior-point method, Clarabel deciding the QPs it does not settle),
/// `active_set`, `condensed` and `clarabel` always, `osqp` with the
/// feature.
pub fn backend(name: &str) -> Option<Box<dyn QpSolver>> {
    match name {
        "auto" => Some(Box::new(AutoQp::default())),
        "clarabel" => Some(Box::new(ClarabelQp::default())),
        "ipm" => Some(Box::new(IpmQp::default())),
        "active_set" => Some(Box::new(ActiveSetQp::default())),
        "condensed" => Some(Box::new(CondensedQp::default())),
        #[cfg(feature = "osqp")]
        "osqp" => Some(Box::new(OsqpQp::default())),
        _ => None,
    }
}

/// The solver of a settings' `qp` choice, if it is compiled in.
pub fn solver_for(choice: crate::settings::QpBackend) -> Option<Box<dyn QpSolver>> {
    backend(choice.name())
}

/// Names of the backends compiled in.
pub fn backends() -> Vec<&'static str> {
    let mut v = vec!["auto", "ipm", "clarabel", "active_set", "condensed"];
    if cfg!(feature = "osqp") {
        v.push("osqp");
    }
    v
}
