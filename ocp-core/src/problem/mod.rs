//! The continuous optimal control problem as the transcription sees it:
//! dimensions, bounds, boundary conditions and the trait [`OcpModel`].
//!
//! A model is two families of smooth functions with exact derivatives:
//!
//! * the **point** family, evaluated at every collocation node, with input
//!   `z = [x (nx), u (nu), s (ns), t]` and output
//!   `[f (nx) dynamics; g (n_path) path constraints; L (n_integral) integrands]`;
//! * the **endpoint** family, evaluated once, with input
//!   `e = [x(t0) (nx), x(tf) (nx), s (ns), q (n_integral)]`, where `q_j` is the
//!   value of the `j`-th integral, and output `[J objective; b (n_boundary)]`.
//!
//! The objective is always minimized; a model that maximizes reports
//! [`Sense::Maximize`] and returns the negated objective.

mod guess;
mod info;
mod model;
mod pattern;
mod pso_settings;

pub use guess::{time_span, InitialGuess, TrajectoryFn, WarmStart};
pub use info::{
    ConstraintInfo, Dims, PhaseInfo, ProblemInfo, SeedLeg, SeedSpec, Sense, TimeEnd, TimeInfo,
    VariableInfo,
};
pub use model::{GuessValues, OcpModel};
pub use pattern::SparsityPattern;
pub use pso_settings::PsoSettings;
