//! A condensed QP backend: the equality rows eliminated once per QP, and
//! a dense dual active-set method, hot-started from the previous QP's
//! working set, on what is left (`qp = condensed`).
//!
//! On one mesh interval the collocation matrix couples every node of a
//! state, so the sparse KKT factors are dense anyway, while the variables
//! left once the defects are eliminated are few (the controls and the
//! free end time, a few hundred at most). There, one dense LU of the
//! equality rows and one Cholesky factor of the reduced Hessian cost less
//! than the sparse method's factorization, and a change of the working
//! set costs O(k^2) plane rotations instead of a bordered sparse solve
//! ([`goldfarb`]). A QP too large for the dense work, with dependent
//! equality rows, or with a reduced Hessian that is not positive definite
//! goes to the interior-point backend, as does one whose answer does not
//! check; that answer's working set still starts the next QP.

mod goldfarb;
mod reduce;

use super::active_set::{shape_key, Con, Sides};
use super::kkt::Kind;
use super::scaling::Scaling;
use super::{IpmQp, QpData, QpSolution, QpSolver, QpStats, QpStatus};
use crate::sparse::{norm_inf, Csc};
use goldfarb::End;
use std::sync::Arc;

/// One QP shape and the working set its last QP ended with.
struct Slot {
    key: u64,
    last: Vec<(Con, i8)>,
    /// QPs of this shape to hand on directly: after one ran out of
    /// changes (an SQP's elastic QPs, whose many slacks each enter the
    /// working set one change at a time), the next ones would too.
    skip: usize,
}

/// The QPs of a shape handed on after one ran out of changes.
const BACKOFF: usize = 2;

/// How many shapes are kept (the SQP's QP, its elastic QP, one more).
const CACHE: usize = 3;

/// After this many native elastic QPs in a row without an answer, the
/// next [`ELASTIC_SKIP`] go to the slacks at once (see
/// [`CondensedQp::elastic_failures`]).
const ELASTIC_FAILURES: usize = 2;
/// See [`ELASTIC_FAILURES`].
const ELASTIC_SKIP: usize = 8;

/// The condensed backend (`qp = condensed`).
pub struct CondensedQp {
    /// Relative tolerance on the constraints.
    pub tol: f64,
    cache: Vec<Slot>,
    /// Solves the QPs this method does not.
    pub fallback: IpmQp,
    /// Counts over this method's own solves (the fallback keeps its own).
    pub stats: QpStats,
    /// A previous answer's working set for the next QP of a shape not yet
    /// seen (see [`QpSolver::hint_working_set`]).
    hint: Vec<(Con, i8)>,
    /// The last QP's scaling and elimination, with what they depend on.
    made: Option<Made>,
    /// Native elastic QPs in a row that had no answer, and how many to
    /// hand back at once: where the dynamics cannot be met inside the
    /// bounds (a horizon too short to arrive), every elastic QP of the run
    /// needs the slacks on the defects, and finding that out costs about
    /// as much as the slacked QP itself.
    elastic_failures: usize,
    elastic_skip: usize,
    /// The shape of the QPs whose native elastic solves failed: a plain
    /// QP of that shape with an answer ends the backing off, since its
    /// linearization is no longer the one that could not be met.
    elastic_shape: u64,
}

/// A QP's scaling and the bound-independent part of its elimination,
/// kept with the data they were made from: the next QP reuses them when
/// only its row and variable bounds differ (a second-order correction, an
/// elastic QP after an inconsistent plain one).
struct Made {
    p: Csc,
    a: Csc,
    q: Vec<f64>,
    kinds: Vec<Kind>,
    sc: Scaling,
    core: Arc<reduce::Core>,
}

impl Made {
    fn fits(&self, qp: &QpData, kinds: &[Kind]) -> bool {
        let same =
            |x: &Csc, y: &Csc| x.colptr == y.colptr && x.rowval == y.rowval && x.nzval == y.nzval;
        same(&self.p, qp.p)
            && same(&self.a, qp.a)
            && self.q == qp.q
            && self.kinds == kinds
            && (0..qp.n())
                .filter(|&j| qp.lb[j] == qp.ub[j])
                .eq(self.core.fixed.iter().copied())
    }
}

