//! Goldfarb and Idnani's dual active-set iterations on one QP.
//!
//! From the minimizer over a dual-feasible working set, the most violated
//! constraint `p` is chosen and its multiplier raised along the direction
//! that keeps the working set's constraints at equality; the step stops
//! where `p` holds (full step: `p` joins the working set) or where a
//! working constraint's multiplier reaches zero (partial step: that one
//! leaves, and `p` is tried again). The dual objective rises at every full
//! step, so no working set repeats; a violated constraint that no step can
//! satisfy proves the QP infeasible.

use super::kkt::{Base, Border, Kkt};
use super::{Con, Sides};
use crate::qp::kkt::Kind;
use crate::qp::{QpData, QpStatus};
use crate::sparse::{norm_inf, Csc};

/// Border columns after which the base is refactored with the working
/// set as it stands: a solve's border work grows with their number, a
/// refactorization costs a fixed amount.
pub(super) const MAX_BORDER: usize = 80;

/// One run's answer, in the QP's (scaled) variables.
pub(super) struct Outcome {
    pub status: QpStatus,
    pub d: Vec<f64>,
    /// Multipliers of the rows, then of the variables' bounds.
    pub mult: Vec<f64>,
    pub working: Sides,
    pub iterations: usize,
    pub factorizations: usize,
    pub updates: usize,
}

/// Why a run gave up; the caller hands the QP on (or, from a cold start
/// with guessed bounds, tries once more without them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum GiveUp {
    /// `K0` could not be factored, or a solve gave a non-finite value.
    Factorization,
    /// A direction of negative curvature: `P` is not positive definite on
    /// the working set's null space.
    Indefinite,
    Iterations,
    /// The final solve of the working set does not satisfy the conditions
    /// the iterations established.
    Check,
}

/// A direction of the dual iterations: the primal change, the working
/// multipliers' change (by constraint), and `K0^-1` of the right-hand side.
struct Direction {
    dd: Vec<f64>,
    dm: Vec<f64>,
    v0: Vec<f64>,
}

struct State<'a> {
    kkt: Kkt<'a>,
    qp: &'a QpData<'a>,
    kinds: &'a [Kind],
    ws: Sides,
    d: Vec<f64>,
    mult: Vec<f64>,
    tol_p: f64,
    tol_d: f64,
    /// The largest `a'Ha / |a|^2` seen, the scale of the dependence test.
    curv_scale: f64,
}

fn idx(m: usize, con: Con) -> usize {
    match con {
        Con::Row(i) => i,
        Con::Var(j) => m + j,
    }
}

