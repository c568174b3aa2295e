//! The QP's equality rows eliminated: `d = d0 + T w` over the free
//! variables `w` that a pivoted LU of the equality rows leaves, and the
//! dense QP in `w` that the dual method solves.
//!
//! With `E` the equality rows over the variables that are not fixed, a
//! [`NullSpace`] of `E` picks a basis `B` of its columns. The other
//! variables `N` stay as they are (their bounds stay bounds) and the basic
//! ones follow them, so their bounds become the dense QP's rows.

use super::goldfarb::{Con as DCon, DenseQp};
use crate::nullspace::NullSpace;
use crate::qp::kkt::Kind;
use crate::qp::QpData;
use crate::sparse::Csc;
use faer::Mat;

/// Why a QP was not condensed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Skip {
    /// The dense work would cost more than the sparse methods.
    TooLarge,
    /// The equality rows are (numerically) dependent.
    Dependent,
}

/// What the elimination keeps of a QP's matrices, objective and fixed
/// variables alone: a QP with the same ones and other row or variable
/// bounds (the second-order correction's, the elastic QP after an
/// inconsistent plain one) reuses it.
pub(super) struct Core {
    /// The fixed variables (`lb = ub`), the basic ones and those in `w`.
    pub(super) fixed: Vec<usize>,
    pub(super) basic: Vec<usize>,
    pub(super) nonbasic: Vec<usize>,
    pub(super) eq_rows: Vec<usize>,
    pub(super) ineq_rows: Vec<usize>,
    /// The basis of `E`'s columns.
    ns: NullSpace,
    /// `T`, row-major `n x k`.
    t: Vec<f64>,
    pub(super) h: Vec<f64>,
    /// The dense QP's rows: `A T` on the inequality rows, then `T` on the
    /// basic variables, row-major.
    c: Vec<f64>,
    /// `A'`, for the rows' values at `d0`.
    at: Csc,
}

/// The elimination of one QP and its dense QP.
pub(super) struct Reduced {
    pub(super) core: std::sync::Arc<Core>,
    pub(super) d0: Vec<f64>,
    pub(super) g: Vec<f64>,
    pub(super) cl: Vec<f64>,
    pub(super) cu: Vec<f64>,
    pub(super) wl: Vec<f64>,
    pub(super) wu: Vec<f64>,
}

/// Dense work (flops) above which a QP is left to the sparse methods.
const MAX_WORK: f64 = 4e8;

impl std::ops::Deref for Reduced {
    type Target = Core;

    fn deref(&self) -> &Core {
        &self.core
    }
}

impl Reduced {
    pub(super) fn k(&self) -> usize {
        self.nonbasic.len()
    }

    pub(super) fn dense(&self) -> DenseQp<'_> {
        DenseQp {
            k: self.k(),
            h: &self.core.h,
            g: &self.g,
            c: &self.core.c,
            cl: &self.cl,
            cu: &self.cu,
            wl: &self.wl,
            wu: &self.wu,
            caps: &[],
            slack_curvature: 0.0,
        }
    }

    /// The dense QP's constraint for the QP's `con` (a row of `A` or a
    /// variable's bound), if it has one.
    pub(super) fn dense_con(
        &self,
        row_of: &[Option<usize>],
        var_of: &[Place],
        con: super::Con,
    ) -> Option<DCon> {
        match con {
            super::Con::Row(i) => row_of[i].map(DCon::Row),
            super::Con::Var(j) => match var_of[j] {
                Place::Basic(b) => Some(DCon::Row(self.ineq_rows.len() + b)),
                Place::Free(c) => Some(DCon::Var(c)),
                Place::Fixed => None,
            },
        }
    }

    /// The QP's constraint of a dense one.
    pub(super) fn qp_con(&self, con: DCon) -> super::Con {
        match con {
            DCon::Row(i) if i < self.ineq_rows.len() => super::Con::Row(self.ineq_rows[i]),
            DCon::Row(i) => super::Con::Var(self.basic[i - self.ineq_rows.len()]),
            DCon::Var(c) => super::Con::Var(self.nonbasic[c]),
        }
    }

    /// The maps from the QP's rows and variables to the dense QP's.
    pub(super) fn places(&self, n: usize, m: usize) -> (Vec<Option<usize>>, Vec<Place>) {
        let mut row_of = vec![None; m];
        for (p, &i) in self.ineq_rows.iter().enumerate() {
            row_of[i] = Some(p);
        }
        let mut var_of = vec![Place::Fixed; n];
        for (b, &j) in self.basic.iter().enumerate() {
            var_of[j] = Place::Basic(b);
        }
        for (c, &j) in self.nonbasic.iter().enumerate() {
            var_of[j] = Place::Free(c);
        }
        (row_of, var_of)
    }

    /// `d = d0 + T w`.
    pub(super) fn point(&self, w: &[f64]) -> Vec<f64> {
        let k = self.k();
        let mut d = self.d0.clone();
        for (dj, row) in d.iter_mut().zip(self.t.chunks_exact(k.max(1))) {
            *dj += row.iter().zip(w).map(|(a, b)| a * b).sum::<f64>();
        }
        d
    }

    /// The equality rows' multipliers that make the basic variables'
    /// columns of `r = P d + q + A'y + z` vanish: `E_B' y_E = -r_B`.
    pub(super) fn equality_multipliers(&self, r: &[f64]) -> Vec<f64> {
        let rb: Vec<f64> = self.basic.iter().map(|&j| -r[j]).collect();
        self.ns.solve_basic_transposed(&rb)
    }
}

