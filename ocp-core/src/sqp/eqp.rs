//! The equality-constrained step of the local phase.
//!
//! Convexifying the Hessian element by element keeps every QP convex, but it
//! changes the curvature the QP sees, and the SQP then converges only
//! linearly. Near a solution the QP's active set settles; the step there is
//! Newton's step on the KKT conditions of the active constraints with the
//! *exact* Hessian of the Lagrangian:
//!
//! ```text
//! [ W  A' ] [ d      ]     [ g       ]
//! [ A  0  ] [ lambda ] = - [ c_A - b ]
//! ```
//!
//! solved with a sparse LDL' (QDLDL, AMD ordering, iterative refinement;
//! faer's sparse LU when that fails), or first with a dense Bunch-Kaufman
//! factorization when the system is dense. Near a minimizer that satisfies the
//! second-order conditions this is the step of a quadratically convergent
//! method. The SQP takes it only when it keeps every inactive linearized
//! constraint satisfied, gives multipliers of the right signs, and is
//! accepted by the line search; otherwise it falls back to the QP's step.

use crate::sparse::{norm_inf, Csc};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};

/// Where the active constraints sit: +1 at the upper bound, -1 at the
/// lower, 2 an equality, 0 inactive.
#[derive(Clone)]
pub struct ActiveSet {
    pub rows: Vec<i8>,
    pub vars: Vec<i8>,
    /// Rows and variables made active because the step crossed them: they
    /// stay active for the rest of the attempt. Freeing them again on a
    /// slightly wrong-signed multiplier made a degenerate bound flip in and
    /// out on every round (seen on the AUV from the clamped cubic: 4 rounds
    /// spent on one variable, every iteration, and no Newton step taken).
    pub pinned_rows: Vec<bool>,
    pub pinned_vars: Vec<bool>,
    /// Changes made by [`newton_step`] so far.
    pub changes: usize,
}

impl ActiveSet {
    /// How many rows and variables sit differently in `other`.
    pub fn differences(&self, other: &ActiveSet) -> usize {
        let rows = self.rows.iter().zip(&other.rows).filter(|(a, b)| a != b);
        let vars = self.vars.iter().zip(&other.vars).filter(|(a, b)| a != b);
        rows.count() + vars.count()
    }

    /// The QP solution's active set: rows with a nonzero multiplier or at a
    /// bound of the linearization, variables at their (NLP) bounds.
    #[allow(clippy::too_many_arguments)]
    pub fn of_qp(
        c: &[f64],
        jd: &[f64],
        (cl, cu): (&[f64], &[f64]),
        y: &[f64],
        x: &[f64],
        d: &[f64],
        (xl, xu): (&[f64], &[f64]),
    ) -> ActiveSet {
        let tol = 1e-6;
        let rows = (0..c.len())
            .map(|i| {
                if cl[i] == cu[i] {
                    return 2;
                }
                let v = c[i] + jd[i];
                let near_hi = cu[i].is_finite() && v >= cu[i] - tol * (1.0 + cu[i].abs());
                let near_lo = cl[i].is_finite() && v <= cl[i] + tol * (1.0 + cl[i].abs());
                if near_hi && y[i] >= 0.0 {
                    1
                } else if near_lo && y[i] <= 0.0 {
                    -1
                } else {
                    0
                }
            })
            .collect();
        let vars = (0..x.len())
            .map(|j| {
                let v = x[j] + d[j];
                if xl[j] == xu[j] {
                    2
                } else if xu[j].is_finite() && v >= xu[j] - tol * (1.0 + xu[j].abs()) {
                    1
                } else if xl[j].is_finite() && v <= xl[j] + tol * (1.0 + xl[j].abs()) {
                    -1
                } else {
                    0
                }
            })
            .collect();
        ActiveSet {
            changes: 0,
            pinned_rows: vec![false; c.len()],
            pinned_vars: vec![false; x.len()],
            rows,
            vars,
        }
    }
}

