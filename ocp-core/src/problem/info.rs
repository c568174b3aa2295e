use super::PsoSettings;
use crate::settings::Settings;
use serde::{Deserialize, Serialize};

/// Whether the model's objective is minimized or maximized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Sense {
    /// The objective is minimized.
    #[default]
    Minimize,
    /// The endpoint family returns `-objective`; reports show the user's sign.
    Maximize,
}

/// One end of the time horizon.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeEnd {
    /// The end is this time.
    Fixed(f64),
    /// The end is the static variable with this index.
    Static(usize),
}

/// The problem's time variable and its horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeInfo {
    /// Its name (`t`).
    pub name: String,
    /// Its unit, when declared.
    pub unit: Option<String>,
    /// The start of the horizon.
    pub start: TimeEnd,
    /// The end of the horizon.
    pub end: TimeEnd,
}

/// A state, control or static variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariableInfo {
    /// The name the model gives it.
    pub name: String,
    /// Its unit, when declared.
    pub unit: Option<String>,
    /// `-inf` when unbounded below.
    pub lower: f64,
    /// `+inf` when unbounded above.
    pub upper: f64,
    /// A declared scale (`scale s`): the NLP unknown is `x / s`.
    pub scale: Option<f64>,
    /// The description written after it, when there is one.
    pub description: Option<String>,
}

impl VariableInfo {
    /// A variable without unit, scale or description.
    pub fn new(name: impl Into<String>, lower: f64, upper: f64) -> Self {
        VariableInfo {
            name: name.into(),
            unit: None,
            lower,
            upper,
            scale: None,
            description: None,
        }
    }
}

/// A constraint `lower <= g <= upper` (equal bounds for an equality).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConstraintInfo {
    /// The name shown to users, e.g. `clear[2,3]` or `path#1`.
    pub name: String,
    /// `-inf` when unbounded below.
    pub lower: f64,
    /// `+inf` when unbounded above.
    pub upper: f64,
}

impl ConstraintInfo {
    /// A constraint `lower <= g <= upper`.
    pub fn new(name: impl Into<String>, lower: f64, upper: f64) -> Self {
        ConstraintInfo {
            name: name.into(),
            lower,
            upper,
        }
    }
    /// True when the bounds are equal.
    pub fn is_equality(&self) -> bool {
        self.lower == self.upper
    }
}

/// The sizes of a problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// States.
    pub nx: usize,
    /// Controls.
    pub nu: usize,
    /// Static (time-invariant) variables, such as a free final time.
    pub ns: usize,
    /// Path constraints.
    pub n_path: usize,
    /// Integral terms (their values enter the endpoint family).
    pub n_integral: usize,
    /// Boundary constraints.
    pub n_boundary: usize,
}

impl Dims {
    /// Length of the point family's input `[x, u, s, t]`.
    pub fn point_inputs(&self) -> usize {
        self.nx + self.nu + self.ns + 1
    }
    /// Length of the point family's output `[f, g, L]`.
    pub fn point_outputs(&self) -> usize {
        self.nx + self.n_path + self.n_integral
    }
    /// Length of the endpoint family's input `[x0, xf, s, q]`.
    pub fn endpoint_inputs(&self) -> usize {
        2 * self.nx + self.ns + self.n_integral
    }
    /// Length of the endpoint family's output `[J, b]`.
    pub fn endpoint_outputs(&self) -> usize {
        1 + self.n_boundary
    }
}

