//! The NLP's initial point from an initial guess of the trajectory.

use super::*;

impl Gpm<'_> {
    pub(super) fn ends(&self, x: &[f64]) -> (f64, f64) {
        let v = |e: TimeEnd| match e {
            TimeEnd::Fixed(t) => t,
            TimeEnd::Static(m) => x[self.layout.static_var(m)],
        };
        (v(self.t0), v(self.tf))
    }

    /// The NLP point (scaled) of an initial guess.
    pub fn initial_point(&self, guess: &InitialGuess) -> Result<Vec<f64>, TranscriptionError> {
        let l = &self.layout;
        let mut x = vec![0.0; l.n];
        for (m, v) in guess.statics.iter().enumerate() {
            x[l.static_var(m)] = *v;
        }
        for (k, iv) in self.intervals.iter().enumerate() {
            if let Some(j) = l.break_var(k) {
                x[j] = iv.start;
            }
            let (xs, _) = (guess.trajectory)(iv.start);
            for c in 0..l.nx {
                x[l.state(k, 0, c)] = xs[c];
            }
            for i in 1..=iv.tau.len() {
                let frac = iv.start + iv.rho * (iv.tau[i - 1] + 1.0) / 2.0;
                let (xs, us) = (guess.trajectory)(frac);
                for c in 0..l.nx {
                    x[l.state(k, i, c)] = xs[c];
                }
                for c in 0..l.nu {
                    x[l.control(k, i, c)] = us[c];
                }
            }
        }
        let (xf, _) = (guess.trajectory)(1.0);
        for c in 0..l.nx {
            x[l.final_state + c] = xf[c];
        }
        // fixed ends are exact; everything clipped into the bounds
        for j in 0..l.n {
            let (lo, hi) = (
                self.xl[j] * self.var_scale[j],
                self.xu[j] * self.var_scale[j],
            );
            x[j] = x[j].max(lo).min(hi);
        }
        // integral variables consistent with the guess
        if l.nq > 0 {
            let mut c = vec![0.0; l.m];
            if self.constraints_unscaled(&x, &mut c).is_ok() {
                for j in 0..l.nq {
                    x[l.integral(j)] -= c[l.integral_row(j)];
                }
            }
        }
        if let Some(j) = x.iter().position(|v| !v.is_finite()) {
            return Err(TranscriptionError::Guess(self.variable_name(j)));
        }
        Ok(self.scale_point(&x))
    }
}