/// A Newton system's factors kept for another right-hand side with the
/// same matrices and active set (a second-order correction).
pub struct Kept {
    rows: Vec<i8>,
    vars: Vec<i8>,
    /// The Jacobian's columns of the free variables the factors are of.
    jf: Csc,
    kkt: NullSpaceKkt,
}

/// The Newton step on the active set: (d, lambda, positive) with lambda
/// over all rows (zero for inactive ones) and `positive` true when the
/// Hessian was found positive definite on the null space of the active
/// rows and bounds. `Err(true)` when the active set should change
/// (a multiplier of the wrong sign: the constraint leaves it; an inactive
/// linearized constraint or bound violated: it joins it), and `active` has
/// been changed so; `Err(false)` when the KKT matrix is singular or the step
/// is not finite. `kept` carries the factors from one call to the next
/// with the same `w_upper` and `jac`: a call on the active set they were
/// made for solves with them instead of factoring again.
#[allow(clippy::too_many_arguments)]
pub fn newton_step(
    w_upper: &Csc,
    g: &[f64],
    jac: &Csc,
    c: &[f64],
    (cl, cu): (&[f64], &[f64]),
    x: &[f64],
    (xl, xu): (&[f64], &[f64]),
    active: &mut ActiveSet,
    kept: &mut Option<Kept>,
) -> Result<(Vec<f64>, Vec<f64>, bool), bool> {
    let (n, m) = (g.len(), c.len());
    // variables at an active bound move exactly onto it: their columns go
    // to the right-hand side, and the system is over the free ones only
    let mut d = vec![0.0; n];
    let mut col_of = vec![usize::MAX; n];
    let mut free = Vec::with_capacity(n);
    for j in 0..n {
        match active.vars[j] {
            0 => {
                col_of[j] = free.len();
                free.push(j);
            }
            1 | 2 => d[j] = xu[j] - x[j],
            _ => d[j] = xl[j] - x[j],
        }
    }
    let nf = free.len();
    // W d_bound and J d_bound
    let mut wd = vec![0.0; n];
    w_upper.sym_upper_mul_add(&d, &mut wd);
    let mut jd = vec![0.0; m];
    jac.mul_add(&d, &mut jd);
    // active rows with at least one free column (a row on fixed variables
    // only, such as a defect on an arc where its state and control sit at
    // bounds, is dependent: it is left out)
    let mut has_free = vec![false; m];
    for &j in &free {
        for p in jac.colptr[j]..jac.colptr[j + 1] {
            has_free[jac.rowval[p]] = true;
        }
    }
    let rows: Vec<usize> = (0..m)
        .filter(|&i| active.rows[i] != 0 && has_free[i])
        .collect();
    let mut rhs: Vec<f64> = free.iter().map(|&j| -g[j] - wd[j]).collect();
    for &i in &rows {
        let target = match active.rows[i] {
            1 | 2 => cu[i],
            _ => cl[i],
        };
        rhs.push(target - c[i] - jd[i]);
    }
    let reuse = kept
        .as_ref()
        .filter(|k| k.rows == active.rows && k.vars == active.vars);
    let (sol, positive) = if let Some(k) = reuse {
        k.kkt.solve(&k.jf, &rhs).ok_or(false)?
    } else {
        let jf = jac.select_columns(&free);
        let mut h: Vec<Triplet<usize, usize, f64>> = Vec::new();
        for col in 0..n {
            if col_of[col] == usize::MAX {
                continue;
            }
            for p in w_upper.colptr[col]..w_upper.colptr[col + 1] {
                let (r, v) = (w_upper.rowval[p], w_upper.nzval[p]);
                if col_of[r] == usize::MAX {
                    continue;
                }
                h.push(Triplet::new(col_of[r], col_of[col], v));
                if r != col {
                    h.push(Triplet::new(col_of[col], col_of[r], v));
                }
            }
        }
        let (sol, positive, f) = solve_kkt(h, &jf, &rows, 1e-14, &rhs).ok_or(false)?;
        *kept = f.map(|kkt| Kept {
            rows: active.rows.clone(),
            vars: active.vars.clone(),
            jf,
            kkt,
        });
        (sol, positive)
    };
    for (k, &j) in free.iter().enumerate() {
        d[j] = sol[k];
    }
    let mut changed = false;
    let mut lambda = vec![0.0; m];
    let scale = 1.0 + norm_inf(&sol[nf..]);
    for (k, &i) in rows.iter().enumerate() {
        let y = sol[nf + k];
        if !active.pinned_rows[i] && wrong_sign(active.rows[i], y, scale) {
            active.rows[i] = 0;
            changed = true;
            active.changes += 1;
        }
        lambda[i] = y;
    }
    // bound multipliers from stationarity: z = -(g + W d + J' lambda)
    let mut r = g.to_vec();
    w_upper.sym_upper_mul_add(&d, &mut r);
    jac.tr_mul_add(&lambda, &mut r);
    for j in 0..n {
        if matches!(active.vars[j], 1 | -1)
            && !active.pinned_vars[j]
            && wrong_sign(active.vars[j], -r[j], scale)
        {
            active.vars[j] = 0;
            changed = true;
            active.changes += 1;
        }
    }
    // the inactive side must stay satisfied to first order
    let mut jd = vec![0.0; m];
    jac.mul_add(&d, &mut jd);
    for i in 0..m {
        if active.rows[i] == 0 {
            let v = c[i] + jd[i];
            let slack = 1e-9 * (1.0 + v.abs());
            if v < cl[i] - slack {
                active.rows[i] = -1;
                active.pinned_rows[i] = true;
                changed = true;
                active.changes += 1;
            } else if v > cu[i] + slack {
                active.rows[i] = 1;
                active.pinned_rows[i] = true;
                changed = true;
                active.changes += 1;
            }
        }
    }
    for j in 0..n {
        if active.vars[j] == 0 {
            let v = x[j] + d[j];
            if v < xl[j] {
                active.vars[j] = -1;
                active.pinned_vars[j] = true;
                changed = true;
                active.changes += 1;
            } else if v > xu[j] {
                active.vars[j] = 1;
                active.pinned_vars[j] = true;
                changed = true;
                active.changes += 1;
            }
        }
    }
    if changed {
        return Err(true);
    }
    Ok((d, lambda, positive))
}

