//! The KKT system of a working set: a factored base matrix and a dense
//! Schur complement for the constraints that entered or left the working
//! set since the base was factored.
//!
//! The base `K0` is the KKT matrix of the base working set alone: its
//! rows of `A`, one unit row per variable at a bound, nothing of the
//! inactive constraints (whose rows would only add fill to the factors).
//! Its symbolic analysis is kept for the next QPs, whose working sets are
//! often the same. A later change borders `K0`:
//!
//! ```text
//! [ K0  V ] [ v ]   [ b ]     added constraint a'd = beta:  V = [a; 0], h = beta
//! [ V'  0 ] [ w ] = [ h ]     removed base constraint at position p:
//!                                                          V = e_p,    h = 0
//! ```
//!
//! solved with `K0`'s factors and the dense Schur complement
//! `S = -V' K0^-1 V`: `w = S^-1 (h - V' K0^-1 b)`, `v = K0^-1 b - U w` with
//! `U = K0^-1 V` kept column by column.

use super::{Con, Sides};
use crate::qp::kkt::{Kind, Pattern, NONE};
use crate::qp::QpData;
use crate::sparse::Csc;
use faer::linalg::solvers::Solve;

/// Regularization of the base's constraint block and primal diagonal; the
/// solves refine against the matrix without it.
const EPS_ROW: f64 = 1e-9;
/// The relative residual a solve refines to, and the largest it accepts:
/// a solve left above it means the factorization has broken down.
const SOLVE_TOL: f64 = 1e-11;
const SOLVE_ACCEPT: f64 = 1e-7;
const EPS_PRIMAL: f64 = 1e-12;

/// Base patterns kept per QP shape, and the changes of working set up to
/// which one is reused with a border.
const BASES: usize = 4;
const REUSE: usize = 6;

/// A kept base: the symbolic factorization of one working set's KKT
/// matrix, with its matrices (regularized and exact) to refill.
pub(super) struct Base {
    pat: Pattern,
    sides: Sides,
    /// Each variable's unit row, if it has one.
    unit: Vec<usize>,
    k_reg: Csc,
    k_exact: Csc,
}

impl Base {
    fn new(qp: &QpData, sides: &Sides) -> Option<Base> {
        let n = qp.n();
        let kinds: Vec<Kind> = (sides.rows.iter())
            .map(|&s| if s != 0 { Kind::Eq } else { Kind::Free })
            .collect();
        let fixed: Vec<usize> = (0..n).filter(|&j| sides.vars[j] != 0).collect();
        let pat = Pattern::new(qp, &kinds, &fixed)?;
        let mut unit = vec![NONE; n];
        for (f, &j) in fixed.iter().enumerate() {
            unit[j] = pat.dim - fixed.len() + f;
        }
        Some(Base {
            unit,
            k_reg: pat.k.clone(),
            k_exact: pat.k.clone(),
            pat,
            sides: sides.clone(),
        })
    }
}

/// A column of the border.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Border {
    /// A constraint outside the base, held at its `side`.
    Add { con: Con, side: i8 },
    /// A base constraint left out again.
    Remove { con: Con },
}

/// The base factorization of one QP and its border.
pub(super) struct Kkt<'a> {
    bases: &'a mut Vec<Base>,
    /// The current base's index in `bases`.
    cur: usize,
    qp: &'a QpData<'a>,
    /// `A'`: its column `i` is row `i` of `A`.
    at: &'a Csc,
    /// The base working set.
    pub base: Sides,
    pub borders: Vec<Border>,
    /// `K0^-1 V`, one column per border.
    u: Vec<Vec<f64>>,
    /// `S`, row-major.
    s: Vec<f64>,
    lu: Option<faer::linalg::solvers::PartialPivLu<f64>>,
    pub factorizations: usize,
    pub updates: usize,
}

