//! Transcription and SQP together: the solve of an optimal control problem
//! from an initial guess, with the result in the problem's own terms.

use crate::nlp::Nlp;
use crate::problem::{OcpModel, Sense};
use crate::qp::QpSolver;
use crate::seed::InitialGuess;
use crate::sqp::{self, SqpResult, SqpSettings, SqpStatus};
use crate::transcription::{Gpm, GpmSettings, Mesh, Trajectory, TranscriptionError};

/// What to solve with.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    pub mesh: Mesh,
    pub gpm: GpmSettings,
    pub sqp: SqpSettings,
}

/// A solved (or attempted) problem.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct OcpSolution {
    pub status: SqpStatus,
    /// The objective with the user's sign (`maximize` shows the maximum).
    pub objective: f64,
    pub statics: Vec<f64>,
    pub trajectory: Trajectory,
    pub mesh: Mesh,
    pub iterations: usize,
    pub qp_iterations: usize,
    /// Largest violation of the unscaled constraints at the nodes.
    pub max_violation: f64,
    /// Where it is: the constraint's name.
    pub max_violation_at: Option<String>,
    pub seconds: f64,
    pub sqp: SqpResult,
}

/// Solves `model` from `guess`.
pub fn solve(
    model: &dyn OcpModel,
    guess: &InitialGuess,
    options: &SolveOptions,
    qp: &mut dyn QpSolver,
) -> Result<OcpSolution, TranscriptionError> {
    let mut gpm = Gpm::try_new(model, options.mesh.clone(), &options.gpm)?;
    let x0 = gpm.initial_point(guess)?;
    if options.gpm.scaling {
        gpm.scale_rows_at(&x0);
    }
    let r = sqp::solve(&gpm, &x0, &options.sqp, qp);
    Ok(solution_of(&gpm, r))
}

/// The solution in the problem's terms from an SQP result on `gpm`.
pub fn solution_of(gpm: &Gpm, r: SqpResult) -> OcpSolution {
    let info = gpm.model().info();
    let x = gpm.unscale(&r.x);
    let l = &gpm.layout;
    let mut c = vec![0.0; l.m];
    let (mut worst, mut at) = (0.0, None);
    if gpm.constraints_unscaled(&x, &mut c).is_ok() {
        let (cl, cu) = gpm.constraint_bounds();
        for i in 0..l.m {
            let s = gpm.row_scale[i];
            let v = ((cl[i] / s - c[i]).max(c[i] - cu[i] / s)).max(0.0);
            if v > worst {
                worst = v;
                at = Some(gpm.constraint_name(i));
            }
        }
    }
    let obj = gpm.objective_unscaled(&x).unwrap_or(f64::NAN);
    let objective = if info.sense == Sense::Maximize {
        -obj
    } else {
        obj
    };
    OcpSolution {
        status: r.status,
        objective,
        statics: (0..l.ns).map(|m| x[l.static_var(m)]).collect(),
        trajectory: Trajectory::from_nlp(gpm, &r.x),
        mesh: gpm.mesh.clone(),
        iterations: r.iterations,
        qp_iterations: r.qp_iterations,
        max_violation: worst,
        max_violation_at: at,
        seconds: r.seconds,
        sqp: r,
    }
}