/// Least-squares multipliers of the equality rows at the start:
/// `min ||g + J_E' lambda||`, from `[I J_E'; J_E 0] [w; lambda] = [-g; 0]`.
/// Without them the first QP sees no curvature from constraints that carry
/// the objective's (an integral's row, for instance), and behaves like an LP.
/// Returns zeros when the system is singular or the estimate is larger
/// than `max_abs` (it is then no better than none, as in IPOPT).
pub fn least_squares_multipliers(
    g: &[f64],
    jac: &Csc,
    (cl, cu): (&[f64], &[f64]),
    max_abs: f64,
) -> Vec<f64> {
    let (n, m) = (g.len(), cl.len());
    let rows: Vec<usize> = (0..m).filter(|&i| cl[i] == cu[i]).collect();
    let mut lambda = vec![0.0; m];
    if rows.is_empty() {
        return lambda;
    }
    let identity = (0..n).map(|j| Triplet::new(j, j, 1.0)).collect();
    let mut rhs: Vec<f64> = g.iter().map(|v| -v).collect();
    rhs.resize(n + rows.len(), 0.0);
    let Some((sol, _, _)) = solve_kkt(identity, jac, &rows, 1e-12, &rhs) else {
        return lambda;
    };
    let est = &sol[n..];
    if est.iter().all(|v| v.abs() <= max_abs) {
        for (k, &i) in rows.iter().enumerate() {
            lambda[i] = est[k];
        }
    }
    lambda
}

/// True if a multiplier has the wrong sign for its side (+1 upper, -1 lower).
fn wrong_sign(side: i8, v: f64, scale: f64) -> bool {
    match side {
        1 => v < -1e-8 * scale,
        -1 => v > 1e-8 * scale,
        _ => false,
    }
}

