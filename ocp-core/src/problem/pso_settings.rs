//! The settings of a model's `seed pso { }` block (the language reference,
//! section 1.15): plain data of the problem, used by the PSO seeder.

use serde::{Deserialize, Serialize};

/// Settings of the swarm, with the defaults of the language reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PsoSettings {
    /// Free interior waypoints (default 4).
    pub waypoints: usize,
    /// Swarm size (default 40).
    pub particles: usize,
    /// Iterations (default 200).
    pub iterations: usize,
    /// Random seed: same seed, same path (default 1).
    pub rng: u64,
    /// Inertia, decreasing linearly from `inertia_start` to `inertia_end` (0.9, 0.4).
    pub inertia_start: f64,
    /// The inertia at the last iteration.
    pub inertia_end: f64,
    /// Cognitive and social coefficients (1.5, 1.5).
    pub c1: f64,
    /// The social coefficient.
    pub c2: f64,
    /// Weight of the path-constraint violation in the fitness (default 1000
    /// per unit of violation, times the path length scale).
    pub penalty: f64,
    /// Nominal speed along the path: the time guess is length / speed.
    pub speed: Option<f64>,
    /// Samples along the path for the fitness (default 64).
    pub samples: usize,
    /// Independent swarms; the best path of all is taken, and with several
    /// candidates the other swarms' bests are candidates too (default 8).
    pub swarms: usize,
    /// A swarm stops after this many iterations without improvement (default 30)...
    pub stall: usize,
    /// ...by more than this fraction of its best fitness (default 1e-3:
    /// the SQP refines the path, the seed only has to find its corridor,
    /// and a looser fraction lets swarms stop in worse corridors).
    pub stall_tol: f64,
    /// Seeds to solve from, side by side, keeping the best answer: the best
    /// path, the straight-line guess, the path with its heading held, the
    /// clamped cubic, then the best paths of further corridors and of the
    /// other swarms (default 12; 1 is the best path alone).
    #[serde(default = "default_candidates")]
    pub candidates: usize,
    /// Threads the swarms run on (`None`: one per core, at most one per
    /// swarm). Each swarm's path depends only on its seed, so the result
    /// is the same on any number.
    #[serde(default)]
    pub threads: Option<usize>,
    /// Wall-clock seconds after which every swarm stops with its best path
    /// so far (`None`: no limit). Only a limit that is reached makes the
    /// seed depend on the machine's speed.
    #[serde(default)]
    pub time_limit: Option<f64>,
}

impl Default for PsoSettings {
    fn default() -> Self {
        PsoSettings {
            waypoints: 4,
            particles: 40,
            iterations: 200,
            rng: 1,
            inertia_start: 0.9,
            inertia_end: 0.4,
            c1: 1.5,
            c2: 1.5,
            penalty: 1000.0,
            speed: None,
            samples: 64,
            swarms: 8,
            stall: 30,
            stall_tol: 1e-3,
            time_limit: None,
            candidates: DEFAULT_CANDIDATES,
            threads: None,
        }
    }
}

fn default_candidates() -> usize {
    DEFAULT_CANDIDATES
}

/// Seeds solved side by side by default: the four fixed starts, the further
/// corridors and the other swarms' best paths. Inside one corridor the
/// answers still differ by how the vehicle turns, so the swarms' paths
/// find better answers where more corridors alone do not (the figures are
/// in docs/benchmarks.md).
pub const DEFAULT_CANDIDATES: usize = 12;
