//! The QP's Hessian: the NLP's Hessian elements, each made positive
//! definite (eigenvalues clipped, nalgebra's symmetric eigen-solver) or
//! replaced by a damped BFGS approximation, then assembled into the upper
//! triangle of a sparse matrix.

use crate::nlp::HessianElement;
use crate::sparse::Assembler;
use nalgebra::{DMatrix, SymmetricEigen};

/// Makes a dense symmetric `k x k` matrix (row-major) positive definite:
/// each eigenvalue below `rel * max(1, |largest|)` is clipped to that
/// floor, rather than replaced by its absolute value, which adds curvature
/// the problem does not have and slows the global phase. Returns
/// how many eigenvalues were changed.
pub fn convexify(h: &mut [f64], k: usize, rel: f64) -> usize {
    if k == 0 {
        return 0;
    }
    let m = DMatrix::from_row_slice(k, k, h);
    let m = (&m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(m);
    let big = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let floor = rel * big.max(1.0);
    let mut raised = 0;
    let mut vals = eig.eigenvalues.clone();
    for v in vals.iter_mut() {
        if *v < floor {
            *v = floor;
            raised += 1;
        }
    }
    let q = &eig.eigenvectors;
    let r = q * DMatrix::from_diagonal(&vals) * q.transpose();
    for a in 0..k {
        for b in 0..k {
            h[a * k + b] = r[(a, b)];
        }
    }
    raised
}

/// Damped BFGS (Powell) update of a dense `k x k` approximation with step `s`
/// and gradient difference `y`.
pub fn bfgs_update(b: &mut [f64], k: usize, s: &[f64], y: &[f64]) {
    let bs: Vec<f64> = (0..k)
        .map(|i| (0..k).map(|j| b[i * k + j] * s[j]).sum())
        .collect();
    let sbs: f64 = s.iter().zip(&bs).map(|(a, c)| a * c).sum();
    let sy: f64 = s.iter().zip(y).map(|(a, c)| a * c).sum();
    if sbs <= 1e-16 {
        return;
    }
    let theta = if sy >= 0.2 * sbs {
        1.0
    } else {
        0.8 * sbs / (sbs - sy)
    };
    let r: Vec<f64> = (0..k)
        .map(|i| theta * y[i] + (1.0 - theta) * bs[i])
        .collect();
    let sr: f64 = s.iter().zip(&r).map(|(a, c)| a * c).sum();
    if sr <= 1e-16 {
        return;
    }
    for i in 0..k {
        for j in 0..k {
            b[i * k + j] += -bs[i] * bs[j] / sbs + r[i] * r[j] / sr;
        }
    }
}

/// Assembles element values into the upper triangle of the QP's `P`.
pub struct HessianAssembly {
    pub assembler: Assembler,
    buf: Vec<f64>,
    n: usize,
}

impl HessianAssembly {
    pub fn new(n: usize, elements: &[HessianElement]) -> HessianAssembly {
        let mut entries = Vec::new();
        for el in elements {
            for &a in &el.indices {
                for &b in &el.indices {
                    if a <= b {
                        entries.push((a, b));
                    }
                }
            }
        }
        // a diagonal entry for every variable (regularization)
        entries.extend((0..n).map(|j| (j, j)));
        HessianAssembly {
            assembler: Assembler::new(n, n, &entries),
            buf: Vec::with_capacity(entries.len()),
            n,
        }
    }

    /// Fills `P` from element values plus `diag` on the diagonal.
    pub fn fill(&mut self, elements: &[HessianElement], values: &[Vec<f64>], diag: f64) {
        self.buf.clear();
        for (el, v) in elements.iter().zip(values) {
            let k = el.indices.len();
            for (ia, &a) in el.indices.iter().enumerate() {
                for (ib, &b) in el.indices.iter().enumerate() {
                    if a <= b {
                        self.buf.push(if a == b {
                            v[ia * k + ib]
                        } else {
                            0.5 * (v[ia * k + ib] + v[ib * k + ia])
                        });
                    }
                }
            }
        }
        self.buf.extend(std::iter::repeat_n(diag, self.n));
        self.assembler.fill(&self.buf);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convexify_clips_negative_curvature_and_keeps_positive_parts() {
        let mut h = vec![2.0, 0.0, 0.0, -3.0];
        let raised = convexify(&mut h, 2, 1e-8);
        assert_eq!(raised, 1);
        assert!((h[0] - 2.0).abs() < 1e-12);
        assert!(
            (h[3] - 3e-8).abs() < 1e-15,
            "clipped to 1e-8 * max |eigenvalue|"
        );
        let mut z = vec![0.0; 4];
        convexify(&mut z, 2, 1e-8);
        assert!(z[0] > 0.0 && z[0] < 1e-6, "a zero matrix gets the floor");
    }

    #[test]
    fn bfgs_satisfies_the_secant_condition() {
        let mut b = vec![1.0, 0.0, 0.0, 1.0];
        let s = [1.0, 2.0];
        let y = [3.0, 1.0];
        bfgs_update(&mut b, 2, &s, &y);
        let bs = [b[0] * s[0] + b[1] * s[1], b[2] * s[0] + b[3] * s[1]];
        assert!((bs[0] - y[0]).abs() < 1e-12 && (bs[1] - y[1]).abs() < 1e-12);
    }
}