impl Default for CondensedQp {
    fn default() -> Self {
        CondensedQp {
            tol: 1e-9,
            cache: Vec::new(),
            fallback: IpmQp::default(),
            stats: QpStats::default(),
            hint: Vec::new(),
            made: None,
            elastic_failures: 0,
            elastic_skip: 0,
            elastic_shape: 0,
        }
    }
}

impl std::fmt::Debug for CondensedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CondensedQp")
            .field("tol", &self.tol)
            .field("stats", &self.stats)
            .finish()
    }
}

/// `P d + q + A'y + z`.
fn residual(qp: &QpData, d: &[f64], y: &[f64], z: &[f64]) -> Vec<f64> {
    let mut r: Vec<f64> = qp.q.iter().zip(z).map(|(a, b)| a + b).collect();
    qp.p.sym_upper_mul_add(d, &mut r);
    qp.a.tr_mul_add(y, &mut r);
    r
}

impl CondensedQp {
    fn slot(&mut self, key: u64) -> usize {
        if let Some(k) = self.cache.iter().position(|s| s.key == key) {
            return k;
        }
        if self.cache.len() >= CACHE {
            self.cache.remove(0);
        }
        self.cache.push(Slot {
            key,
            last: Vec::new(),
            skip: 0,
        });
        self.cache.len() - 1
    }

    /// This method alone: `None` when the QP goes to the fallback.
    pub fn solve_own(&mut self, qp: &QpData) -> Option<QpSolution> {
        let kinds = Kind::of(qp);
        let slot = self.slot(shape_key(qp, &kinds));
        self.solve_in(qp, &kinds, slot, false)
    }