/// Largest KKT system given to a pivoted factorization (dense, or the
/// sparse LU).
const PIVOTED_MAX_DIM: usize = 1500;
/// Share of nonzeros above which a KKT system goes to the dense
/// factorization first: a single high-degree interval makes Newton systems
/// this dense, on which the sparse LDL' without pivoting loses its digits;
/// multi-interval systems are sparser than this.
const DENSE_SHARE: f64 = 0.05;

/// Solves `[H A'; A -eps I] [d; y] = rhs`, says whether the system's
/// reduced Hessian was found positive definite (only the null-space method
/// finds out; the others say false) and returns that method's factors for
/// further right-hand sides, where `h` holds the triplets of
/// `H` (both triangles, over the `n` unknowns) and `A` stacks the Jacobian
/// rows `rows`: by [`solve_ldl`] (sparse, no pivoting), else (up to
/// [`PIVOTED_MAX_DIM`]) by faer's sparse LU; a system with more than
/// [`DENSE_SHARE`] nonzeros goes to [`solve_dense`] (Bunch-Kaufman
/// pivoting) first, and not to the LU (which suits the sparse
/// multi-interval systems better than a dense factorization).
/// The tiny `eps` keeps the pivots away from exact zeros without changing
/// the answer measurably. None when the matrix is singular or the answer
/// not finite.
fn solve_kkt(
    mut h: Vec<Triplet<usize, usize, f64>>,
    jac: &Csc,
    rows: &[usize],
    eps: f64,
    rhs: &[f64],
) -> Option<(Vec<f64>, bool, Option<NullSpaceKkt>)> {
    let n = jac.ncols;
    let na = rows.len();
    let dim = n + na;
    // every variable at a bound and no active row: nothing to solve (QDLDL
    // indexes its first pivot unchecked, so an empty matrix would panic)
    if dim == 0 {
        return Some((Vec::new(), true, None));
    }
    let mut slot = vec![usize::MAX; jac.nrows];
    for (k, &i) in rows.iter().enumerate() {
        slot[i] = n + k;
    }
    for col in 0..n {
        for p in jac.colptr[col]..jac.colptr[col + 1] {
            let r = jac.rowval[p];
            if slot[r] != usize::MAX {
                h.push(Triplet::new(slot[r], col, jac.nzval[p]));
                h.push(Triplet::new(col, slot[r], jac.nzval[p]));
            }
        }
    }
    for k in 0..na {
        h.push(Triplet::new(n + k, n + k, -eps));
    }
    let small = dim <= PIVOTED_MAX_DIM;
    let dense = small && h.len() as f64 >= DENSE_SHARE * (dim * dim) as f64;
    if dense {
        if let Some(f) = NullSpaceKkt::new(&h, jac, rows, eps) {
            if let Some((x, positive)) = f.solve(jac, rhs) {
                return Some((x, positive, Some(f)));
            }
        }
        if let Some(x) = solve_dense(&h, dim, rhs) {
            return Some((x, false, None));
        }
    }
    if let Some(x) = solve_ldl(&h, dim, n, rhs) {
        return Some((x, false, None));
    }
    // a pivoted factorization of a large system costs seconds (the sparse
    // LU's column ordering fills them badly, the dense one is cubic), and
    // where the LDL' fails on them the system is nearly singular and its
    // Newton step is rarely accepted: such systems are skipped
    if dense || !small {
        return None;
    }
    let kkt = SparseColMat::<usize, f64>::try_new_from_triplets(dim, dim, &h).ok()?;
    let lu = kkt.sp_lu().ok()?;
    let b = faer::Mat::<f64>::from_fn(dim, 1, |i, _| rhs[i]);
    let sol = lu.solve(&b);
    let out: Vec<f64> = (0..dim).map(|i| sol[(i, 0)]).collect();
    out.iter()
        .all(|v| v.is_finite())
        .then_some((out, false, None))
}