/// Where a variable of the QP went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Place {
    Fixed,
    Basic(usize),
    Free(usize),
}

/// Eliminates `qp`'s equality rows (kinds as given): the part of the
/// dense QP that the row and variable bounds do not change, but for which
/// variables are fixed; `at` is `A'`.
pub(super) fn factor(qp: &QpData, kinds: &[Kind], at: Csc) -> Result<Core, Skip> {
    let (n, m) = (qp.n(), qp.m());
    let fixed: Vec<usize> = (0..n).filter(|&j| qp.lb[j] == qp.ub[j]).collect();
    let mut free_pos = vec![usize::MAX; n];
    let free: Vec<usize> = (0..n).filter(|&j| qp.lb[j] != qp.ub[j]).collect();
    for (p, &j) in free.iter().enumerate() {
        free_pos[j] = p;
    }
    let eq_rows: Vec<usize> = (0..m).filter(|&i| kinds[i] == Kind::Eq).collect();
    let ineq_rows: Vec<usize> = (0..m).filter(|&i| kinds[i] == Kind::Ineq).collect();
    let (nf, me) = (free.len(), eq_rows.len());
    if me > nf {
        return Err(Skip::Dependent);
    }
    let k = nf - me;
    let work = nf as f64 * (me as f64).powi(2)
        + 2.0 * n as f64 * (k as f64).powi(2)
        + (ineq_rows.len() + me) as f64 * (k as f64).powi(2);
    if work > MAX_WORK {
        return Err(Skip::TooLarge);
    }
    let mut eq_pos = vec![usize::MAX; m];
    for (r, &i) in eq_rows.iter().enumerate() {
        eq_pos[i] = r;
    }
    // E' over the free variables
    let mut et = Mat::<f64>::zeros(nf, me);
    for (j, &fp) in free_pos.iter().enumerate() {
        if fp == usize::MAX {
            continue;
        }
        for p in qp.a.colptr[j]..qp.a.colptr[j + 1] {
            let i = qp.a.rowval[p];
            if eq_pos[i] != usize::MAX {
                et[(fp, eq_pos[i])] += qp.a.nzval[p];
            }
        }
    }
    let ns = NullSpace::new(et).ok_or(Skip::Dependent)?;
    let basic: Vec<usize> = ns.basic().iter().map(|&p| free[p]).collect();
    let nonbasic: Vec<usize> = ns.nonbasic().iter().map(|&p| free[p]).collect();
    // T: the null-space basis over the free variables, zero rows for the
    // fixed ones
    let z = ns.basis();
    let mut t = vec![0.0; n * k];
    for (p, &j) in free.iter().enumerate() {
        t[j * k..(j + 1) * k].copy_from_slice(&z[p * k..(p + 1) * k]);
    }
    let h = reduced_hessian(qp, &t, k);
    // the rows: the inequality rows of A, then the basic variables' bounds
    let mc = ineq_rows.len() + me;
    let mut c = vec![0.0; mc * k];
    for (p, &i) in ineq_rows.iter().enumerate() {
        let row = &mut c[p * k..(p + 1) * k];
        for q in at.colptr[i]..at.colptr[i + 1] {
            let (j, v) = (at.rowval[q], at.nzval[q]);
            row.iter_mut()
                .zip(&t[j * k..(j + 1) * k])
                .for_each(|(a, b)| *a += v * b);
        }
    }
    for (b, &j) in basic.iter().enumerate() {
        let p = ineq_rows.len() + b;
        c[p * k..(p + 1) * k].copy_from_slice(&t[j * k..(j + 1) * k]);
    }
    Ok(Core {
        fixed,
        basic,
        nonbasic,
        eq_rows,
        ineq_rows,
        ns,
        t,
        h,
        c,
        at,
    })
}