impl State<'_> {
    fn bound(&self, con: Con, side: i8) -> f64 {
        let qp = self.qp;
        match (con, side) {
            (Con::Row(i), 1) => qp.u[i],
            (Con::Row(i), _) => qp.l[i],
            (Con::Var(j), 1) => qp.ub[j],
            (Con::Var(j), _) => qp.lb[j],
        }
    }

    /// The constraints of the working set that have a sign (equality rows
    /// and fixed variables have none).
    fn signed(&self) -> Vec<(Con, i8)> {
        self.ws.iter().filter(|&(_, s)| s == 1 || s == -1).collect()
    }

    /// The multipliers in `(v, w)` by constraint.
    fn multipliers(&self, v: &[f64], w: &[f64]) -> Vec<f64> {
        let m = self.qp.m();
        let mut mult = vec![0.0; m + self.qp.n()];
        for (con, s) in self.kkt.base.iter() {
            if s != 0 {
                if let Some(p) = self.kkt.pos(con) {
                    mult[idx(m, con)] = v[p];
                }
            }
        }
        for (b, wb) in self.kkt.borders.iter().zip(w) {
            match *b {
                Border::Add { con, .. } => mult[idx(m, con)] = *wb,
                Border::Remove { con } => mult[idx(m, con)] = 0.0,
            }
        }
        mult
    }

    /// The working set's minimizer and multipliers, solved afresh.
    fn resolve(&mut self) -> Result<(), GiveUp> {
        let n = self.qp.n();
        let mut b = vec![0.0; self.kkt.dim()];
        b[..n].iter_mut().zip(self.qp.q).for_each(|(a, q)| *a = -q);
        for (con, s) in self.kkt.base.iter() {
            if s != 0 {
                if let Some(p) = self.kkt.pos(con) {
                    b[p] = self.bound(con, s);
                }
            }
        }
        let h: Vec<f64> = (self.kkt.borders.iter())
            .map(|b| match *b {
                Border::Add { con, side } => self.bound(con, side),
                Border::Remove { .. } => 0.0,
            })
            .collect();
        let (_, v, w) = self.kkt.solve(&b, &h);
        if v.iter().chain(&w).any(|x| !x.is_finite()) {
            return Err(GiveUp::Factorization);
        }
        self.d = v[..n].to_vec();
        self.mult = self.multipliers(&v, &w);
        Ok(())
    }

    /// Refactors the base with the working set as it stands.
    fn rebase(&mut self) -> Result<(), GiveUp> {
        let ws = self.ws.clone();
        if !self.kkt.factor(&ws) {
            return Err(GiveUp::Factorization);
        }
        self.resolve()
    }

    /// The most violated constraint outside the working set: (constraint,
    /// side, value minus bound).
    fn most_violated(&self) -> Option<(Con, i8, f64)> {
        let qp = self.qp;
        let mut ad = vec![0.0; qp.m()];
        qp.a.mul_add(&self.d, &mut ad);
        let mut best: Option<(Con, i8, f64)> = None;
        let mut consider = |con: Con, v: f64, lo: f64, hi: f64| {
            for (side, r) in [(1i8, v - hi), (-1i8, v - lo)] {
                let viol = side as f64 * r;
                if viol > self.tol_p && best.is_none_or(|b| viol > b.1 as f64 * b.2) {
                    best = Some((con, side, r));
                }
            }
        };
        for i in 0..qp.m() {
            if self.kinds[i] == Kind::Ineq && self.ws.rows[i] == 0 {
                consider(Con::Row(i), ad[i], qp.l[i], qp.u[i]);
            }
        }
        for j in 0..qp.n() {
            if self.ws.vars[j] == 0 {
                consider(Con::Var(j), self.d[j], qp.lb[j], qp.ub[j]);
            }
        }
        best
    }

    /// The change of the primal point and of the working multipliers per
    /// unit of `p`'s multiplier raised along `side`; and `K0^-1` of that
    /// right-hand side, which is `p`'s border column up to sign.
    fn direction(&mut self, p: Con, side: i8) -> Result<Direction, GiveUp> {
        let n = self.qp.n();
        let mut b = vec![0.0; self.kkt.dim()];
        self.kkt.axpy(p, -(side as f64), &mut b);
        let h = vec![0.0; self.kkt.borders.len()];
        let (v0, v, w) = self.kkt.solve(&b, &h);
        if v.iter().chain(&w).any(|x| !x.is_finite()) {
            return Err(GiveUp::Factorization);
        }
        let dm = self.multipliers(&v, &w);
        Ok(Direction {
            dd: v[..n].to_vec(),
            dm,
            v0,
        })
    }

    fn add(&mut self, p: Con, side: i8, v0: Vec<f64>) -> Result<(), GiveUp> {
        let removed = self
            .kkt
            .borders
            .iter()
            .position(|b| *b == Border::Remove { con: p });
        let ok = match removed {
            Some(k) if self.kkt.base.get(p) == side => self.kkt.remove(k),
            _ => {
                let u: Vec<f64> = v0.iter().map(|x| -(side as f64) * x).collect();
                self.kkt.push(Border::Add { con: p, side }, Some(u))
            }
        };
        self.ws.set(p, side);
        if !ok || self.kkt.borders.len() > MAX_BORDER {
            return self.rebase();
        }
        Ok(())
    }

    fn drop(&mut self, c: Con) -> Result<(), GiveUp> {
        let added = (self.kkt.borders.iter())
            .position(|b| matches!(*b, Border::Add { con, .. } if con == c));
        let ok = match added {
            Some(k) => self.kkt.remove(k),
            None => self.kkt.push(Border::Remove { con: c }, None),
        };
        self.ws.set(c, 0);
        let m = self.qp.m();
        self.mult[idx(m, c)] = 0.0;
        if !ok || self.kkt.borders.len() > MAX_BORDER {
            return self.rebase();
        }
        Ok(())
    }

    /// Drops the working constraints whose multipliers have the wrong sign
    /// until none has: the start of the dual iterations must be dual
    /// feasible, and a hot start's working set need not be.
    fn make_dual_feasible(&mut self) -> Result<(), GiveUp> {
        let m = self.qp.m();
        for _ in 0..20 {
            let wrong: Vec<Con> = (self.signed().into_iter())
                .filter(|&(c, s)| (s as f64) * self.mult[idx(m, c)] < -self.tol_d)
                .map(|(c, _)| c)
                .collect();
            if wrong.is_empty() {
                return Ok(());
            }
            if wrong.len() > MAX_BORDER / 2 {
                wrong.iter().for_each(|&c| self.ws.set(c, 0));
                self.rebase()?;
            } else {
                for c in wrong {
                    self.drop(c)?;
                }
                self.resolve()?;
            }
        }
        Err(GiveUp::Check)
    }

    /// Raises `p`'s multiplier until `p` holds; `false` when no step can
    /// satisfy it (the QP is infeasible).
    fn satisfy(&mut self, p: Con, side: i8, iterations: &mut usize) -> Result<bool, GiveUp> {
        let m = self.qp.m();
        let sg = side as f64;
        loop {
            *iterations += 1;
            let Direction { dd, dm, v0 } = self.direction(p, side)?;
            let curv = -sg * self.kkt.dot(p, &dd);
            let a2 = self.kkt.norm2(p);
            if curv < -1e-3 * a2 * self.curv_scale {
                return Err(GiveUp::Indefinite);
            }
            // a constraint dependent on the working set has no curvature
            // along it; roundoff leaves a small value of either sign
            let dependent = curv <= 1e-8 * a2 * self.curv_scale;
            if !dependent {
                self.curv_scale = self.curv_scale.max(curv / a2);
            }
            let r = self.kkt.dot(p, &self.d) - self.bound(p, side);
            let t2 = if dependent {
                f64::INFINITY
            } else {
                sg * r / curv
            };
            let mut t1 = f64::INFINITY;
            let mut leaving = None;
            let signed = self.signed();
            for &(c, s) in &signed {
                let dy = dm[idx(m, c)];
                if (s as f64) * dy < 0.0 {
                    let t = (-self.mult[idx(m, c)] / dy).max(0.0);
                    if t < t1 {
                        t1 = t;
                        leaving = Some(c);
                    }
                }
            }
            if t1.is_infinite() && t2.is_infinite() {
                return Ok(false);
            }
            let t = t1.min(t2);
            if !dependent {
                self.d.iter_mut().zip(&dd).for_each(|(x, v)| *x += t * v);
            }
            for &(c, _) in &signed {
                self.mult[idx(m, c)] += t * dm[idx(m, c)];
            }
            self.mult[idx(m, p)] += sg * t;
            if t2 <= t1 {
                self.add(p, side, v0)?;
                return Ok(true);
            }
            if let Some(c) = leaving {
                self.drop(c)?;
            }
        }
    }
}