/// The dense KKT matrix `[H A'; A -eps I]` (`h` its triplets) factored by
/// the null space of its rows, for [`NullSpaceKkt::solve`]: `d = d0 + Z w`
/// with `A d0 = r2`, `Z'HZ w = -Z'(H d0 - r1)` by Cholesky or
/// Bunch-Kaufman, and `y` from the basic columns of `H d + A'y = r1`
/// (`eps`, tiny, only enters the check). The dense work is an LU of `A'`
/// and a factorization of `n - na` unknowns (few when many constraints are
/// active) instead of one of `n + na`.
pub(super) struct NullSpaceKkt {
    ns: crate::nullspace::NullSpace,
    /// `Z`, row-major `n x k`.
    t: Vec<f64>,
    /// The triplets of `H`.
    hh: Vec<Triplet<usize, usize, f64>>,
    reduced: Reduced,
    /// Each Jacobian row's position among the active rows.
    slot: Vec<usize>,
    eps: f64,
}

/// The reduced Hessian's factor: Cholesky's where it exists, that is where
/// `Z'HZ` is positive definite.
enum Reduced {
    Llt(faer::linalg::solvers::Llt<f64>),
    Lblt(faer::linalg::solvers::Lblt<f64>),
}

impl NullSpaceKkt {
    /// The factors, or None when the rows are dependent.
    fn new(h: &[Triplet<usize, usize, f64>], jac: &Csc, rows: &[usize], eps: f64) -> Option<Self> {
        use crate::nullspace::NullSpace;
        let (n, na) = (jac.ncols, rows.len());
        let mut slot = vec![usize::MAX; jac.nrows];
        for (k, &i) in rows.iter().enumerate() {
            slot[i] = k;
        }
        let mut at = faer::Mat::<f64>::zeros(n, na);
        for col in 0..n {
            for p in jac.colptr[col]..jac.colptr[col + 1] {
                if slot[jac.rowval[p]] != usize::MAX {
                    at[(col, slot[jac.rowval[p]])] += jac.nzval[p];
                }
            }
        }
        let ns = NullSpace::new(at)?;
        let k = n - na;
        let t = ns.basis();
        // `h` holds the whole KKT matrix; its leading block is H
        let hh: Vec<_> = h
            .iter()
            .filter(|tr| tr.row < n && tr.col < n)
            .copied()
            .collect();
        let mut ht = vec![0.0; n * k];
        for tr in &hh {
            let (dst, src) = (tr.row * k, tr.col * k);
            for c in 0..k {
                ht[dst + c] += tr.val * t[src + c];
            }
        }
        let tm = faer::MatRef::from_row_major_slice(&t, n, k);
        let htm = faer::MatRef::from_row_major_slice(&ht, n, k);
        let hr = tm.transpose() * htm;
        // a Cholesky factor where one exists (then the reduced Hessian is
        // positive definite, which the caller may use as the second-order
        // check), Bunch-Kaufman otherwise
        let reduced = match hr.llt(faer::Side::Lower) {
            Ok(f) => Reduced::Llt(f),
            Err(_) => Reduced::Lblt(hr.lblt(faer::Side::Lower)),
        };
        Some(NullSpaceKkt {
            ns,
            t,
            hh,
            reduced,
            slot,
            eps,
        })
    }

