//! Ruiz equilibration of a QP, shared by the backends that factor its KKT
//! matrix themselves.

use super::{QpData, QpSolution};
use crate::sparse::Csc;

/// The largest magnitude in each column of `D P D`, for `P` holding the
/// upper triangle of a symmetric matrix.
fn p_col_max(p: &Csc, d: &[f64]) -> Vec<f64> {
    let mut col = vec![0.0f64; p.ncols];
    for c in 0..p.ncols {
        for t in p.colptr[c]..p.colptr[c + 1] {
            let r = p.rowval[t];
            let v = (d[r] * p.nzval[t] * d[c]).abs();
            col[c] = col[c].max(v);
            col[r] = col[r].max(v);
        }
    }
    col
}

/// Ruiz equilibration of `[P A'; A 0]`: `P~ = c D P D`, `q~ = c D q`,
/// `A~ = E A D`, bounds divided by `D`, rows' sides times `E`.
#[derive(Clone)]
pub(super) struct Scaling {
    pub(super) d: Vec<f64>,
    pub(super) e: Vec<f64>,
    pub(super) c: f64,
}

impl Scaling {
    pub(super) fn ruiz(qp: &QpData) -> Scaling {
        let (n, m) = (qp.n(), qp.m());
        let mut d = vec![1.0; n];
        let mut e = vec![1.0; m];
        let clamp = |v: f64| {
            if v > 0.0 {
                (1.0 / v.sqrt()).clamp(1e-4, 1e4)
            } else {
                1.0
            }
        };
        for _ in 0..10 {
            let mut col = p_col_max(qp.p, &d);
            let mut row = vec![0.0f64; m];
            for c in 0..n {
                for t in qp.a.colptr[c]..qp.a.colptr[c + 1] {
                    let r = qp.a.rowval[t];
                    let v = (e[r] * qp.a.nzval[t] * d[c]).abs();
                    col[c] = col[c].max(v);
                    row[r] = row[r].max(v);
                }
            }
            for j in 0..n {
                d[j] *= clamp(col[j]);
            }
            for i in 0..m {
                e[i] *= clamp(row[i]);
            }
        }
        // the objective's scale: the mean column size of P~ and the size of q~
        let col = p_col_max(qp.p, &d);
        let mean = if n > 0 {
            col.iter().sum::<f64>() / n as f64
        } else {
            0.0
        };
        let qn = (0..n).fold(0.0f64, |a, j| a.max((d[j] * qp.q[j]).abs()));
        let s = mean.max(qn);
        let c = if s > 0.0 {
            (1.0 / s).clamp(1e-4, 1e4)
        } else {
            1.0
        };
        Scaling { d, e, c }
    }

    pub(super) fn matrices(&self, qp: &QpData) -> (Csc, Csc) {
        let mut p = qp.p.clone();
        for c in 0..p.ncols {
            for t in p.colptr[c]..p.colptr[c + 1] {
                p.nzval[t] *= self.c * self.d[p.rowval[t]] * self.d[c];
            }
        }
        let mut a = qp.a.clone();
        for c in 0..a.ncols {
            for t in a.colptr[c]..a.colptr[c + 1] {
                a.nzval[t] *= self.e[a.rowval[t]] * self.d[c];
            }
        }
        (p, a)
    }
}

/// The data of an equilibrated QP, owned; [`Scaled::data`] views it.
pub(super) struct Scaled {
    p: Csc,
    a: Csc,
    q: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

impl Scaled {
    pub(super) fn data(&self) -> QpData<'_> {
        QpData {
            p: &self.p,
            q: &self.q,
            a: &self.a,
            l: &self.l,
            u: &self.u,
            lb: &self.lb,
            ub: &self.ub,
        }
    }
}

impl Scaling {
    /// The equilibrated QP.
    pub(super) fn apply(&self, qp: &QpData) -> Scaled {
        let (n, m) = (qp.n(), qp.m());
        let (p, a) = self.matrices(qp);
        Scaled {
            p,
            a,
            q: (0..n).map(|j| self.c * self.d[j] * qp.q[j]).collect(),
            l: (0..m).map(|i| self.e[i] * qp.l[i]).collect(),
            u: (0..m).map(|i| self.e[i] * qp.u[i]).collect(),
            lb: (0..n).map(|j| qp.lb[j] / self.d[j]).collect(),
            ub: (0..n).map(|j| qp.ub[j] / self.d[j]).collect(),
        }
    }

    /// The original QP's solution from the equilibrated one's.
    pub(super) fn unscale(&self, sol: &mut QpSolution) {
        for j in 0..sol.d.len() {
            sol.d[j] *= self.d[j];
            sol.z[j] /= self.c * self.d[j];
        }
        for i in 0..sol.y.len() {
            sol.y[i] *= self.e[i] / self.c;
        }
    }
}
