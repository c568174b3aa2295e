//! The symmetric quasidefinite KKT matrix the QP backends factor:
//!
//! ```text
//! [ P + D_x   A'   F' ]     D_x, D_r: diagonal terms chosen by the backend
//! [ A        D_r      ]     F: one unit row per listed ("fixed") variable
//! [ F                 ]
//! ```
//!
//! Its symbolic analysis (AMD ordering, supernodes) is done once per
//! sparsity pattern; each numeric factorization is faer's supernodal LDL'
//! with dynamic regularization, and solves refine against the exact matrix.

use super::QpData;
use crate::sparse::{norm_inf, Csc};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub(super) enum Kind {
    /// No finite side: the row is left out.
    Free,
    Eq,
    Ineq,
}

/// The matrix `K` for one sparsity pattern, its symbolic factorization and
/// workspace.
pub(super) struct Pattern {
    // the key
    pub(super) n: usize,
    pub(super) p_colptr: Vec<usize>,
    pub(super) p_rowval: Vec<usize>,
    pub(super) a_colptr: Vec<usize>,
    pub(super) a_rowval: Vec<usize>,
    pub(super) kinds: Vec<Kind>,
    pub(super) fixed: Vec<usize>,
    // K's upper triangle: the variables, then the kept rows of A, then
    // one row per fixed variable
    pub(super) dim: usize,
    pub(super) krow: Vec<usize>,
    /// K's pattern (values zero), copied for the matrices filled by `fill`
    pub(super) k: Csc,
    pub(super) p_map: Vec<usize>,
    pub(super) a_map: Vec<usize>,
    pub(super) fixed_map: Vec<usize>,
    pub(super) diag: Vec<usize>,
    pub(super) signs: Vec<i8>,
    pub(super) symbolic: SymbolicCholesky<usize>,
    pub(super) l_values: Vec<f64>,
    pub(super) mem: MemBuffer,
}

pub(super) const NONE: usize = usize::MAX;
pub(super) const REFINE_TOL: f64 = 1e-12;

impl Kind {
    /// The kind of each row of `qp`.
    pub(super) fn of(qp: &QpData) -> Vec<Kind> {
        (0..qp.m())
            .map(|i| {
                if qp.l[i] == qp.u[i] {
                    Kind::Eq
                } else if qp.l[i].is_finite() || qp.u[i].is_finite() {
                    Kind::Ineq
                } else {
                    Kind::Free
                }
            })
            .collect()
    }
}

impl Pattern {
    pub(super) fn matches(&self, qp: &QpData, kinds: &[Kind], fixed: &[usize]) -> bool {
        self.n == qp.n()
            && self.kinds == kinds
            && self.fixed == fixed
            && self.p_colptr == qp.p.colptr
            && self.p_rowval == qp.p.rowval
            && self.a_colptr == qp.a.colptr
            && self.a_rowval == qp.a.rowval
    }

    pub(super) fn new(qp: &QpData, kinds: &[Kind], fixed: &[usize]) -> Option<Pattern> {
        let (n, m) = (qp.n(), qp.m());
        let mut krow = vec![NONE; m];
        let mut dim = n;
        for i in 0..m {
            if kinds[i] != Kind::Free {
                krow[i] = dim;
                dim += 1;
            }
        }
        let first_fixed = dim;
        dim += fixed.len();
        #[derive(Clone, Copy)]
        enum Src {
            P(usize),
            A(usize),
            Fixed(usize),
            Diag,
        }
        let mut cols: Vec<Vec<(usize, Src)>> = vec![Vec::new(); dim];
        for j in 0..n {
            for t in qp.p.colptr[j]..qp.p.colptr[j + 1] {
                let r = qp.p.rowval[t];
                if r <= j {
                    cols[j].push((r, Src::P(t)));
                }
            }
            for t in qp.a.colptr[j]..qp.a.colptr[j + 1] {
                let k = krow[qp.a.rowval[t]];
                if k != NONE {
                    cols[k].push((j, Src::A(t)));
                }
            }
        }
        for (f, &j) in fixed.iter().enumerate() {
            cols[first_fixed + f].push((j, Src::Fixed(f)));
        }
        for (c, col) in cols.iter_mut().enumerate() {
            col.push((c, Src::Diag));
        }
        let mut p_map = vec![NONE; qp.p.nnz()];
        let mut a_map = vec![NONE; qp.a.nnz()];
        let mut fixed_map = vec![NONE; fixed.len()];
        let mut diag = vec![NONE; dim];
        let mut k_colptr = Vec::with_capacity(dim + 1);
        let mut k_rowval = Vec::new();
        k_colptr.push(0);
        for (c, col) in cols.iter_mut().enumerate() {
            col.sort_by_key(|e| e.0);
            for &(r, src) in col.iter() {
                if k_rowval.len() == k_colptr[c] || *k_rowval.last().unwrap() != r {
                    k_rowval.push(r);
                }
                let pos = k_rowval.len() - 1;
                match src {
                    Src::P(t) => p_map[t] = pos,
                    Src::A(t) => a_map[t] = pos,
                    Src::Fixed(f) => fixed_map[f] = pos,
                    Src::Diag => diag[c] = pos,
                }
            }
            k_colptr.push(k_rowval.len());
        }
        let sym = SymbolicSparseColMatRef::new_checked(dim, dim, &k_colptr, None, &k_rowval);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .ok()?;
        let l_values = vec![0.0; symbolic.len_val()];
        let req = StackReq::or(
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        );
        let signs = (0..dim).map(|c| if c < n { 1 } else { -1 }).collect();
        Some(Pattern {
            n,
            p_colptr: qp.p.colptr.clone(),
            p_rowval: qp.p.rowval.clone(),
            a_colptr: qp.a.colptr.clone(),
            a_rowval: qp.a.rowval.clone(),
            kinds: kinds.to_vec(),
            fixed: fixed.to_vec(),
            dim,
            krow,
            k: Csc {
                nrows: dim,
                ncols: dim,
                nzval: vec![0.0; k_rowval.len()],
                colptr: k_colptr,
                rowval: k_rowval,
            },
            p_map,
            a_map,
            fixed_map,
            diag,
            signs,
            symbolic,
            l_values,
            mem: MemBuffer::new(req),
        })
    }