    /// `[d; y]` for the right-hand side `rhs` (`jac` the rows' matrix the
    /// factors were made of), and whether `Z'HZ` is positive definite. None
    /// when the answer is not finite or its residual is above 1e-9
    /// relative to the right-hand side.
    fn solve(&self, jac: &Csc, rhs: &[f64]) -> Option<(Vec<f64>, bool)> {
        let (ns, t, slot, eps) = (&self.ns, &self.t, &self.slot, self.eps);
        let (n, na) = (jac.ncols, ns.rows());
        let k = n - na;
        let h_mul = |x: &[f64]| {
            let mut y = vec![0.0; n];
            for tr in &self.hh {
                y[tr.row] += tr.val * x[tr.col];
            }
            y
        };
        // d0 with its basic part solving A d0 = r2
        let mut d = vec![0.0; n];
        for (&j, v) in ns.basic().iter().zip(ns.solve_basic(&rhs[n..])) {
            d[j] = v;
        }
        let hd0 = h_mul(&d);
        let gr = faer::Mat::<f64>::from_fn(k, 1, |c, _| {
            -(0..n)
                .map(|j| t[j * k + c] * (hd0[j] - rhs[j]))
                .sum::<f64>()
        });
        let w = match &self.reduced {
            Reduced::Llt(f) => f.solve(&gr),
            Reduced::Lblt(f) => f.solve(&gr),
        };
        for (j, dj) in d.iter_mut().enumerate() {
            *dj += (0..k).map(|c| t[j * k + c] * w[(c, 0)]).sum::<f64>();
        }
        let hd = h_mul(&d);
        let rb: Vec<f64> = ns.basic().iter().map(|&j| rhs[j] - hd[j]).collect();
        let y = ns.solve_basic_transposed(&rb);
        // the residual of the whole system
        let mut r1: Vec<f64> = (0..n).map(|j| hd[j] - rhs[j]).collect();
        let mut r2: Vec<f64> = (0..na).map(|k| -eps * y[k] - rhs[n + k]).collect();
        for col in 0..n {
            for p in jac.colptr[col]..jac.colptr[col + 1] {
                let s = slot[jac.rowval[p]];
                if s != usize::MAX {
                    r1[col] += jac.nzval[p] * y[s];
                    r2[s] += jac.nzval[p] * d[col];
                }
            }
        }
        let rn = norm_inf(&r1).max(norm_inf(&r2));
        let mut out = d;
        out.extend(y);
        (out.iter().all(|v| v.is_finite()) && rn <= 1e-9 * (1.0 + norm_inf(rhs)))
            .then_some((out, matches!(self.reduced, Reduced::Llt(_))))
    }
}

/// The KKT system as a dense matrix: Bunch-Kaufman L B L' (faer's, with
/// pivoting, so a variable without curvature is no zero pivot) and two
/// rounds of iterative refinement. None unless the residual is below 1e-9
/// relative to the right-hand side.
fn solve_dense(h: &[Triplet<usize, usize, f64>], dim: usize, rhs: &[f64]) -> Option<Vec<f64>> {
    let mut a = faer::Mat::<f64>::zeros(dim, dim);
    for t in h {
        a[(t.row, t.col)] += t.val;
    }
    let f = a.lblt(faer::Side::Lower);
    let b = faer::Mat::<f64>::from_fn(dim, 1, |i, _| rhs[i]);
    let mut x = f.solve(&b);
    for _ in 0..2 {
        let r = &b - &a * &x;
        x += f.solve(&r);
    }
    let r = &b - &a * &x;
    let rn = (0..dim).fold(0.0f64, |m, i| m.max(r[(i, 0)].abs()));
    let bn = norm_inf(rhs);
    let out: Vec<f64> = (0..dim).map(|i| x[(i, 0)]).collect();
    // (f64::max ignores NaN: the finiteness is checked on its own)
    (out.iter().all(|v| v.is_finite()) && rn <= 1e-9 * (1.0 + bn)).then_some(out)
}