/// Solves the QP from the working set `start` (a hot start, or the
/// equality rows and fixed variables alone).
pub(super) fn run(
    bases: &mut Vec<Base>,
    qp: &QpData,
    kinds: &[Kind],
    at: &Csc,
    start: &Sides,
    tol: f64,
    max_iter: usize,
) -> Result<Outcome, GiveUp> {
    let (n, m) = (qp.n(), qp.m());
    let bn = (qp.lb.iter().chain(qp.ub).chain(qp.l).chain(qp.u))
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let mut st = State {
        kkt: Kkt::new(bases, qp, at),
        qp,
        kinds,
        ws: start.clone(),
        d: vec![0.0; n],
        mult: vec![0.0; m + n],
        tol_p: tol * (1.0 + bn),
        tol_d: tol * (1.0 + norm_inf(qp.q)),
        curv_scale: 1.0,
    };
    st.rebase()?;
    st.make_dual_feasible()?;
    let mut iterations = 0;
    let mut status = QpStatus::Solved;
    let mut since_resolve = 0;
    let mut checks = 0;
    loop {
        if iterations > max_iter {
            return Err(GiveUp::Iterations);
        }
        match st.most_violated() {
            Some((p, side, _)) => {
                if !st.satisfy(p, side, &mut iterations)? {
                    status = QpStatus::Infeasible;
                    break;
                }
                since_resolve += 1;
                // the updated point drifts from the working set's minimizer
                if since_resolve >= 10 {
                    st.resolve()?;
                    since_resolve = 0;
                }
            }
            None => {
                // confirm on a fresh solve of the working set
                st.resolve()?;
                since_resolve = 0;
                checks += 1;
                let before = st.ws.clone();
                st.make_dual_feasible()?;
                if st.ws == before && st.most_violated().is_none() {
                    break;
                }
                if checks > 5 {
                    return Err(GiveUp::Check);
                }
            }
        }
    }
    Ok(Outcome {
        status,
        d: st.d,
        mult: st.mult,
        working: st.ws,
        iterations,
        factorizations: st.kkt.factorizations,
        updates: st.kkt.updates,
    })
}
