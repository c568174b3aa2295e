//! An initial guess of a problem's trajectory: what the seeders make and
//! the transcription starts from.

use super::{OcpModel, TimeEnd};

/// A state-and-control trajectory as a function of normalized time in [0, 1].
pub type TrajectoryFn<'a> = Box<dyn Fn(f64) -> (Vec<f64>, Vec<f64>) + Send + Sync + 'a>;

/// An initial guess: static variables and the states and controls as
/// functions of normalized time `tau01` in [0, 1], and the multipliers of
/// a previous solve when there are any.
pub struct InitialGuess<'a> {
    /// The static variables' values.
    pub statics: Vec<f64>,
    /// States and controls as functions of normalized time.
    pub trajectory: TrajectoryFn<'a>,
    /// Multipliers a solve on the same mesh starts from instead of its
    /// least-squares estimate.
    pub warm: Option<WarmStart>,
}

/// The multipliers of a previous solve, for re-solving a changed problem
/// from its answer.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// The mesh they were solved on: each interval's start and end (as
    /// fractions of the horizon) and its LG points.
    pub intervals: Vec<(f64, f64, usize)>,
    /// One per row of that mesh's transcription, in the model's units
    /// ([`crate::solve::OcpSolution::multipliers`]).
    pub multipliers: Vec<f64>,
    /// The static variables of that solve.
    pub statics: Vec<f64>,
    /// The time of that solve at which the guess's horizon starts: its
    /// own start for a re-solve of its horizon, later for a re-plan from
    /// further along its path.
    pub from: f64,
}

impl InitialGuess<'_> {
    /// Start and end time under this guess.
    pub fn times(&self, model: &dyn OcpModel) -> (f64, f64) {
        time_span(model, &self.statics)
    }
}

/// `(t0, tf)` for given static values.
pub fn time_span(model: &dyn OcpModel, statics: &[f64]) -> (f64, f64) {
    let info = model.info();
    let end = |e: TimeEnd| match e {
        TimeEnd::Fixed(v) => v,
        TimeEnd::Static(i) => statics[i],
    };
    (end(info.time.start), end(info.time.end))
}
