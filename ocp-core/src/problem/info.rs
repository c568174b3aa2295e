use super::PsoSettings;
use crate::settings::Settings;
use serde::{Deserialize, Serialize};

/// Whether the model's objective is minimized or maximized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Sense {
    #[default]
    Minimize,
    /// The endpoint family returns `-objective`; reports show the user's sign.
    Maximize,
}

/// One end of the time horizon.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeEnd {
    Fixed(f64),
    /// The end is the static variable with this index.
    Static(usize),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeInfo {
    pub name: String,
    pub unit: Option<String>,
    pub start: TimeEnd,
    pub end: TimeEnd,
}

/// A state, control or static variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariableInfo {
    pub name: String,
    pub unit: Option<String>,
    /// `-inf` when unbounded below.
    pub lower: f64,
    /// `+inf` when unbounded above.
    pub upper: f64,
    /// A declared scale (`scale s`): the NLP unknown is `x / s`.
    pub scale: Option<f64>,
    pub description: Option<String>,
}

impl VariableInfo {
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
    pub lower: f64,
    pub upper: f64,
}

impl ConstraintInfo {
    pub fn new(name: impl Into<String>, lower: f64, upper: f64) -> Self {
        ConstraintInfo {
            name: name.into(),
            lower,
            upper,
        }
    }
    pub fn is_equality(&self) -> bool {
        self.lower == self.upper
    }
}

/// The sizes of a problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    pub nx: usize,
    pub nu: usize,
    /// Static (time-invariant) variables, such as a free final time.
    pub ns: usize,
    pub n_path: usize,
    pub n_integral: usize,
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
    pub name: String,
    pub description: Option<String>,
    pub time: TimeInfo,
    pub states: Vec<VariableInfo>,
    pub controls: Vec<VariableInfo>,
    pub statics: Vec<VariableInfo>,
    pub path: Vec<ConstraintInfo>,
    pub boundary: Vec<ConstraintInfo>,
    /// A readable name per integral term, e.g. `integral(u^2)`.
    pub integrals: Vec<String>,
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
    pub name: String,
    pub start: TimeEnd,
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
}

impl ProblemInfo {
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
