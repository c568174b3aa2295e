//! The second-order check at a solution. A KKT point where the Hessian of
//! the Lagrangian has negative curvature on the null space of the active
//! constraints is a saddle, not a local minimum: the SQP's convexified
//! Hessian cannot see that curvature, and a symmetric guess (an AUV in an
//! open field on the straight line, heading fixed along it) converges to
//! such a point. The check finds the most negative direction of the
//! reduced Hessian `Z' H Z` (`Z` an orthonormal basis of the null space of
//! the active constraints' Jacobian on the variables off their bounds).

use super::hessian::HessianAssembly;
use crate::nlp::{element_storage, EvalError, Nlp};
use faer::linalg::solvers::ColPivQr;
use faer::{Mat, Side};

/// Most variables off their bounds for the check: it works on dense
/// matrices (a pivoted QR of the active Jacobian, an eigendecomposition of the
/// reduced Hessian), cubic in this size.
pub const MAX_FREE: usize = 800;

/// A direction of negative curvature at a KKT point.
#[derive(Clone, Debug)]
pub struct NegativeCurvature {
    /// The most negative eigenvalue of the reduced Hessian.
    pub eigenvalue: f64,
    /// The largest magnitude among its eigenvalues (the scale of the test).
    pub scale: f64,
    /// Its eigenvector in the NLP's variables (unit 2-norm, zero on the
    /// variables at their bounds, tangent to the active constraints).
    pub direction: Vec<f64>,
    /// The active constraints: (index, the bound they are held at).
    pub active: Vec<(usize, f64)>,
    free: Vec<usize>,
    /// The active Jacobian's transpose over the free variables as `A' P =
    /// Q R` (column pivoting), and its numerical rank: the least-norm
    /// corrections come from it.
    qr: Option<ColPivQr<f64>>,
    rank: usize,
}

impl NegativeCurvature {
    /// The least-norm change of the free variables that removes the
    /// active constraints' residuals `res` (one per [`Self::active`]) to
    /// first order, with the Jacobian at the checked point.
    pub fn correction(&self, res: &[f64], n: usize) -> Vec<f64> {
        let mut dx = vec![0.0; n];
        let Some(qr) = &self.qr else {
            return dx;
        };
        // A = P R' Q': R' (Q' dx) = P' (-res), solved on the leading
        // `rank` rows of the triangle, the rest of Q' dx zero
        let r = self.rank;
        let rt = qr.R();
        let (fwd, _) = qr.P().arrays();
        let mut y = Mat::<f64>::zeros(qr.Q_basis().nrows(), 1);
        for i in 0..r {
            let mut v = -res[fwd[i]];
            for k in 0..i {
                v -= rt[(k, i)] * y[(k, 0)];
            }
            y[(i, 0)] = v / rt[(i, i)];
        }
        apply_q(qr, y.as_mut());
        for (kf, &j) in self.free.iter().enumerate() {
            dx[j] = y[(kf, 0)];
        }
        dx
    }
}

/// `m <- Q m` for the orthogonal factor of `qr`.
fn apply_q(qr: &ColPivQr<f64>, m: faer::MatMut<'_, f64>) {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::householder;
    let ncols = m.ncols();
    let mut mem = MemBuffer::new(
        householder::apply_block_householder_sequence_on_the_left_in_place_scratch::<f64>(
            qr.Q_basis().nrows(),
            qr.Q_coeff().nrows(),
            ncols,
        ),
    );
    householder::apply_block_householder_sequence_on_the_left_in_place_with_conj(
        qr.Q_basis(),
        qr.Q_coeff(),
        faer::Conj::No,
        m,
        faer::Par::Seq,
        MemStack::new(&mut mem),
    );
}

/// A constraint or bound counts as active within this distance (relative).
const ACTIVE: f64 = 1e-6;
/// Diagonal entries of the pivoted QR factor of the active Jacobian below
/// this fraction of the largest are taken as zero (dependent active rows).
const RANK_TOL: f64 = 1e-9;
/// An eigenvalue below `-NEGATIVE * max(1, scale)` is negative curvature.
pub const NEGATIVE: f64 = 1e-6;