impl<'a> Kkt<'a> {
    pub fn new(bases: &'a mut Vec<Base>, qp: &'a QpData<'a>, at: &'a Csc) -> Kkt<'a> {
        Kkt {
            bases,
            cur: usize::MAX,
            qp,
            at,
            base: Sides::empty(qp.n(), qp.m()),
            borders: Vec::new(),
            u: Vec::new(),
            s: Vec::new(),
            lu: None,
            factorizations: 0,
            updates: 0,
        }
    }

    pub fn dim(&self) -> usize {
        self.bases[self.cur].pat.dim
    }

    /// Where a base constraint's multiplier sits in `K0`.
    pub fn pos(&self, con: Con) -> Option<usize> {
        let k = match con {
            Con::Row(i) => self.bases[self.cur].pat.krow[i],
            Con::Var(j) => self.bases[self.cur].unit[j],
        };
        (k != NONE).then_some(k)
    }

    /// Factors `K0` for the base working set `base`; clears the border. A
    /// kept base within [`REUSE`] changes of `base` is factored instead,
    /// with the changes as its border: a new symbolic analysis costs more
    /// than a few border columns.
    pub fn factor(&mut self, base: &Sides) -> bool {
        let near = (self.bases.iter().enumerate())
            .map(|(k, b)| (k, b.sides.differences(base)))
            .min_by_key(|&(_, d)| d);
        match near {
            Some((k, d)) if d <= REUSE => {
                if !self.factor_base(k) {
                    return false;
                }
                self.border_to(base)
            }
            _ => {
                let Some(b) = Base::new(self.qp, base) else {
                    return false;
                };
                if self.bases.len() >= BASES {
                    self.bases.remove(0);
                }
                self.bases.push(b);
                self.factor_base(self.bases.len() - 1)
            }
        }
    }

    /// Borders the factored base so that the working set becomes `target`.
    fn border_to(&mut self, target: &Sides) -> bool {
        let changes: Vec<(Con, i8, i8)> = (self.base.iter())
            .zip(target.iter())
            .filter(|((_, a), (_, b))| a != b)
            .map(|((c, a), (_, b))| (c, a, b))
            .collect();
        for (con, from, to) in changes {
            if from != 0 && !self.push(Border::Remove { con }, None) {
                return false;
            }
            if to != 0 && !self.push(Border::Add { con, side: to }, None) {
                return false;
            }
        }
        true
    }

    /// Factors kept base `k` numerically, with no border.
    fn factor_base(&mut self, k: usize) -> bool {
        let qp = self.qp;
        let n = qp.n();
        self.cur = k;
        let b = &mut self.bases[k];
        let ncon = b.pat.dim - n;
        (b.pat).fill(qp, &vec![0.0; n], &vec![0.0; ncon], &mut b.k_exact);
        let (dx, dr) = (vec![EPS_PRIMAL; n], vec![-EPS_ROW; ncon]);
        b.pat.fill(qp, &dx, &dr, &mut b.k_reg);
        self.base = b.sides.clone();
        self.borders.clear();
        self.u.clear();
        self.s.clear();
        self.lu = None;
        self.factorizations += 1;
        b.pat.factor(&b.k_reg.nzval)
    }

    /// `K0^-1 b`; a breakdown of the factorization makes it NaN.
    fn solve_base(&mut self, b: &[f64]) -> Vec<f64> {
        let Base { pat, k_exact, .. } = &mut self.bases[self.cur];
        let (mut x, res) = pat.solve_refined(k_exact, b, SOLVE_TOL);
        if res.is_nan() || res > SOLVE_ACCEPT {
            x[0] = f64::NAN;
        }
        x
    }

    /// `a' x[..n]` for a constraint's normal `a`.
    pub fn dot(&self, con: Con, x: &[f64]) -> f64 {
        match con {
            Con::Row(i) => {
                let r = self.at.colptr[i]..self.at.colptr[i + 1];
                self.at.rowval[r.clone()]
                    .iter()
                    .zip(&self.at.nzval[r])
                    .map(|(&j, v)| v * x[j])
                    .sum()
            }
            Con::Var(j) => x[j],
        }
    }

    /// `|a|^2` for a constraint's normal `a`.
    pub fn norm2(&self, con: Con) -> f64 {
        match con {
            Con::Row(i) => (self.at.nzval[self.at.colptr[i]..self.at.colptr[i + 1]].iter())
                .map(|v| v * v)
                .sum(),
            Con::Var(_) => 1.0,
        }
    }

    /// Adds `sign * a` to `x[..n]`.
    pub fn axpy(&self, con: Con, sign: f64, x: &mut [f64]) {
        match con {
            Con::Row(i) => {
                for k in self.at.colptr[i]..self.at.colptr[i + 1] {
                    x[self.at.rowval[k]] += sign * self.at.nzval[k];
                }
            }
            Con::Var(j) => x[j] += sign,
        }
    }

    /// `V_b' x` for the border column `b`.
    fn border_dot(&self, b: Border, x: &[f64]) -> f64 {
        match b {
            Border::Add { con, .. } => self.dot(con, x),
            Border::Remove { con } => self.pos(con).map_or(0.0, |p| x[p]),
        }
    }

    fn refactor_schur(&mut self) -> bool {
        let k = self.borders.len();
        self.updates += 1;
        if k == 0 {
            self.lu = None;
            return true;
        }
        let s = faer::Mat::<f64>::from_fn(k, k, |r, c| self.s[r * k + c]);
        let lu = s.partial_piv_lu();
        // a singular S: the border is linearly dependent on the base
        let ok = (0..k).all(|i| {
            let v = lu.U()[(i, i)];
            v.is_finite() && v.abs() > 1e-14 * (1.0 + s[(i, i)].abs())
        });
        self.lu = Some(lu);
        ok
    }

    /// Appends a border column whose `K0^-1 V` is `u` (computed here when
    /// `None`); false when the enlarged system is singular.
    pub fn push(&mut self, b: Border, u: Option<Vec<f64>>) -> bool {
        let u = match u {
            Some(u) => u,
            None => {
                let mut e = vec![0.0; self.dim()];
                match b {
                    Border::Add { con, .. } => self.axpy(con, 1.0, &mut e),
                    Border::Remove { con } => match self.pos(con) {
                        Some(p) => e[p] = 1.0,
                        None => return false,
                    },
                }
                self.solve_base(&e)
            }
        };
        let k = self.borders.len();
        let mut s = vec![0.0; (k + 1) * (k + 1)];
        for r in 0..k {
            s[r * (k + 1)..r * (k + 1) + k].copy_from_slice(&self.s[r * k..r * k + k]);
        }
        for r in 0..k {
            let v = -self.border_dot(b, &self.u[r]);
            s[r * (k + 1) + k] = v;
            s[k * (k + 1) + r] = v;
        }
        s[k * (k + 1) + k] = -self.border_dot(b, &u);
        self.s = s;
        self.borders.push(b);
        self.u.push(u);
        self.refactor_schur()
    }

    /// Deletes border column `idx`.
    pub fn remove(&mut self, idx: usize) -> bool {
        let k = self.borders.len();
        let mut s = Vec::with_capacity((k - 1) * (k - 1));
        for r in (0..k).filter(|&r| r != idx) {
            for c in (0..k).filter(|&c| c != idx) {
                s.push(self.s[r * k + c]);
            }
        }
        self.s = s;
        self.borders.remove(idx);
        self.u.remove(idx);
        self.refactor_schur()
    }

    /// Solves the bordered system for `(b, h)`: returns `(K0^-1 b, v, w)`.
    pub fn solve(&mut self, b: &[f64], h: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let v0 = self.solve_base(b);
        let k = self.borders.len();
        if k == 0 {
            return (v0.clone(), v0, Vec::new());
        }
        let g =
            faer::Mat::<f64>::from_fn(k, 1, |r, _| h[r] - self.border_dot(self.borders[r], &v0));
        let w = match &self.lu {
            Some(lu) => lu.solve(&g),
            None => g,
        };
        let w: Vec<f64> = (0..k).map(|r| w[(r, 0)]).collect();
        let mut v = v0.clone();
        for (col, wr) in self.u.iter().zip(&w) {
            v.iter_mut().zip(col).for_each(|(a, c)| *a -= wr * c);
        }
        (v0, v, w)
    }
}
