//! Costate and Hamiltonian estimates from the NLP's multipliers.

use super::*;

/// Costate estimates from the NLP multipliers (the Gauss pseudospectral
/// costate mapping of Benson et al. and Garg et al., per mesh interval).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Costates {
    /// Times of the LG points.
    pub t: Vec<f64>,
    /// `lambda[i][c]`: costate of state `c` at LG point `i`, as the
    /// sensitivity `d J* / d x(t)` of the objective as written (for
    /// `maximize`, of the maximum).
    pub lambda: Vec<Vec<f64>>,
    /// Costate at `tf` (from the last quadrature row).
    pub lambda_final: Vec<f64>,
    /// The Hamiltonian `sum_q dJ/dq L_q + lambda' f` at the LG points.
    pub hamiltonian: Vec<f64>,
    /// Whether no dynamics, path or integrand function depends on `t`
    /// explicitly (then the Hamiltonian is constant along an optimum).
    pub autonomous: bool,
}

impl Costates {
    /// The mean of the Hamiltonian over the LG points (0 without any).
    pub fn hamiltonian_mean(&self) -> f64 {
        self.hamiltonian.iter().sum::<f64>() / self.hamiltonian.len().max(1) as f64
    }

    /// `(max H - min H) / max(1, |mean H|)`: about 0 for an autonomous optimum.
    pub fn hamiltonian_variation(&self) -> f64 {
        let h = &self.hamiltonian;
        if h.is_empty() {
            return 0.0;
        }
        let (lo, hi) = h
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        (hi - lo) / self.hamiltonian_mean().abs().max(1.0)
    }
}

impl Gpm<'_> {
    /// Costates and Hamiltonian at the LG points from a scaled NLP point and
    /// its constraint multipliers (`L = f + lambda'c`).
    ///
    /// With the defect multipliers `nu[k,i]` and the quadrature-row
    /// multipliers `mu[k]` of the unscaled problem, the stationarity of the
    /// Lagrangian in the LG-point states is a collocation of the costate
    /// equation with `lambda[k,i] = -(nu[k,i] / w_i + mu[k])`, and in `X_f`
    /// it gives `lambda(tf) = -mu[K]`; an integral's multiplier is
    /// `-dJ/dq`.
    pub fn costates(&self, x_scaled: &[f64], lambda_scaled: &[f64]) -> Costates {
        let l = &self.layout;
        let x = self.unscale(x_scaled);
        let lam = self.multipliers_unscaled(lambda_scaled);
        let info = self.model.info();
        let sign = if info.sense == crate::problem::Sense::Maximize {
            -1.0
        } else {
            1.0
        };
        let t_col = l.nx + l.nu + l.ns;
        let autonomous = !self
            .model
            .point_jacobian_pattern()
            .entries
            .iter()
            .any(|&(_, c)| c == t_col);
        let dj_dq: Vec<f64> = (0..l.nq).map(|j| -lam[l.integral_row(j)]).collect();
        let mut out = vec![0.0; info.dims().point_outputs()];
        let mut z = Vec::new();
        let (mut t, mut lambda, mut hamiltonian) = (vec![], vec![], vec![]);
        for nd in &self.nodes {
            let w = self.intervals[nd.k].w[nd.i - 1];
            let lk: Vec<f64> = (0..l.nx)
                .map(|c| -(lam[l.defect_row(nd.k, nd.i, c)] / w + lam[l.quadrature_row(nd.k, c)]))
                .collect();
            self.fill_z(&x, nd, &mut z);
            self.model.point(&z, &mut out);
            let h: f64 = (0..l.nx).map(|c| lk[c] * out[c]).sum::<f64>()
                + (0..l.nq)
                    .map(|j| dj_dq[j] * out[l.nx + l.n_path + j])
                    .sum::<f64>();
            t.push(*z.last().unwrap());
            lambda.push(lk.iter().map(|v| sign * v).collect());
            hamiltonian.push(sign * h);
        }
        let kl = l.intervals() - 1;
        Costates {
            t,
            lambda,
            lambda_final: (0..l.nx)
                .map(|c| -sign * lam[l.quadrature_row(kl, c)])
                .collect(),
            hamiltonian,
            autonomous,
        }
    }
}
