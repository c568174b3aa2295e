//! Completing a path guess into a trajectory the dynamics can fly.
//!
//! A seeder such as PSO fixes only a few states (the position in the plane
//! and the heading); the others (velocities) and the controls sit at their
//! default guesses, which breaks the dynamics everywhere. Before the real
//! solve, [`Tracking`] solves a small tracking problem on the same
//! transcription: the dynamics, bounds and boundary conditions as in the
//! model, the path constraints dropped, the static variables (tf) fixed at
//! the guess, and the objective
//!
//! ```text
//! 1/2 sum (x_j - xhat_j)^2 over the tracked node values
//!   + 1/2 reg sum (x_j - x0_j)^2 over all the others
//! ```
//!
//! in scaled variables. Its answer follows the seed's path as closely as the
//! dynamics allow and is a consistent start for the SQP.

use crate::nlp::{EvalError, HessianElement, Nlp};

/// The tracking NLP around an inner NLP (a transcription).
pub struct Tracking<'a> {
    inner: &'a dyn Nlp,
    /// Per variable: the target value and the weight.
    target: Vec<f64>,
    weight: Vec<f64>,
    xl: Vec<f64>,
    xu: Vec<f64>,
    cl: Vec<f64>,
    cu: Vec<f64>,
    elements: Vec<HessianElement>,
}

impl<'a> Tracking<'a> {
    /// `x0` is the (scaled) guess; `tracked` the variables that follow it
    /// with weight 1; `fixed` the variables held at it; `free_rows` the
    /// constraints dropped (their bounds become infinite); `reg` the weight
    /// of every other variable.
    pub fn new(
        inner: &'a dyn Nlp,
        x0: &[f64],
        tracked: &[usize],
        fixed: &[usize],
        free_rows: &[usize],
        reg: f64,
    ) -> Tracking<'a> {
        let n = inner.n();
        let mut weight = vec![reg; n];
        for &j in tracked {
            weight[j] = 1.0;
        }
        let (xl, xu) = inner.variable_bounds();
        let (mut xl, mut xu) = (xl.to_vec(), xu.to_vec());
        for &j in fixed {
            let v = x0[j].max(xl[j]).min(xu[j]);
            xl[j] = v;
            xu[j] = v;
        }
        let (cl, cu) = inner.constraint_bounds();
        let (mut cl, mut cu) = (cl.to_vec(), cu.to_vec());
        for &i in free_rows {
            cl[i] = f64::NEG_INFINITY;
            cu[i] = f64::INFINITY;
        }
        let mut elements = inner.hessian_elements().to_vec();
        elements.extend((0..n).map(|j| HessianElement { indices: vec![j] }));
        Tracking {
            inner,
            target: x0.to_vec(),
            weight,
            xl,
            xu,
            cl,
            cu,
            elements,
        }
    }
}

impl Nlp for Tracking<'_> {
    fn n(&self) -> usize {
        self.inner.n()
    }
    fn m(&self) -> usize {
        self.inner.m()
    }
    fn variable_bounds(&self) -> (&[f64], &[f64]) {
        (&self.xl, &self.xu)
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.cl, &self.cu)
    }
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(0.5
            * x.iter()
                .zip(&self.target)
                .zip(&self.weight)
                .map(|((x, t), w)| w * (x - t) * (x - t))
                .sum::<f64>())
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        for j in 0..x.len() {
            g[j] = self.weight[j] * (x[j] - self.target[j]);
        }
        Ok(())
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        self.inner.constraints(x, c)
    }
    fn jacobian_structure(&self) -> &[(usize, usize)] {
        self.inner.jacobian_structure()
    }
    fn jacobian(&self, x: &[f64], values: &mut [f64]) -> Result<(), EvalError> {
        self.inner.jacobian(x, values)
    }
    fn hessian_elements(&self) -> &[HessianElement] {
        &self.elements
    }
    fn hessian(
        &self,
        x: &[f64],
        _sigma: f64,
        lambda: &[f64],
        values: &mut [Vec<f64>],
    ) -> Result<(), EvalError> {
        let k = self.inner.hessian_elements().len();
        // the inner objective does not count: only its constraints' curvature
        self.inner.hessian(x, 0.0, lambda, &mut values[..k])?;
        for (j, v) in values[k..].iter_mut().enumerate() {
            v[0] = self.weight[j];
        }
        Ok(())
    }
    fn constraint_name(&self, i: usize) -> String {
        self.inner.constraint_name(i)
    }
    fn variable_name(&self, j: usize) -> String {
        self.inner.variable_name(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::DenseNlp;

    #[test]
    fn tracking_gradient_and_hessian_match_finite_differences() {
        // inner: one equality x0 + x1^2 = 1 on two variables
        let inner = DenseNlp::new(
            vec![0.5, 0.2],
            (vec![-10.0; 2], vec![10.0; 2]),
            (vec![1.0], vec![1.0]),
            Box::new(|x: &[f64]| x[0] * 3.0),
            Box::new(|_: &[f64], g: &mut [f64]| {
                g[0] = 3.0;
                g[1] = 0.0;
            }),
            Box::new(|x: &[f64], c: &mut [f64]| c[0] = x[0] + x[1] * x[1]),
            Box::new(|x: &[f64], j: &mut [f64]| {
                j[0] = 1.0;
                j[1] = 2.0 * x[1];
            }),
            Box::new(|_: &[f64], _s: f64, l: &[f64], h: &mut [f64]| {
                h.iter_mut().for_each(|v| *v = 0.0);
                h[3] = 2.0 * l[0];
            }),
        );
        let t = Tracking::new(&inner, &[0.5, 0.2], &[1], &[], &[], 1e-2);
        let x = [0.3, -0.4];
        let mut g = [0.0; 2];
        t.gradient(&x, &mut g).unwrap();
        let h = 1e-6;
        for j in 0..2 {
            let mut xp = x;
            xp[j] += h;
            let mut xm = x;
            xm[j] -= h;
            let fd = (t.objective(&xp).unwrap() - t.objective(&xm).unwrap()) / (2.0 * h);
            assert!((fd - g[j]).abs() < 1e-8, "gradient {j}: {fd} vs {}", g[j]);
        }
        // the Lagrangian's Hessian: weights on the diagonal plus 2 lambda on x1
        let mut vals = crate::nlp::element_storage(&t);
        t.hessian(&x, 1.0, &[0.5], &mut vals).unwrap();
        let dense = crate::nlp::dense_hessian(&t, &vals);
        assert!((dense[0][0] - 1e-2).abs() < 1e-12);
        assert!((dense[1][1] - (1.0 + 2.0 * 0.5)).abs() < 1e-12);
        assert!(dense[0][1].abs() < 1e-12);
    }
}