/// The symmetric KKT system by a sparse LDL' factorization (QDLDL, with
/// AMD ordering and no pivoting) of the matrix with `+-1e-7` added to the
/// diagonal, then iterative refinement against the exact matrix. When the
/// refinement does not converge (a nearly singular matrix) the regularized
/// solution is returned if it solves the regularized system accurately. A
/// symmetric ordering keeps the fill of the banded multi-interval KKT
/// systems small, where an unsymmetric LU's column ordering did not. None
/// otherwise: the caller then uses a pivoted factorization.
fn solve_ldl(
    h: &[Triplet<usize, usize, f64>],
    dim: usize,
    n: usize,
    rhs: &[f64],
) -> Option<Vec<f64>> {
    use clarabel::algebra::CscMatrix;
    use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};
    // upper triangle, duplicates summed, a diagonal entry in every column
    let mut t: Vec<(usize, usize, f64)> = h
        .iter()
        .filter(|e| e.row <= e.col)
        .map(|e| (e.col, e.row, e.val))
        .chain((0..dim).map(|j| (j, j, 0.0)))
        .collect();
    t.sort_unstable_by_key(|&(c, r, _)| (c, r));
    let mut colptr = vec![0usize; dim + 1];
    let (mut rowval, mut nzval) = (Vec::with_capacity(t.len()), Vec::with_capacity(t.len()));
    let mut last = (usize::MAX, usize::MAX);
    for &(c, r, v) in &t {
        if (c, r) == last {
            *nzval.last_mut().unwrap() += v;
        } else {
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = (c, r);
        }
    }
    for j in 0..dim {
        colptr[j + 1] += colptr[j];
    }
    // the factorized matrix: +delta on the unknowns' diagonal and -delta on
    // the multipliers', so that neither a variable without curvature nor a
    // redundant active constraint makes a zero pivot (refinement removes
    // it). Not much smaller: eliminating a variable without curvature first
    // puts entries of size 1/delta into the multipliers' block, and a
    // -delta there must survive rounding against them.
    const DELTA: f64 = 1e-7;
    let mut reg = nzval.clone();
    for j in 0..dim {
        let p = colptr[j + 1] - 1; // the diagonal is last in its column
        reg[p] += if j < n { DELTA } else { -DELTA };
    }
    // the exact matrix, for the residuals
    let k = Csc {
        nrows: dim,
        ncols: dim,
        colptr: colptr.clone(),
        rowval: rowval.clone(),
        nzval,
    };
    let kr = CscMatrix::new(dim, dim, colptr, rowval, reg);
    let settings = QDLDLSettingsBuilder::default()
        .regularize_enable(false)
        .build()
        .ok()?;
    // a zero pivot: the active set is degenerate (more active constraints
    // than unknowns, or dependent ones); the pivoted one copes better
    let mut f = QDLDLFactorisation::new(&kr, Some(settings)).ok()?;
    let mul = |x: &[f64]| {
        let mut y = vec![0.0; dim];
        k.sym_upper_mul_add(x, &mut y);
        y
    };
    let mut x = rhs.to_vec();
    f.solve(&mut x);
    // (f64::max ignores NaN, so the residual norms below cannot see it)
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    let first = x.clone();
    let bnorm = norm_inf(rhs);
    let mut last = f64::INFINITY;
    for _ in 0..20 {
        let kx = mul(&x);
        let mut r: Vec<f64> = rhs.iter().zip(&kx).map(|(b, v)| b - v).collect();
        let rn = norm_inf(&r);
        if !rn.is_finite() {
            return None;
        }
        if rn <= 1e-12 * (1.0 + bnorm) {
            return Some(x);
        }
        // diverging: the factorization without pivoting lost too many
        // digits (on the AUV's Newton systems the residual grew tenfold a
        // round, where a pivoted LU then solved them to 1e-14)
        if rn > 2.0 * last {
            break;
        }
        last = rn;
        f.solve(&mut r);
        x.iter_mut().zip(&r).for_each(|(a, b)| *a += b);
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let kx = mul(&x);
    let rn = rhs
        .iter()
        .zip(&kx)
        .fold(0.0f64, |a, (b, v)| a.max((b - v).abs()));
    if rn <= 1e-9 * (1.0 + bnorm) && x.iter().all(|v| v.is_finite()) {
        return Some(x);
    }
    // nearly singular (no curvature along a control that enters linearly,
    // dependent active constraints): the regularized (proximal) step, if
    // the factorization solved its own system accurately (no pivoting can
    // be unstable; then the pivoted one)
    let mut kx = mul(&first);
    for j in 0..dim {
        kx[j] += if j < n { DELTA } else { -DELTA } * first[j];
    }
    let rr = rhs
        .iter()
        .zip(&kx)
        .fold(0.0f64, |a, (b, v)| a.max((b - v).abs()));
    (rr <= 1e-10 * (1.0 + bnorm) && first.iter().all(|v| v.is_finite())).then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diag(v: &[f64]) -> Csc {
        let n = v.len();
        Csc {
            nrows: n,
            ncols: n,
            colptr: (0..=n).collect(),
            rowval: (0..n).collect(),
            nzval: v.to_vec(),
        }
    }

    fn no_rows(n: usize) -> Csc {
        Csc {
            nrows: 0,
            ncols: n,
            colptr: vec![0; n + 1],
            rowval: vec![],
            nzval: vec![],
        }
    }

    fn inactive(n: usize) -> ActiveSet {
        ActiveSet {
            rows: vec![],
            vars: vec![0; n],
            pinned_rows: vec![],
            pinned_vars: vec![false; n],
            changes: 0,
        }
    }

    #[test]
    fn a_crossed_bound_joins_the_active_set_and_gives_the_constrained_minimizer() {
        // min (x1 - 2)^2 + (x2 - 1)^2 with x1 <= 1, from x = 0: the free step
        // (2, 1) crosses x1 <= 1; on the bound the step is (1, 1), and the
        // bound's multiplier z1 = -(g1 + W11 d1) = -(-4 + 2) = 2 > 0
        let w = diag(&[2.0, 2.0]);
        let g = [-4.0, -2.0];
        let (x, xl, xu) = ([0.0, 0.0], [-10.0, -10.0], [1.0, 10.0]);
        let jac = no_rows(2);
        let round = |act: &mut ActiveSet| {
            newton_step(
                &w,
                &g,
                &jac,
                &[],
                (&[], &[]),
                &x,
                (&xl, &xu),
                act,
                &mut None,
            )
        };
        let mut act = inactive(2);
        assert!(matches!(round(&mut act), Err(true)));
        assert_eq!(act.vars, vec![1, 0]);
        assert!(act.pinned_vars[0] && act.changes == 1);
        let (d, _, _) = round(&mut act).expect("the second round settles");
        assert!((d[0] - 1.0).abs() < 1e-12 && (d[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_dense_system_without_curvature_is_solved_with_pivoting() {
        // H = 0: the first pivot of an LDL' without pivoting is zero.
        // [0 0 1 1; 0 0 1 -1; 1 1 0 0; 1 -1 0 0] [d; y] = [1, 2, 3, 1]
        // gives d = (2, 1) from the rows and y = (1.5, -0.5) from the columns
        let jac = Csc {
            nrows: 2,
            ncols: 2,
            colptr: vec![0, 2, 4],
            rowval: vec![0, 1, 0, 1],
            nzval: vec![1.0, 1.0, 1.0, -1.0],
        };
        let (x, _, _) = solve_kkt(Vec::new(), &jac, &[0, 1], 0.0, &[1.0, 2.0, 3.0, 1.0])
            .expect("a nonsingular system");
        for (a, b) in x.iter().zip([2.0, 1.0, 1.5, -0.5]) {
            assert!((a - b).abs() < 1e-12, "{x:?}");
        }
    }

    #[test]
    fn every_variable_at_a_bound_and_no_row_is_a_step_without_a_system() {
        // QDLDL indexes the first pivot of the matrix unchecked: an empty
        // KKT system used to panic
        let w = diag(&[1.0, 1.0]);
        let (x, xl, xu) = ([0.5, 0.0], [1.0, -1.0], [1.0, 2.0]);
        let mut act = inactive(2);
        act.vars = vec![2, -1];
        let (d, lambda, _) = newton_step(
            &w,
            &[0.0, 3.0],
            &no_rows(2),
            &[],
            (&[], &[]),
            &x,
            (&xl, &xu),
            &mut act,
            &mut None,
        )
        .expect("a step onto the bounds");
        assert_eq!(d, vec![0.5, -1.0]);
        assert!(lambda.is_empty());
    }
}