/// Everything about a problem that is not a function evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemInfo {
    /// The problem's name.
    pub name: String,
    /// Its description, when given.
    pub description: Option<String>,
    /// The time variable and its horizon.
    pub time: TimeInfo,
    /// The states, in the order of the point family's `x`.
    pub states: Vec<VariableInfo>,
    /// The controls, in the order of the point family's `u`.
    pub controls: Vec<VariableInfo>,
    /// The static variables (free end times, parameters to optimize).
    pub statics: Vec<VariableInfo>,
    /// The path constraints, in the order of the point family's `g`.
    pub path: Vec<ConstraintInfo>,
    /// The boundary constraints, in the order of the endpoint family's `b`.
    pub boundary: Vec<ConstraintInfo>,
    /// A readable name per integral term, e.g. `integral(u^2)`.
    pub integrals: Vec<String>,
    /// Minimized or maximized.
    pub sense: Sense,
    /// The objective as written, for summaries.
    pub objective: String,
    /// `Some(v)` for a state fixed to `v` at t0 by a simple `x = v` condition.
    pub initial_fixed: Vec<Option<f64>>,
    /// `Some(v)` for a state fixed to `v` at tf.
    pub final_fixed: Vec<Option<f64>>,
    /// The model's own recipe for a generated initial guess, if any.
    pub seed: Option<SeedSpec>,
    /// The model file's `solver { }` block, resolved to typed settings
    /// (the defaults where it is silent).
    #[serde(default)]
    pub solver: Settings,
    /// A problem written in phases: each phase on the normalized clock of
    /// `time` (empty for one phase).
    #[serde(default)]
    pub phases: Vec<PhaseInfo>,
}

/// One phase of a problem written in phases. The phases share one
/// normalized clock `tau` in [0, 1] (the problem's `time`); the phase's
/// own time is `start + tau (end - start)`, and its states and controls
/// are copies of their own in the problem's lists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseInfo {
    /// The phase's name.
    pub name: String,
    /// Its start.
    pub start: TimeEnd,
    /// Its end.
    pub end: TimeEnd,
    /// Its states: (index in the problem's states, the name the user wrote).
    pub states: Vec<(usize, String)>,
    /// Its controls, likewise.
    pub controls: Vec<(usize, String)>,
}

impl PhaseInfo {
    /// The phase's time at the normalized time `tau`, for the static
    /// variables' values `statics`.
    pub fn time_at(&self, statics: &[f64], tau: f64) -> f64 {
        let at = |e: TimeEnd| match e {
            TimeEnd::Fixed(v) => v,
            TimeEnd::Static(i) => statics.get(i).copied().unwrap_or(f64::NAN),
        };
        let (a, b) = (at(self.start), at(self.end));
        a + tau * (b - a)
    }
}

/// A `seed pso { ... }` block: the position states the swarm plans in and
/// its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedSpec {
    /// Indices of the position states the waypoints live in.
    pub plane: Vec<usize>,
    /// Index of a state set to the direction of travel.
    pub heading: Option<usize>,
    /// The swarm's settings (`speed`, `waypoints`, `particles`, ...).
    pub pso: PsoSettings,
    /// In a problem written in phases, one leg per seeded phase, in phase
    /// order (empty for one phase); `plane`, `heading` and `pso` are then
    /// the first leg's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub legs: Vec<SeedLeg>,
}

/// One phase's part of the seed in a problem written in phases: the swarm
/// plans the phase's path between its ends, which are fixed by the phase's
/// own conditions or by its neighbours' (a waypoint that ends one phase
/// starts the next).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedLeg {
    /// Index of the phase in [`ProblemInfo::phases`].
    pub phase: usize,
    /// The phase's copies of the position states.
    pub plane: Vec<usize>,
    /// The phase's copy of the heading state.
    pub heading: Option<usize>,
    /// The position at the phase's start.
    pub start: Vec<f64>,
    /// The position at the phase's end.
    pub end: Vec<f64>,
    /// The heading at the phase's start and end, where fixed.
    pub heading_ends: (Option<f64>, Option<f64>),
    /// The swarm's settings for this phase.
    pub pso: PsoSettings,
}

impl ProblemInfo {
    /// The problem's sizes.
    pub fn dims(&self) -> Dims {
        Dims {
            nx: self.states.len(),
            nu: self.controls.len(),
            ns: self.statics.len(),
            n_path: self.path.len(),
            n_integral: self.integrals.len(),
            n_boundary: self.boundary.len(),
        }
    }

    /// Index of a state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|v| v.name == name)
    }
}