    /// With `elastic`, the inequality rows may be violated at a cost of 1
    /// per unit (the l1 elastic QP) while the equality rows (the defects,
    /// which any controls can meet) and the bounds stay hard; `None` also
    /// when that QP has no solution with them hard.
    fn solve_in(
        &mut self,
        qp: &QpData,
        kinds: &[Kind],
        slot: usize,
        elastic: bool,
    ) -> Option<QpSolution> {
        let (n, m) = (qp.n(), qp.m());
        if let Some(status) = qp.invalid() {
            return Some(QpSolution::failed(n, m, status));
        }
        if self.cache[slot].skip > 0 {
            self.cache[slot].skip -= 1;
            return None;
        }
        // a hint serves the first QP only, and only one with no working
        // set of its own
        let hint = std::mem::take(&mut self.hint);
        if self.cache[slot].last.is_empty() {
            self.cache[slot].last = hint;
        }
        let reuse = (self.made.as_ref())
            .filter(|m| m.fits(qp, kinds))
            .map(|m| (m.sc.clone(), m.core.clone()));
        let sc = match &reuse {
            Some((sc, _)) => sc.clone(),
            None => Scaling::ruiz(qp),
        };
        let scaled_qp = sc.apply(qp);
        let s = scaled_qp.data();
        let core = match reuse {
            Some((_, core)) => core,
            None => {
                self.made = None;
                let core = Arc::new(reduce::factor(&s, kinds, s.a.transpose()).ok()?);
                self.stats.factorizations += 1;
                self.made = Some(Made {
                    p: qp.p.clone(),
                    a: qp.a.clone(),
                    q: qp.q.to_vec(),
                    kinds: kinds.to_vec(),
                    sc: sc.clone(),
                    core: core.clone(),
                });
                core
            }
        };
        let red = reduce::complete(core, &s);
        let (row_of, var_of) = red.places(n, m);
        let prefer: Vec<_> = (self.cache[slot].last.iter())
            .filter_map(|&(c, side)| red.dense_con(&row_of, &var_of, c).map(|d| (d, side)))
            .collect();
        if !prefer.is_empty() {
            self.stats.hot_starts += 1;
        }
        let bn = (s.lb.iter().chain(s.ub).chain(s.l).chain(s.u))
            .filter(|v| v.is_finite())
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let tol_p = self.tol * (1.0 + bn);
        // a QP whose working set changes by more than a few times the
        // variables costs less in the interior-point method
        let limit = 3 * red.k() + 50 + if elastic { red.ineq_rows.len() } else { 0 };
        // a unit of a row's violation costs 1 in the QP's own units: in the
        // equilibrated one, the objective's scale over the row's
        let caps: Vec<f64> = if elastic {
            red.ineq_rows.iter().map(|&i| sc.c / sc.e[i]).collect()
        } else {
            Vec::new()
        };
        let k = red.k();
        let hmax = (0..k).fold(0.0f64, |a, i| a.max(red.h[i * k + i].abs()));
        let dense = goldfarb::DenseQp {
            caps: &caps,
            slack_curvature: 1e-8 * hmax.max(1.0),
            ..red.dense()
        };
        let ans = goldfarb::solve(&dense, &prefer, tol_p, limit);
        self.stats.schur_updates += ans.changes;
        match ans.end {
            End::Solved => {}
            End::Infeasible if elastic => return None,
            End::Infeasible => return Some(QpSolution::failed(n, m, QpStatus::Infeasible)),
            End::Indefinite => return None,
            End::Iterations => {
                self.cache[slot].skip = BACKOFF;
                return None;
            }
        }
        let d = red.point(&ans.w);
        let (mut y, mut z) = (vec![0.0; m], vec![0.0; n]);
        for &(dc, side, u) in &ans.active {
            match red.qp_con(dc) {
                Con::Row(i) => y[i] = side as f64 * u,
                Con::Var(j) => z[j] = side as f64 * u,
            }
        }
        let ye = red.equality_multipliers(&residual(&s, &d, &y, &z));
        for (&i, v) in red.eq_rows.iter().zip(ye) {
            y[i] = v;
        }
        let mut r = residual(&s, &d, &y, &z);
        for &j in &red.fixed {
            z[j] -= r[j];
            r[j] = 0.0;
        }
        // the elimination's roundoff shows in the stationarity of the
        // basic columns and in the equality rows
        let scale = 1.0 + norm_inf(s.q).max(norm_inf(&y)).max(norm_inf(&z));
        // the elastic QP's inequality rows may be violated: its bounds and
        // equality rows may not
        let violation = s.violation_where(&d, |i| !elastic || kinds[i] == Kind::Eq);
        if norm_inf(&r) > 1e-7 * scale || violation > 1e3 * tol_p {
            return None;
        }
        self.cache[slot].last = (ans.active.iter())
            .map(|&(dc, side, _)| (red.qp_con(dc), side))
            .collect();
        let mut sol = QpSolution {
            status: QpStatus::Solved,
            d,
            y,
            z,
            iterations: ans.changes,
        };
        sc.unscale(&mut sol);
        Some(sol)
    }

    /// The interior-point method's answer, whose working set starts the
    /// next QP of the shape.
    fn fallback_solve(&mut self, qp: &QpData, kinds: &[Kind], slot: usize) -> QpSolution {
        let sol = self.fallback.solve(qp);
        if sol.status.usable() {
            // the constraints at a bound with a multiplier
            let sides = Sides::of_solution(qp, kinds, &sol);
            self.cache[slot].last = sides.iter().filter(|&(_, s)| s == 1 || s == -1).collect();
        }
        sol
    }
}

