//! A dual active-set QP backend that factors one sparse KKT matrix per QP
//! and starts from the previous QP's working set.
//!
//! Consecutive QPs of an SQP differ in a few active constraints. This
//! backend keeps, per sparsity pattern, the working set the last QP ended
//! with, factors the KKT matrix of that working set once, and reaches the
//! new QP's working set by Goldfarb and Idnani's dual iterations
//! ([`dual`]), each change bordered onto the factorization as a dense
//! Schur complement (Gill, Murray, Saunders and Wright, "A
//! Schur-complement method for sparse quadratic programming", 1990;
//! [`kkt`]). Bounds stay bounds: a bound in the working set is a unit row.
//!
//! The dual method needs `P` positive definite on the null space of the
//! working constraints, which the SQP's convexified Hessians (and its
//! elastic QPs, with their small curvature on the elastic variables)
//! are. A QP it gives up on (a failed factorization, a direction of
//! negative curvature, too many iterations, an answer that does not check)
//! is handed to the interior-point backend, so every QP gets an answer,
//! and that answer's working set starts the next QP of its shape.

mod dual;
mod kkt;

use super::kkt::Kind;
use super::scaling::Scaling;
use super::{IpmQp, QpData, QpSolution, QpSolver, QpStats, QpStatus};
use crate::sparse::{norm_inf, Csc};

/// A constraint of the QP: a row of `A` or a variable's bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Con {
    Row(usize),
    Var(usize),
}

/// A working set: for each row and each variable, 0 (not in it), 1 (at
/// its upper side), -1 (at its lower side) or 2 (an equality row or a
/// fixed variable, always in it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Sides {
    pub rows: Vec<i8>,
    pub vars: Vec<i8>,
}

impl Sides {
    fn empty(n: usize, m: usize) -> Sides {
        Sides {
            rows: vec![0; m],
            vars: vec![0; n],
        }
    }

    fn get(&self, con: Con) -> i8 {
        match con {
            Con::Row(i) => self.rows[i],
            Con::Var(j) => self.vars[j],
        }
    }

    fn set(&mut self, con: Con, side: i8) {
        match con {
            Con::Row(i) => self.rows[i] = side,
            Con::Var(j) => self.vars[j] = side,
        }
    }

    /// The working set of another method's solution: the constraints
    /// with a multiplier that are at their bound.
    pub(in crate::qp) fn of_solution(qp: &QpData, kinds: &[Kind], sol: &QpSolution) -> Sides {
        let (n, m) = (qp.n(), qp.m());
        let mut ad = vec![0.0; m];
        qp.a.mul_add(&sol.d, &mut ad);
        let thr = 1e-8 * (1.0 + norm_inf(&sol.y).max(norm_inf(&sol.z)));
        let side = |mult: f64, v: f64, lo: f64, hi: f64| {
            let near = |b: f64| (v - b).abs() <= 1e-6 * (1.0 + b.abs());
            if mult > thr && near(hi) {
                1
            } else if mult < -thr && near(lo) {
                -1
            } else {
                0
            }
        };
        let mut s = Sides::empty(n, m);
        for i in 0..m {
            if kinds[i] == Kind::Ineq {
                s.rows[i] = side(sol.y[i], ad[i], qp.l[i], qp.u[i]);
            }
        }
        for j in 0..n {
            s.vars[j] = side(sol.z[j], sol.d[j], qp.lb[j], qp.ub[j]);
        }
        s
    }

    /// How many constraints sit differently in `other`.
    fn differences(&self, other: &Sides) -> usize {
        let rows = self.rows.iter().zip(&other.rows).filter(|(a, b)| a != b);
        let vars = self.vars.iter().zip(&other.vars).filter(|(a, b)| a != b);
        rows.count() + vars.count()
    }

