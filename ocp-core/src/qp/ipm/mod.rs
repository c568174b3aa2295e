//! The default QP backend: a primal-dual interior-point method (Mehrotra's
//! predictor-corrector) built for the SQP's QPs.
//!
//! Every inequality side (`a_i'd >= l_i`, `a_i'd <= u_i`, `d_j >= lb_j`,
//! `d_j <= ub_j`) gets a slack `s > 0` and a multiplier `z > 0`; the Newton
//! system of each iteration is the quasidefinite matrix
//!
//! ```text
//! [ P + D_b    A'      ]      D_b: bound sides' z/s (diagonal)
//! [ A        -W^-1, -eps ]    W:  rows' z/s; -eps on equality rows
//! ```
//!
//! of fixed sparsity: its symbolic analysis (AMD ordering, supernodes) is
//! done once per sparsity pattern and kept between calls, and each
//! iteration refactorizes it numerically (faer's supernodal LDL', which
//! runs dense kernels on the dense blocks a single-interval Gauss
//! transcription makes) and solves twice with iterative refinement.
//! Variables with `lb = ub` become equality rows; the QP is equilibrated
//! (Ruiz) before it is solved. When the iterations stall (the conditioning
//! of the late iterates limits the accuracy of the directions) the best
//! iterate is returned, as `Inaccurate` if it is close to the tolerances.
//! A QP it finds infeasible (the multipliers run away while the primal
//! residual stalls) is reported so; one it does not settle otherwise
//! (stalled far from a solution, or a failed factorization) goes to
//! Clarabel, which decides it.

mod iteration;

use super::{ClarabelQp, QpData, QpSolution, QpSolver, QpStatus};
use crate::sparse::{norm_inf, Csc};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use iteration::run;

/// The interior-point QP solver with its cached symbolic factorizations.
pub struct IpmQp {
    /// Relative tolerance on the residuals and the complementarity.
    pub tol: f64,
    pub max_iter: usize,
    cache: Vec<Pattern>,
    /// Solves the QPs this method does not.
    pub fallback: ClarabelQp,
}

impl Default for IpmQp {
    fn default() -> Self {
        IpmQp {
            tol: 1e-9,
            max_iter: 100,
            cache: Vec::new(),
            fallback: ClarabelQp::default(),
        }
    }
}

impl Clone for IpmQp {
    /// A copy with the same settings and an empty cache.
    fn clone(&self) -> Self {
        IpmQp {
            tol: self.tol,
            max_iter: self.max_iter,
            cache: Vec::new(),
            fallback: self.fallback.clone(),
        }
    }
}

impl std::fmt::Debug for IpmQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpmQp")
            .field("tol", &self.tol)
            .field("max_iter", &self.max_iter)
            .field("cached_patterns", &self.cache.len())
            .finish()
    }
}

/// How many sparsity patterns are kept (the SQP uses two: its QP, which
/// the second-order correction shares, and the elastic QP).
const CACHE: usize = 3;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    /// No finite side: the row is left out.
    Free,
    Eq,
    Ineq,
}

/// The matrix `K` for one sparsity pattern, its symbolic factorization and
/// workspace.
struct Pattern {
    // the key
    n: usize,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    kinds: Vec<Kind>,
    fixed: Vec<usize>,
    // K's upper triangle: the variables, then the kept rows of A, then
    // one row per fixed variable
    dim: usize,
    krow: Vec<usize>,
    /// K's pattern (values zero), copied for the matrices filled by `fill`
    k: Csc,
    p_map: Vec<usize>,
    a_map: Vec<usize>,
    fixed_map: Vec<usize>,
    diag: Vec<usize>,
    signs: Vec<i8>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
}

const NONE: usize = usize::MAX;
const REFINE_TOL: f64 = 1e-12;

impl Pattern {
    fn matches(&self, qp: &QpData, kinds: &[Kind], fixed: &[usize]) -> bool {
        self.n == qp.n()
            && self.kinds == kinds
            && self.fixed == fixed
            && self.p_colptr == qp.p.colptr
            && self.p_rowval == qp.p.rowval
            && self.a_colptr == qp.a.colptr
            && self.a_rowval == qp.a.rowval
    }