impl QpSolver for CondensedQp {
    fn name(&self) -> &'static str {
        "condensed"
    }

    fn solve_elastic(&mut self, qp: &QpData) -> Option<QpSolution> {
        if self.elastic_skip > 0 {
            self.elastic_skip -= 1;
            return None;
        }
        let kinds = Kind::of(qp);
        let key = shape_key(qp, &kinds);
        let slot = self.slot(key);
        let Some(sol) = self.solve_in(qp, &kinds, slot, true) else {
            self.elastic_shape = key;
            self.elastic_failures += 1;
            if self.elastic_failures >= ELASTIC_FAILURES {
                self.elastic_skip = ELASTIC_SKIP;
            }
            return None;
        };
        self.elastic_failures = 0;
        self.stats.solves += 1;
        Some(sol)
    }

    fn hint_working_set(&mut self, rows: &[(usize, i8)], vars: &[(usize, i8)]) {
        self.hint = (rows.iter().map(|&(i, s)| (Con::Row(i), s)))
            .chain(vars.iter().map(|&(j, s)| (Con::Var(j), s)))
            .collect();
    }

    fn stats(&self) -> QpStats {
        let ipm = self.fallback.stats();
        // the handed-on solves are counted once, as this method's
        QpStats { solves: 0, ..ipm } + self.stats
    }

    fn solve(&mut self, qp: &QpData) -> QpSolution {
        self.stats.solves += 1;
        let kinds = Kind::of(qp);
        let key = shape_key(qp, &kinds);
        let slot = self.slot(key);
        let sol = match self.solve_in(qp, &kinds, slot, false) {
            Some(sol) => sol,
            None => {
                self.stats.fallbacks += 1;
                self.fallback_solve(qp, &kinds, slot)
            }
        };
        if key == self.elastic_shape && sol.status.usable() {
            (self.elastic_failures, self.elastic_skip) = (0, 0);
        }
        sol
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::Assembler;

    #[test]
    fn elastic_qps_whose_equalities_fail_in_the_bounds_go_to_the_slacks_for_a_while() {
        // min (x0^2 + x1^2)/2, x0 + x1 = e (hard), x0 >= r (may be
        // violated), x in [0, 1]^2: no answer with the equality hard for e = 5
        let mut p = Assembler::new(2, 2, &[(0, 0), (1, 1)]);
        p.fill(&[1.0, 1.0]);
        let mut a = Assembler::new(2, 2, &[(0, 0), (0, 1), (1, 0)]);
        a.fill(&[1.0, 1.0, 1.0]);
        let (q, lb, ub) = ([0.0; 2], [0.0; 2], [1.0; 2]);
        let mut qp = CondensedQp::default();
        let mut solve = |e: f64, r: f64, elastic: bool| {
            let (l, u) = ([e, r], [e, f64::INFINITY]);
            let data = QpData {
                p: &p.matrix,
                q: &q,
                a: &a.matrix,
                l: &l,
                u: &u,
                lb: &lb,
                ub: &ub,
            };
            if elastic {
                qp.solve_elastic(&data).map(|s| s.d)
            } else {
                Some(qp.solve(&data))
                    .filter(|s| s.status.usable())
                    .map(|s| s.d)
            }
        };
        // with e = 1 and r = 2, along the equality the objective's slope
        // 2 x0 - 1 and the penalty's -1 (a unit of x0 >= 2 met) sum to
        // 2 x0 - 2 < 0 until x0 meets its bound
        let d = solve(1.0, 2.0, true).expect("an elastic answer");
        assert!((d[0] - 1.0).abs() < 1e-8 && d[1].abs() < 1e-8, "{d:?}");
        for _ in 0..ELASTIC_FAILURES {
            assert!(solve(5.0, 2.0, true).is_none());
        }
        for _ in 0..ELASTIC_SKIP {
            let skipped = solve(1.0, 2.0, true);
            assert!(skipped.is_none(), "handed back unsolved while backing off");
        }
        assert!(solve(1.0, 2.0, true).is_some());
        // a plain QP of the shape with an answer (x0 >= 0.2 holds at the
        // minimizer x0 = x1 = 1/2) ends a backing off at once
        for _ in 0..ELASTIC_FAILURES {
            assert!(solve(5.0, 2.0, true).is_none());
        }
        let d = solve(1.0, 0.2, false).expect("a plain answer");
        assert!(
            (d[0] - 0.5).abs() < 1e-8 && (d[1] - 0.5).abs() < 1e-8,
            "{d:?}"
        );
        assert!(solve(1.0, 2.0, true).is_some());
    }
}