    pub(in crate::qp) fn iter(&self) -> impl Iterator<Item = (Con, i8)> + '_ {
        let rows = self.rows.iter().enumerate().map(|(i, &s)| (Con::Row(i), s));
        let vars = self.vars.iter().enumerate().map(|(j, &s)| (Con::Var(j), s));
        rows.chain(vars)
    }

    /// The always-active constraints of `qp` (equality rows, fixed
    /// variables) and those of `hot` that `qp` still has a side for.
    fn start(qp: &QpData, kinds: &[Kind], hot: Option<&Sides>, guess_bounds: bool) -> Sides {
        let (n, m) = (qp.n(), qp.m());
        let mut s = Sides::empty(n, m);
        for i in 0..m {
            s.rows[i] = match (kinds[i], hot.map(|h| h.rows[i])) {
                (Kind::Eq, _) => 2,
                (Kind::Ineq, Some(1)) if qp.u[i].is_finite() => 1,
                (Kind::Ineq, Some(-1)) if qp.l[i].is_finite() => -1,
                _ => 0,
            };
        }
        let diag = if hot.is_none() && guess_bounds {
            p_diagonal(qp.p)
        } else {
            Vec::new()
        };
        for j in 0..n {
            s.vars[j] = match hot.map(|h| h.vars[j]) {
                _ if qp.lb[j] == qp.ub[j] => 2,
                Some(side @ (1 | -1)) => side,
                Some(_) => 0,
                // cold: a variable whose own minimizer lies beyond a bound
                // starts there (the elastic QPs' slacks, which would
                // otherwise enter one iteration each)
                None if guess_bounds => {
                    let x = -qp.q[j] / diag[j];
                    if x >= qp.ub[j] {
                        1
                    } else if x <= qp.lb[j] {
                        -1
                    } else {
                        0
                    }
                }
                None => 0,
            };
        }
        s
    }
}

/// The diagonal of `P` (upper triangle stored).
fn p_diagonal(p: &Csc) -> Vec<f64> {
    let mut d = vec![0.0; p.ncols];
    for (c, dc) in d.iter_mut().enumerate() {
        for k in p.colptr[c]..p.colptr[c + 1] {
            if p.rowval[k] == c {
                *dc += p.nzval[k];
            }
        }
    }
    d
}

/// One QP shape (dimensions, sparsity patterns, kinds of rows): its base
/// factorizations and the working set its last QP ended with.
struct Slot {
    key: u64,
    kinds: Vec<Kind>,
    bases: Vec<kkt::Base>,
    last: Option<Sides>,
    /// QPs of this shape to hand on directly: after a hot start failed,
    /// the next ones (an SQP's early steps, its elastic QPs) change their
    /// working sets as much.
    skip: usize,
}

/// The QPs of a shape handed on after a failed hot start.
const BACKOFF: usize = 2;

/// A fingerprint of `qp`'s shape.
pub(super) fn shape_key(qp: &QpData, kinds: &[Kind]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (qp.n(), qp.m()).hash(&mut h);
    (&qp.p.colptr, &qp.p.rowval, &qp.a.colptr, &qp.a.rowval).hash(&mut h);
    kinds.hash(&mut h);
    h.finish()
}

/// How many sparsity patterns are kept (the SQP's QP, which its
/// second-order correction shares, its elastic QP, and one more).
const CACHE: usize = 3;

/// The hot-started dual active-set backend (`qp = active_set`).
pub struct ActiveSetQp {
    /// Relative tolerance on the constraints and the multipliers' signs.
    pub tol: f64,
    /// Iterations allowed per QP before it goes to the interior-point
    /// method: a QP whose working set changes by more than this costs
    /// less there.
    pub max_iter: usize,
    cache: Vec<Slot>,
    /// Solves the QPs this method gives up on.
    pub fallback: IpmQp,
    /// Counts over this method's own solves (the fallback keeps its own).
    pub stats: QpStats,
}

impl Default for ActiveSetQp {
    fn default() -> Self {
        ActiveSetQp {
            tol: 1e-9,
            max_iter: 50,
            cache: Vec::new(),
            fallback: IpmQp::default(),
            stats: QpStats::default(),
        }
    }
}