    fn new(qp: &QpData, kinds: &[Kind], fixed: &[usize]) -> Option<Pattern> {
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
    fn fill(&self, qp: &QpData, dx: &[f64], dr: &[f64], k: &mut Csc) {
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

    fn factor(&mut self, k: &[f64]) -> bool {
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

    fn solve_in_place(&mut self, rhs: &mut [f64]) {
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
    fn solve(&mut self, k_exact: &Csc, b: &[f64]) -> Vec<f64> {
        let mut x = b.to_vec();
        self.solve_in_place(&mut x);
        let bn = norm_inf(b);
        let mut last = f64::INFINITY;
        for _ in 0..10 {
            let mut kx = vec![0.0; x.len()];
            k_exact.sym_upper_mul_add(&x, &mut kx);
            let mut r: Vec<f64> = b.iter().zip(&kx).map(|(a, c)| a - c).collect();
            let rn = norm_inf(&r);
            // converged, or no longer improving
            if rn.is_nan() || rn <= REFINE_TOL * (1.0 + bn) || rn > 0.5 * last {
                break;
            }
            last = rn;
            self.solve_in_place(&mut r);
            x.iter_mut().zip(&r).for_each(|(a, c)| *a += c);
        }
        x
    }
}

impl QpSolver for IpmQp {
    fn name(&self) -> &'static str {
        "ipm"
    }

    fn solve(&mut self, qp: &QpData) -> QpSolution {
        let own = self.solve_own(qp);
        // its own infeasibility verdict is taken: confirming it costs the
        // fallback a full solve, and a wrong verdict costs the SQP only an
        // elastic QP, which has the same answer when the QP is feasible
        if own.status.usable() || own.status == QpStatus::Infeasible {
            return own;
        }
        let mut other = self.fallback.solve(qp);
        other.iterations += own.iterations;
        other
    }
}

impl IpmQp {
    /// This method alone, without the fallback.
    pub fn solve_own(&mut self, qp: &QpData) -> QpSolution {
        let (n, m) = (qp.n(), qp.m());
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(qp.q)
            || !finite(&qp.p.nzval)
            || !finite(&qp.a.nzval)
            || !finite(qp.lb)
            || !finite(qp.ub)
            || qp.l.iter().chain(qp.u).any(|v| v.is_nan())
        {
            return QpSolution::failed(n, m, QpStatus::Failed);
        }
        // l > u, or a row equal to an infinite value: no point satisfies it
        let empty_row =
            |i: usize| qp.l[i] > qp.u[i] || (qp.l[i] == qp.u[i] && !qp.l[i].is_finite());
        if (0..m).any(empty_row) || (0..n).any(|j| qp.lb[j] > qp.ub[j]) {
            return QpSolution::failed(n, m, QpStatus::Infeasible);
        }
        let kinds: Vec<Kind> = (0..m)
            .map(|i| {
                if qp.l[i] == qp.u[i] {
                    Kind::Eq
                } else if qp.l[i].is_finite() || qp.u[i].is_finite() {
                    Kind::Ineq
                } else {
                    Kind::Free
                }
            })
            .collect();
        let fixed: Vec<usize> = (0..n).filter(|&j| qp.lb[j] == qp.ub[j]).collect();
        let slot = match self
            .cache
            .iter()
            .position(|p| p.matches(qp, &kinds, &fixed))
        {
            Some(k) => k,
            None => {
                let Some(p) = Pattern::new(qp, &kinds, &fixed) else {
                    return QpSolution::failed(n, m, QpStatus::Failed);
                };
                if self.cache.len() >= CACHE {
                    self.cache.remove(0);
                }
                self.cache.push(p);
                self.cache.len() - 1
            }
        };
        let (tol, max_iter) = (self.tol, self.max_iter);
        // solve the equilibrated QP, return the original one's solution
        let sc = Scaling::ruiz(qp);
        let (p, a) = sc.matrices(qp);
        let q: Vec<f64> = (0..n).map(|j| sc.c * sc.d[j] * qp.q[j]).collect();
        let l: Vec<f64> = (0..m).map(|i| sc.e[i] * qp.l[i]).collect();
        let u: Vec<f64> = (0..m).map(|i| sc.e[i] * qp.u[i]).collect();
        let lb: Vec<f64> = (0..n).map(|j| qp.lb[j] / sc.d[j]).collect();
        let ub: Vec<f64> = (0..n).map(|j| qp.ub[j] / sc.d[j]).collect();
        let scaled = QpData {
            p: &p,
            q: &q,
            a: &a,
            l: &l,
            u: &u,
            lb: &lb,
            ub: &ub,
        };
        let mut sol = run(&mut self.cache[slot], &scaled, tol, max_iter);
        for j in 0..n {
            sol.d[j] *= sc.d[j];
            sol.z[j] /= sc.c * sc.d[j];
        }
        for i in 0..m {
            sol.y[i] *= sc.e[i] / sc.c;
        }
        sol
    }
}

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
struct Scaling {
    d: Vec<f64>,
    e: Vec<f64>,
    c: f64,
}

impl Scaling {
    fn ruiz(qp: &QpData) -> Scaling {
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

    fn matrices(&self, qp: &QpData) -> (Csc, Csc) {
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