    /// Fills `k` (a copy of `self.k`) with `K` for the diagonal terms `dx`
    /// (variables) and `dr` (the kept rows and fixed variables, in K's
    /// order from `n`).
    pub(super) fn fill(&self, qp: &QpData, dx: &[f64], dr: &[f64], k: &mut Csc) {
        let k = &mut k.nzval;
        k.iter_mut().for_each(|v| *v = 0.0);
        for (t, &pos) in self.p_map.iter().enumerate() {
            if pos != NONE {
                k[pos] += qp.p.nzval[t];
            }
        }
        for (t, &pos) in self.a_map.iter().enumerate() {
            if pos != NONE {
                k[pos] += qp.a.nzval[t];
            }
        }
        for &pos in &self.fixed_map {
            k[pos] += 1.0;
        }
        for j in 0..self.n {
            k[self.diag[j]] += dx[j];
        }
        for (c, v) in dr.iter().enumerate() {
            k[self.diag[self.n + c]] += v;
        }
    }

    pub(super) fn factor(&mut self, k: &[f64]) -> bool {
        let sym = SymbolicSparseColMatRef::new_checked(
            self.dim,
            self.dim,
            &self.k.colptr,
            None,
            &self.k.rowval,
        );
        let mat = SparseColMatRef::new(sym, k);
        let reg = LdltRegularization {
            dynamic_regularization_signs: Some(&self.signs),
            dynamic_regularization_delta: 1e-7,
            dynamic_regularization_epsilon: 1e-13,
        };
        let res = self
            .symbolic
            .factorize_numeric_ldlt(
                &mut self.l_values,
                mat,
                Side::Upper,
                reg,
                Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .is_ok();
        res && self.l_values.iter().all(|v| v.is_finite())
    }

    pub(super) fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let f = LdltRef::new(&self.symbolic, &self.l_values);
        let dim = rhs.len();
        f.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, dim, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
    }

    /// Solves `K x = b` (the factorized matrix is `K` up to the
    /// regularization of the equality rows) with iterative refinement
    /// against `k_exact`.
    pub(super) fn solve(&mut self, k_exact: &Csc, b: &[f64]) -> Vec<f64> {
        self.solve_refined(k_exact, b, REFINE_TOL).0
    }

    /// [`Pattern::solve`] to the relative residual `tol`: the solution
    /// and its residual relative to `1 + |b|`.
    pub(super) fn solve_refined(&mut self, k_exact: &Csc, b: &[f64], tol: f64) -> (Vec<f64>, f64) {
        let mut x = b.to_vec();
        self.solve_in_place(&mut x);
        let scale = 1.0 + norm_inf(b);
        let mut last = f64::INFINITY;
        let mut kx = vec![0.0; x.len()];
        for _ in 0..10 {
            kx.iter_mut().for_each(|v| *v = 0.0);
            k_exact.sym_upper_mul_add(&x, &mut kx);
            let mut r: Vec<f64> = b.iter().zip(&kx).map(|(a, c)| a - c).collect();
            let rn = norm_inf(&r);
            // converged, or no longer improving
            if rn.is_nan() || rn <= tol * scale || rn > 0.5 * last {
                return (x, rn.min(last) / scale);
            }
            last = rn;
            self.solve_in_place(&mut r);
            x.iter_mut().zip(&r).for_each(|(a, c)| *a += c);
        }
        (x, last / scale)
    }
}