/// The dense QP of `qp` on `core` (made from a QP with `qp`'s matrices,
/// objective and fixed variables): the point `d0` that meets the equality
/// rows, the gradient and the bounds.
pub(super) fn complete(core: std::sync::Arc<Core>, qp: &QpData) -> Reduced {
    let n = qp.n();
    let k = core.nonbasic.len();
    // the equality rows' right-hand side with the fixed variables moved over
    let mut eq_pos = vec![usize::MAX; qp.m()];
    for (r, &i) in core.eq_rows.iter().enumerate() {
        eq_pos[i] = r;
    }
    let mut e: Vec<f64> = core.eq_rows.iter().map(|&i| qp.l[i]).collect();
    for &j in &core.fixed {
        for p in qp.a.colptr[j]..qp.a.colptr[j + 1] {
            let i = qp.a.rowval[p];
            if eq_pos[i] != usize::MAX {
                e[eq_pos[i]] -= qp.a.nzval[p] * qp.lb[j];
            }
        }
    }
    let y = core.ns.solve_basic(&e);
    let mut d0 = vec![0.0; n];
    for &j in &core.fixed {
        d0[j] = qp.lb[j];
    }
    for (b, &j) in core.basic.iter().enumerate() {
        d0[j] = y[b];
    }
    let g = reduced_gradient(qp, &core.t, &d0, k);
    let mc = core.ineq_rows.len() + core.basic.len();
    let (mut cl, mut cu) = (vec![0.0; mc], vec![0.0; mc]);
    for (p, &i) in core.ineq_rows.iter().enumerate() {
        let at = &core.at;
        let c0: f64 = (at.colptr[i]..at.colptr[i + 1])
            .map(|q| at.nzval[q] * d0[at.rowval[q]])
            .sum();
        cl[p] = qp.l[i] - c0;
        cu[p] = qp.u[i] - c0;
    }
    for (b, &j) in core.basic.iter().enumerate() {
        let p = core.ineq_rows.len() + b;
        cl[p] = qp.lb[j] - d0[j];
        cu[p] = qp.ub[j] - d0[j];
    }
    let wl = core.nonbasic.iter().map(|&j| qp.lb[j]).collect();
    let wu = core.nonbasic.iter().map(|&j| qp.ub[j]).collect();
    Reduced {
        core,
        d0,
        g,
        cl,
        cu,
        wl,
        wu,
    }
}

/// `T'PT` (column-major, symmetric).
fn reduced_hessian(qp: &QpData, t: &[f64], k: usize) -> Vec<f64> {
    let n = qp.n();
    let p = qp.p;
    // P T, row-major, from P's upper triangle
    let mut pt = vec![0.0; n * k];
    for col in 0..n {
        for q in p.colptr[col]..p.colptr[col + 1] {
            let (r, v) = (p.rowval[q], p.nzval[q]);
            axpy_row(&mut pt, r, v, t, col, k);
            if r != col {
                axpy_row(&mut pt, col, v, t, r, k);
            }
        }
    }
    let tm = faer::MatRef::from_row_major_slice(t, n, k);
    let ptm = faer::MatRef::from_row_major_slice(&pt, n, k);
    let hm = tm.transpose() * ptm;
    let mut h = vec![0.0; k * k];
    for c in 0..k {
        for r in 0..k {
            h[c * k + r] = 0.5 * (hm[(r, c)] + hm[(c, r)]);
        }
    }
    h
}

/// `T'(P d0 + q)`.
fn reduced_gradient(qp: &QpData, t: &[f64], d0: &[f64], k: usize) -> Vec<f64> {
    let mut pd = qp.q.to_vec();
    qp.p.sym_upper_mul_add(d0, &mut pd);
    let mut g = vec![0.0; k];
    for (j, &v) in pd.iter().enumerate() {
        if v != 0.0 {
            g.iter_mut()
                .zip(&t[j * k..(j + 1) * k])
                .for_each(|(a, b)| *a += v * b);
        }
    }
    g
}

/// Row `dst` of `out` plus `v` times row `src` of `t` (both `k` wide).
fn axpy_row(out: &mut [f64], dst: usize, v: f64, t: &[f64], src: usize, k: usize) {
    let s = &t[src * k..(src + 1) * k];
    out[dst * k..(dst + 1) * k]
        .iter_mut()
        .zip(s)
        .for_each(|(a, b)| *a += v * b);
}