impl std::fmt::Debug for ActiveSetQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ActiveSetQp")
            .field("tol", &self.tol)
            .field("max_iter", &self.max_iter)
            .field("cached_patterns", &self.cache.len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl ActiveSetQp {
    /// The slot of `qp`'s pattern, made if new.
    fn slot(&mut self, qp: &QpData, kinds: &[Kind]) -> usize {
        let key = shape_key(qp, kinds);
        if let Some(k) = (self.cache.iter()).position(|s| s.key == key) {
            return k;
        }
        if self.cache.len() >= CACHE {
            self.cache.remove(0);
        }
        self.cache.push(Slot {
            key,
            kinds: kinds.to_vec(),
            bases: Vec::new(),
            last: None,
            skip: 0,
        });
        self.cache.len() - 1
    }

    /// This method alone: `None` when it gave up from both starts.
    pub fn solve_own(&mut self, qp: &QpData) -> Option<QpSolution> {
        let slot = self.slot(qp, &Kind::of(qp));
        self.solve_in(qp, slot)
    }

    /// [`ActiveSetQp::solve_own`] with `qp`'s slot found.
    fn solve_in(&mut self, qp: &QpData, slot: usize) -> Option<QpSolution> {
        let m = qp.m();
        if let Some(status) = qp.invalid() {
            return Some(QpSolution::failed(qp.n(), m, status));
        }
        if self.cache[slot].skip > 0 {
            self.cache[slot].skip -= 1;
            return None;
        }
        let sc = Scaling::ruiz(qp);
        let scaled_qp = sc.apply(qp);
        let scaled = scaled_qp.data();
        let at: Csc = scaled.a.transpose();
        let Slot {
            kinds,
            bases,
            last,
            skip,
            ..
        } = &mut self.cache[slot];
        let hot = last.take();
        if hot.is_some() {
            self.stats.hot_starts += 1;
        }
        let ws = Sides::start(&scaled, kinds, hot.as_ref(), true);
        let mut run = dual::run(bases, &scaled, kinds, &at, &ws, self.tol, self.max_iter);
        // the bounds guessed for a cold start may be dependent on the rows;
        // a start that ran out of iterations would only run out again
        let retry = matches!(run, Err(e) if e != dual::GiveUp::Iterations);
        if retry && hot.is_none() {
            let ws = Sides::start(&scaled, kinds, None, false);
            run = dual::run(bases, &scaled, kinds, &at, &ws, self.tol, self.max_iter);
        }
        if run.is_err() && hot.is_some() {
            *skip = BACKOFF;
        }
        let o = run.ok()?;
        self.stats.factorizations += o.factorizations;
        self.stats.schur_updates += o.updates;
        if o.status == QpStatus::Solved {
            *last = Some(o.working.clone());
        }
        let mut sol = QpSolution {
            status: o.status,
            d: o.d,
            y: o.mult[..m].to_vec(),
            z: o.mult[m..].to_vec(),
            iterations: o.iterations,
        };
        sc.unscale(&mut sol);
        Some(sol)
    }
}

impl QpSolver for ActiveSetQp {
    fn name(&self) -> &'static str {
        "active_set"
    }

    fn stats(&self) -> QpStats {
        let ipm = self.fallback.stats();
        // the handed-on solves are counted once, as this method's
        QpStats { solves: 0, ..ipm } + self.stats
    }

    fn solve(&mut self, qp: &QpData) -> QpSolution {
        self.stats.solves += 1;
        let slot = self.slot(qp, &Kind::of(qp));
        if let Some(sol) = self.solve_in(qp, slot) {
            return sol;
        }
        self.stats.fallbacks += 1;
        let sol = self.fallback.solve(qp);
        // the next QP of this shape starts from this answer's working set
        if sol.status.usable() {
            let s = &mut self.cache[slot];
            s.last = Some(Sides::of_solution(qp, &s.kinds, &sol));
        }
        sol
    }
}
