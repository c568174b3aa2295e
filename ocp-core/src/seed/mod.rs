//! Initial guesses for the transcription.

pub mod corridor;
pub mod path;
pub mod pso;

use crate::problem::{OcpModel, VariableInfo};

pub use crate::problem::{time_span, InitialGuess, TrajectoryFn};

fn clip(v: f64, var: &VariableInfo) -> f64 {
    v.max(var.lower).min(var.upper)
}

fn midpoint_or_zero(var: &VariableInfo) -> f64 {
    if var.lower.is_finite() && var.upper.is_finite() {
        0.5 * (var.lower + var.upper)
    } else {
        clip(0.0, var)
    }
}

/// The default guess of the language reference (section 1.8), with the
/// model's own `guess { }` entries taking precedence:
///
/// * a state fixed at both ends: linear interpolation;
/// * fixed at one end: held at that value;
/// * otherwise the midpoint of finite bounds, else 0, clipped into the bounds;
/// * a control: 0 clipped into its bounds;
/// * a static variable: the midpoint of its bounds.
pub fn default_guess(model: &dyn OcpModel) -> InitialGuess<'_> {
    guess_with_profile(model, |tau| tau)
}

/// The `spline` guess: as [`default_guess`], but a state fixed at both ends
/// follows the clamped cubic `a + (b - a)(3 tau^2 - 2 tau^3)` (zero slope at
/// both ends) instead of the straight line.
pub fn spline_guess(model: &dyn OcpModel) -> InitialGuess<'_> {
    guess_with_profile(model, |tau| tau * tau * (3.0 - 2.0 * tau))
}

/// The default rules with the fraction `profile(tau)` of the way between
/// fixed ends.
fn guess_with_profile(model: &dyn OcpModel, profile: fn(f64) -> f64) -> InitialGuess<'_> {
    let info = model.info();
    let statics: Vec<f64> = model
        .static_guess()
        .iter()
        .zip(&info.statics)
        .map(|(g, v)| clip(g.unwrap_or_else(|| midpoint_or_zero(v)), v))
        .collect();
    let (t0, tf) = time_span(model, &statics);
    let s2 = statics.clone();
    let trajectory = move |tau: f64| {
        let tau = tau.clamp(0.0, 1.0);
        let g = model.guess_at(&s2, t0 + tau * (tf - t0), tau);
        let x: Vec<f64> = info
            .states
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let val = match (g.states[i], info.initial_fixed[i], info.final_fixed[i]) {
                    (Some(g), _, _) => g,
                    (None, Some(a), Some(b)) => a + profile(tau) * (b - a),
                    (None, Some(a), None) | (None, None, Some(a)) => a,
                    (None, None, None) => midpoint_or_zero(v),
                };
                clip(val, v)
            })
            .collect();
        let u: Vec<f64> = info
            .controls
            .iter()
            .enumerate()
            .map(|(i, v)| clip(g.controls[i].unwrap_or(0.0), v))
            .collect();
        (x, u)
    };
    InitialGuess {
        statics,
        trajectory: Box::new(trajectory),
        warm: None,
    }
}