/// The negative curvature of the Lagrangian `f + lambda'c` at `x`, if any:
/// `None` when the reduced Hessian is positive semidefinite (to
/// [`NEGATIVE`]), or when the check does not apply (more than
/// [`MAX_FREE`] free variables, or none). Rows and bounds are active by
/// their distance alone (1e-6, relative): one just off its side with a
/// multiplier (an interior-point QP leaves them 1e-6 to 1e-5 away) does not
/// block a direction here, and the caller's merit test along it decides
/// (taking their multipliers as activity too found fewer escapes).
pub fn negative_curvature(
    nlp: &dyn Nlp,
    x: &[f64],
    lambda: &[f64],
) -> Result<Option<NegativeCurvature>, EvalError> {
    let (n, m) = (nlp.n(), nlp.m());
    let (xl, xu) = nlp.variable_bounds();
    let (cl, cu) = nlp.constraint_bounds();
    let near = |v: f64, b: f64| b.is_finite() && (v - b).abs() <= ACTIVE * (1.0 + b.abs());
    let free: Vec<usize> = (0..n)
        .filter(|&j| !near(x[j], xl[j]) && !near(x[j], xu[j]))
        .collect();
    let nf = free.len();
    if nf == 0 || nf > MAX_FREE {
        return Ok(None);
    }
    let mut col = vec![usize::MAX; n];
    for (k, &j) in free.iter().enumerate() {
        col[j] = k;
    }
    let mut c = vec![0.0; m];
    nlp.constraints(x, &mut c)?;
    let mut row = vec![usize::MAX; m];
    let mut active = Vec::new();
    for i in 0..m {
        let at = if cl[i] == cu[i] || near(c[i], cl[i]) {
            cl[i]
        } else if near(c[i], cu[i]) {
            cu[i]
        } else {
            continue;
        };
        row[i] = active.len();
        active.push((i, at));
    }
    let ma = active.len();
    let structure = nlp.jacobian_structure();
    let mut jv = vec![0.0; structure.len()];
    nlp.jacobian(x, &mut jv)?;
    let mut a = Mat::<f64>::zeros(ma, nf);
    for (&(i, j), &v) in structure.iter().zip(&jv) {
        if row[i] != usize::MAX && col[j] != usize::MAX {
            a[(row[i], col[j])] += v;
        }
    }
    // Z: the trailing columns of Q in A' P = Q R, an orthonormal basis of
    // the null space (a pivoted QR reveals the rank as an SVD would, at a
    // fraction of its cost); the leading ones give the least-norm
    // corrections
    let (z, qr, rank) = if ma == 0 {
        (Mat::<f64>::identity(nf, nf), None, 0)
    } else {
        let qr = a.transpose().col_piv_qr();
        let rt = qr.R();
        let size = nf.min(ma);
        let rmax = if size > 0 { rt[(0, 0)].abs() } else { 0.0 };
        let rank = (0..size)
            .take_while(|&i| rt[(i, i)].abs() > RANK_TOL * rmax.max(1.0))
            .count();
        if rank >= nf {
            return Ok(None);
        }
        let mut z = Mat::<f64>::zeros(nf, nf - rank);
        for c in 0..nf - rank {
            z[(rank + c, c)] = 1.0;
        }
        apply_q(&qr, z.as_mut());
        (z, Some(qr), rank)
    };
    let k = z.ncols();
    // H Z: H assembled as the SQP assembles it (no diagonal added), times
    // each column of Z spread over the n variables
    let mut hv = element_storage(nlp);
    nlp.hessian(x, 1.0, lambda, &mut hv)?;
    let elements = nlp.hessian_elements();
    let mut h = HessianAssembly::new(n, elements);
    h.fill(elements, &hv, 0.0);
    let mut hz = Mat::<f64>::zeros(nf, k);
    let (mut zc, mut hzc) = (vec![0.0; n], vec![0.0; n]);
    for c in 0..k {
        for (kf, &j) in free.iter().enumerate() {
            zc[j] = z[(kf, c)];
        }
        hzc.iter_mut().for_each(|v| *v = 0.0);
        h.assembler.matrix.sym_upper_mul_add(&zc, &mut hzc);
        for (kf, &j) in free.iter().enumerate() {
            hz[(kf, c)] = hzc[j];
        }
    }
    let reduced = z.transpose() * &hz;
    let sym = Mat::<f64>::from_fn(k, k, |i, j| 0.5 * (reduced[(i, j)] + reduced[(j, i)]));
    let Ok(eig) = sym.self_adjoint_eigen(Side::Lower) else {
        return Ok(None);
    };
    let vals = eig.S().column_vector();
    let (lo, hi) = (vals[0], vals[k - 1]);
    let scale = lo.abs().max(hi.abs());
    if lo.is_nan() || lo >= -NEGATIVE * scale.max(1.0) {
        return Ok(None);
    }
    let w = eig.U().col(0);
    let mut direction = vec![0.0; n];
    for (kf, &j) in free.iter().enumerate() {
        direction[j] = (0..k).map(|c| z[(kf, c)] * w[c]).sum();
    }
    Ok(Some(NegativeCurvature {
        eigenvalue: lo,
        scale,
        direction,
        active,
        free,
        qr,
        rank,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::DenseNlp;

    /// min x0^2 - x1^2 s.t. x0 + x2 = 0 on a box: the origin is a KKT
    /// point with curvature -2 along x1 (a saddle), and with x1 fixed at a
    /// bound there is none.
    fn saddle(x1_bounds: (f64, f64)) -> DenseNlp {
        DenseNlp::new(
            vec![0.0; 3],
            (vec![-1.0, x1_bounds.0, -1.0], vec![1.0, x1_bounds.1, 1.0]),
            (vec![0.0], vec![0.0]),
            Box::new(|x| x[0] * x[0] - x[1] * x[1] + x[2] * x[2]),
            Box::new(|x, g| {
                g[0] = 2.0 * x[0];
                g[1] = -2.0 * x[1];
                g[2] = 2.0 * x[2];
            }),
            Box::new(|x, c| c[0] = x[0] + x[2]),
            Box::new(|_, j| j.copy_from_slice(&[1.0, 0.0, 1.0])),
            Box::new(|_, sigma, _, h| {
                h.iter_mut().for_each(|v| *v = 0.0);
                h[0] = 2.0 * sigma;
                h[4] = -2.0 * sigma;
                h[8] = 2.0 * sigma;
            }),
        )
    }

    #[test]
    fn a_saddle_has_negative_curvature_along_its_free_direction() {
        let nlp = saddle((-1.0, 1.0));
        let nc = negative_curvature(&nlp, &[0.0, 0.0, 0.0], &[0.0])
            .unwrap()
            .expect("a saddle");
        // the reduced Hessian on the null space of x0 + x2 = 0: the span
        // of (1, 0, -1)/sqrt 2 (curvature 2) and (0, 1, 0) (curvature -2)
        assert!((nc.eigenvalue + 2.0).abs() < 1e-12, "{}", nc.eigenvalue);
        assert!((nc.direction[1].abs() - 1.0).abs() < 1e-12);
        assert!(nc.direction[0].abs() < 1e-12 && nc.direction[2].abs() < 1e-12);
    }

    /// Two independent equality rows and a third that is twice the first
    /// (the pivoting takes them in the order 2, 3, 1), with curvature -2
    /// along x1: the direction is tangent to the rows,
    /// and a correction of residuals the rows can meet meets them with
    /// the least norm (orthogonal to the rows' null space, which
    /// `(0, 1, 0, 0, 0)`, `(1, 0, 0, -1, 0)` and `(0, 0, 1, -1, 1)` span).
    #[test]
    fn dependent_rows_keep_the_tangent_space_and_least_norm_corrections() {
        let rows = [
            [1.0, 0.0, 1.0, 1.0, 0.0],
            [0.0, 0.0, 3.0, 0.0, -3.0],
            [2.0, 0.0, 2.0, 2.0, 0.0],
        ];
        let nlp = DenseNlp::new(
            vec![0.0; 5],
            (vec![-1.0; 5], vec![1.0; 5]),
            (vec![0.0; 3], vec![0.0; 3]),
            Box::new(|x| x[0] * x[0] - x[1] * x[1] + x[2] * x[2] + x[3] * x[3] + x[4] * x[4]),
            Box::new(|x, g| {
                g.copy_from_slice(&[2.0 * x[0], -2.0 * x[1], 2.0 * x[2], 2.0 * x[3], 2.0 * x[4]])
            }),
            Box::new(move |x, c| {
                for (ci, r) in c.iter_mut().zip(&rows) {
                    *ci = r.iter().zip(x).map(|(a, b)| a * b).sum();
                }
            }),
            Box::new(move |_, j| {
                for (i, r) in rows.iter().enumerate() {
                    j[i * 5..(i + 1) * 5].copy_from_slice(r);
                }
            }),
            Box::new(|_, sigma, _, h| {
                h.iter_mut().for_each(|v| *v = 0.0);
                for (k, d) in [2.0, -2.0, 2.0, 2.0, 2.0].iter().enumerate() {
                    h[k * 5 + k] = d * sigma;
                }
            }),
        );
        let nc = negative_curvature(&nlp, &[0.0; 5], &[0.0; 3])
            .unwrap()
            .expect("negative curvature along x1");
        assert!((nc.eigenvalue + 2.0).abs() < 1e-12, "{}", nc.eigenvalue);
        assert!(
            (nc.direction[1].abs() - 1.0).abs() < 1e-12,
            "{:?}",
            nc.direction
        );
        let res = [1.0, 1.5, 2.0];
        let dx = nc.correction(&res, 5);
        for (r, want) in rows.iter().zip(res) {
            let got: f64 = r.iter().zip(&dx).map(|(a, b)| a * b).sum();
            assert!(
                (got + want).abs() < 1e-12,
                "row gives {got}, wanted {}",
                -want
            );
        }
        for null in [
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0, -1.0, 1.0],
        ] {
            let along: f64 = null.iter().zip(&dx).map(|(a, b)| a * b).sum();
            assert!(
                along.abs() < 1e-12,
                "not least-norm: {along} along {null:?}"
            );
        }
    }

    #[test]
    fn no_negative_curvature_at_a_minimum_or_along_active_bounds() {
        // x1 at its lower bound 0: the only free tangent direction has curvature 2
        let nlp = saddle((0.0, 1.0));
        assert!(negative_curvature(&nlp, &[0.0, 0.0, 0.0], &[0.0])
            .unwrap()
            .is_none());
    }
}
