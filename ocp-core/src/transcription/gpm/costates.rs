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
    /// The costate at node `nd` from the unscaled multipliers `lam`:
    /// `-(nu / w_i + mu_k)`, without the sign of `maximize`.
    fn costate_at(&self, lam: &[f64], nd: &Node) -> Vec<f64> {
        let l = &self.layout;
        (0..l.nx)
            .map(|c| -(lam[l.defect_row(nd.k, nd.i, c)] / nd.w + lam[l.quadrature_row(nd.k, c)]))
            .collect()
    }

    /// The costate at tf, `-mu_K`, without the sign of `maximize`.
    fn final_costate(&self, lam: &[f64]) -> Vec<f64> {
        let l = &self.layout;
        (0..l.nx)
            .map(|c| -lam[l.quadrature_row(l.intervals() - 1, c)])
            .collect()
    }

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
            let lk = self.costate_at(&lam, nd);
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
        Costates {
            t,
            lambda,
            lambda_final: self.final_costate(&lam).iter().map(|v| sign * v).collect(),
            hamiltonian,
            autonomous,
        }
    }
}

/// A solution's multipliers as functions of time, to start another mesh
/// from: the costate estimates and the path multipliers per unit of
/// normalized time, at the LG points in time order.
struct MultiplierProfile {
    t: Vec<f64>,
    costate: Vec<Vec<f64>>,
    path_density: Vec<Vec<f64>>,
    costate_final: Vec<f64>,
}

impl MultiplierProfile {
    /// Linear interpolation at `t` (constant beyond the first and last
    /// points; the final costate at `tf`).
    fn at(&self, t: f64, tf: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.t.len();
        let j = self.t.partition_point(|&s| s < t);
        let lerp = |a: &[f64], b: &[f64], w: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect()
        };
        if j == 0 {
            return (self.costate[0].clone(), self.path_density[0].clone());
        }
        if j == n {
            // between the last point and tf the costate goes to its final value
            let span = tf - self.t[n - 1];
            let w = if span > 0.0 {
                ((t - self.t[n - 1]) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return (
                lerp(&self.costate[n - 1], &self.costate_final, w),
                self.path_density[n - 1].clone(),
            );
        }
        let w = (t - self.t[j - 1]) / (self.t[j] - self.t[j - 1]).max(f64::MIN_POSITIVE);
        (
            lerp(&self.costate[j - 1], &self.costate[j], w),
            lerp(&self.path_density[j - 1], &self.path_density[j], w),
        )
    }
}

impl Gpm<'_> {
    /// The profile of the multipliers `lambda_scaled` at the scaled point
    /// `x_scaled` (without the sign of `maximize`: the NLP's own).
    fn multiplier_profile(&self, x_scaled: &[f64], lambda_scaled: &[f64]) -> MultiplierProfile {
        let l = &self.layout;
        let x = self.unscale(x_scaled);
        let lam = self.multipliers_unscaled(lambda_scaled);
        let mut p = MultiplierProfile {
            t: Vec::new(),
            costate: Vec::new(),
            path_density: Vec::new(),
            costate_final: self.final_costate(&lam),
        };
        for nd in &self.nodes {
            let (a, b) = self.span(&x, nd.k);
            let wq = nd.w * (b - a);
            p.t.push(self.time_at(&x, self.frac_at(&x, nd)));
            p.costate.push(self.costate_at(&lam, nd));
            p.path_density.push(
                (0..l.n_path)
                    .map(|q| lam[l.path_row(nd.k, nd.i, q)] / wq)
                    .collect(),
            );
        }
        p
    }

    /// Multipliers for this transcription's rows (scaled, as the SQP takes
    /// them) at its scaled point `x_scaled`, from the solution
    /// `(prev_x, prev_lambda)` of the same model on the mesh of `prev`: the
    /// costates and the path multipliers per unit of time interpolated at
    /// the new nodes and mapped back through the costate mapping, the
    /// integral and boundary multipliers as they were. A refined mesh's
    /// first QP then sees the Lagrangian's curvature instead of the
    /// objective's alone.
    ///
    /// `offset` is the previous solution's time at this one's `t = 0`: a
    /// problem started where the previous path was at that time (the
    /// vehicle moved on along it) has the tail's costates, and path
    /// multipliers per unit of time, at the same points of the path.
    pub fn multipliers_from(
        &self,
        prev: &Gpm,
        (prev_x, prev_lambda): (&[f64], &[f64]),
        x_scaled: &[f64],
        offset: f64,
    ) -> Vec<f64> {
        let l = &self.layout;
        let profile = prev.multiplier_profile(prev_x, prev_lambda);
        let prev_lam = prev.multipliers_unscaled(prev_lambda);
        let x = self.unscale(x_scaled);
        let (t0, tf) = self.ends(&x);
        // the profile's densities are per unit of the previous horizon's
        // normalized time, this one's rows per unit of its own
        let (p0, pf) = prev.ends(&prev.unscale(prev_x));
        let ratio = if pf > p0 && tf > t0 {
            (tf - t0) / (pf - p0)
        } else {
            1.0
        };
        let at = |t: f64| {
            let (costate, density) = profile.at(t + offset, tf + offset);
            (
                costate,
                density.iter().map(|d| d * ratio).collect::<Vec<_>>(),
            )
        };
        let mut lam = vec![0.0; l.m];
        // mu_k = -lambda at the interval's end (lambda(tf) = -mu_K)
        let ends: Vec<Vec<f64>> = (0..l.intervals())
            .map(|k| at(self.time_at(&x, self.span(&x, k).1)).0)
            .collect();
        for (k, end) in ends.iter().enumerate() {
            for c in 0..l.nx {
                lam[l.quadrature_row(k, c)] = -end[c];
            }
        }
        for nd in &self.nodes {
            let (a, b) = self.span(&x, nd.k);
            let end = &ends[nd.k];
            let (costate, density) = at(self.time_at(&x, self.frac_at(&x, nd)));
            for c in 0..l.nx {
                lam[l.defect_row(nd.k, nd.i, c)] = -nd.w * (costate[c] - end[c]);
            }
            for q in 0..l.n_path {
                lam[l.path_row(nd.k, nd.i, q)] = density[q] * nd.w * (b - a);
            }
        }
        for j in 0..l.nq {
            lam[l.integral_row(j)] = prev_lam[prev.layout.integral_row(j)];
        }
        for bnd in 0..l.n_boundary {
            lam[l.boundary_row(bnd)] = prev_lam[prev.layout.boundary_row(bnd)];
        }
        lam.iter()
            .zip(&self.row_scale)
            .map(|(v, s)| v * self.obj_scale / s)
            .collect()
    }
}
