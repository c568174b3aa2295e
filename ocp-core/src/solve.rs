//! Transcription and SQP together: the solve of an optimal control problem
//! from an initial guess, with the result in the problem's own terms.

use crate::nlp::Nlp;
use crate::observe::{Event, MeshReport, Observer, Silent};
use crate::problem::{InitialGuess, WarmStart};
use crate::problem::{OcpModel, Sense};
use crate::qp::QpSolver;
use crate::settings::{MeshMode, Settings};
use crate::sqp::{self, SqpResult, SqpSettings, SqpStatus};
use crate::transcription::mesh::{RefineSettings, RefineStop};
use crate::transcription::switches;
use crate::transcription::{Costates, Gpm, GpmSettings, Mesh, Trajectory, TranscriptionError};
use crate::verify::{check_mesh, MeshCheck, MARGIN_TOL};
use serde::{Deserialize, Serialize};

/// What to solve with.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    /// The (first) mesh.
    pub mesh: Mesh,
    /// Settings of the transcription.
    pub gpm: GpmSettings,
    /// Settings of the SQP.
    pub sqp: SqpSettings,
    /// hp mesh refinement after the first solve (`mesh = hp`), or none.
    pub refine: Option<RefineSettings>,
}

/// A solved (or attempted) problem.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct OcpSolution {
    /// Why the SQP stopped.
    pub status: SqpStatus,
    /// The model's objective with the user's sign (`maximize` shows the
    /// maximum), without the control penalty.
    pub objective: f64,
    /// The control penalty's value at the solution (0 without
    /// `control_penalty`): the SQP minimized the objective (negated for
    /// `maximize`) plus this.
    #[serde(default)]
    pub penalty: f64,
    /// The controls measured by the proximal term on singular arcs (their
    /// part of `penalty`; see [`Gpm::set_proximal`]).
    #[serde(default)]
    pub singular: Vec<usize>,
    /// The static variables' values.
    pub statics: Vec<f64>,
    /// States and controls over time, as the transcription represents them.
    pub trajectory: Trajectory,
    /// The mesh this solution is on.
    pub mesh: Mesh,
    /// SQP iterations.
    pub iterations: usize,
    /// QP iterations over all SQP iterations.
    pub qp_iterations: usize,
    /// Largest violation of the unscaled constraints at the nodes.
    pub max_violation: f64,
    /// Where it is: the constraint's name.
    pub max_violation_at: Option<String>,
    /// Seconds the solve took.
    pub seconds: f64,
    /// Costate and Hamiltonian estimates from the multipliers.
    pub costates: Option<Costates>,
    /// The NLP's multipliers in the model's units (not scaled), one per
    /// row of the transcription on [`OcpSolution::mesh`]; empty when that
    /// mesh has free breaks. A later solve on the same mesh starts from
    /// them ([`InitialGuess::warm`]).
    #[serde(default)]
    pub multipliers: Vec<f64>,
    /// The SQP's own result (the NLP point, its multipliers and errors).
    pub sqp: SqpResult,
}

impl SolveOptions {
    /// The first mesh, transcription, SQP and refinement of `settings`:
    /// `nodes` points over [`Settings::first_mesh_intervals`] intervals.
    pub fn from_settings(settings: &Settings) -> SolveOptions {
        let k = settings.first_mesh_intervals();
        SolveOptions {
            mesh: Mesh::uniform(k, settings.nodes.div_ceil(k).max(1)),
            gpm: settings.gpm.clone(),
            sqp: settings.sqp.clone(),
            refine: (settings.mesh == MeshMode::Hp).then(|| settings.refine.clone()),
        }
    }
}

/// Solves `model` from `guess`, reporting nothing.
pub fn solve(
    model: &dyn OcpModel,
    guess: &InitialGuess,
    options: &SolveOptions,
    qp: &mut dyn QpSolver,
) -> Result<OcpSolution, TranscriptionError> {
    Ok(solve_keep(model, guess, options, qp, &Silent)?.1)
}

/// [`solve`], keeping the transcription (its scaling) for a later solve
/// on the same mesh.
fn solve_keep<'m>(
    model: &'m dyn OcpModel,
    guess: &InitialGuess,
    options: &SolveOptions,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> Result<(Gpm<'m>, OcpSolution), TranscriptionError> {
    solve_warm(model, guess, None, None, options, qp, observer)
}

/// [`solve_keep`], with the multipliers of a previous solution (on the
/// transcription it was solved on) mapped onto the new mesh as the SQP's
/// first multipliers, and with `proximal` (controls and weight) the
/// proximal term on singular arcs measured from the guess.
fn solve_warm<'m>(
    model: &'m dyn OcpModel,
    guess: &InitialGuess,
    previous: Option<(&Gpm, &OcpSolution)>,
    proximal: Option<(&[usize], f64)>,
    options: &SolveOptions,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> Result<(Gpm<'m>, OcpSolution), TranscriptionError> {
    let mut gpm = Gpm::try_new(model, options.mesh.clone(), &options.gpm)?;
    let x0 = gpm.initial_point(guess)?;
    if options.gpm.scaling {
        gpm.scale_rows_at(&x0);
    }
    if let Some((controls, eps)) = proximal {
        gpm.set_proximal(controls, eps, &x0);
    }
    // a previous mesh's multipliers mapped onto this one, else those of a
    // guess solved on this very mesh (a re-plan, a solve continued)
    let given = match previous
        .filter(|(g, s)| s.sqp.lambda.len() == g.layout.m && s.sqp.x.len() == g.layout.n)
    {
        Some((g, s)) => Some((
            gpm.multipliers_from(g, (&s.sqp.x, &s.sqp.lambda), &x0, 0.0),
            false,
        )),
        None => warm_multipliers(&gpm, guess, &x0, &options.gpm),
    }
    .filter(|(l, _)| l.iter().all(|v| v.is_finite()));
    let start = match &given {
        None => sqp::Start::Estimated,
        Some((l, false)) => sqp::Start::Near(l),
        Some((l, true)) => sqp::Start::Answer(l),
    };
    qp.set_intervals(gpm.mesh.intervals.len());
    let r = sqp::solve_from(&gpm, &x0, start, &options.sqp, qp, observer);
    let sol = solution_of(&gpm, r);
    Ok((gpm, sol))
}

/// The guess's multipliers, scaled for `gpm` at its first point `x0`:
/// as they are if they were solved on the mesh `gpm` transcribes (the
/// same intervals and points, no free breaks) over the same horizon
/// (`true`: the start is an answer), else mapped from their own mesh
/// through the costates and the path multipliers' densities in time
/// (`false`: near one).
fn warm_multipliers(
    gpm: &Gpm,
    guess: &InitialGuess,
    x0: &[f64],
    settings: &GpmSettings,
) -> Option<(Vec<f64>, bool)> {
    let w = guess.warm.as_ref()?;
    let mesh = &gpm.mesh;
    let (t0, _) = guess.times(gpm.model());
    let same = mesh.intervals.len() == w.intervals.len()
        && (mesh.intervals.iter().zip(&w.intervals)).all(|(iv, &(start, end, points))| {
            !iv.free_start
                && (iv.start - start).abs() <= 1e-12
                && (iv.end - end).abs() <= 1e-12
                && iv.points == points
        });
    if same && w.from == t0 && w.multipliers.len() == gpm.layout.m {
        return Some((gpm.multipliers_scaled(&w.multipliers), true));
    }
    if mesh.free_breaks() > 0 {
        return None;
    }
    let breaks: Vec<f64> = (w.intervals.iter().map(|iv| iv.0))
        .chain(w.intervals.last().map(|iv| iv.1))
        .collect();
    let points: Vec<usize> = w.intervals.iter().map(|iv| iv.2).collect();
    let prev = Gpm::try_new(gpm.model(), Mesh::try_new(&breaks, &points).ok()?, settings).ok()?;
    if w.multipliers.len() != prev.layout.m {
        return None;
    }
    let at_statics = InitialGuess {
        statics: w.statics.clone(),
        trajectory: guess_of_zeros(gpm.model()),
        warm: None,
    };
    let prev_x = prev.initial_point(&at_statics).ok()?;
    let prev_lambda = prev.multipliers_scaled(&w.multipliers);
    let lambda = gpm.multipliers_from(&prev, (&prev_x, &prev_lambda), x0, w.from - t0);
    Some((lambda, false))
}

/// A trajectory of zeros for `model`, where only the statics of a guess
/// matter.
fn guess_of_zeros(model: &dyn OcpModel) -> crate::problem::TrajectoryFn<'static> {
    let d = model.info().dims();
    Box::new(move |_| (vec![0.0; d.nx], vec![0.0; d.nu]))
}

/// The solution in the problem's terms from an SQP result on `gpm`. On a
/// mesh with free breaks it is read on the mesh the breaks were solved
/// to; [`OcpSolution::mesh`] keeps them free for a later solve.
pub fn solution_of(gpm: &Gpm, r: SqpResult) -> OcpSolution {
    if let Some((fixed, x)) = gpm.with_breaks_fixed(&r.x) {
        let mesh = gpm.solved_mesh(&gpm.unscale(&r.x));
        let full = r.x.clone();
        let mut sol = solution_of(&fixed, SqpResult { x, ..r });
        sol.penalty = gpm.penalty_unscaled(&gpm.unscale(&full));
        sol.singular = gpm.proximal_controls();
        sol.mesh = mesh;
        sol.sqp.x = full;
        sol.multipliers.clear();
        return sol;
    }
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
                at = Some(gpm.constraint_name_at(i, &r.x));
            }
        }
    }
    let obj = gpm.model_objective_unscaled(&x).unwrap_or(f64::NAN);
    let objective = if info.sense == Sense::Maximize {
        -obj
    } else {
        obj
    };
    OcpSolution {
        status: r.status,
        objective,
        penalty: gpm.penalty_unscaled(&x),
        singular: gpm.proximal_controls(),
        statics: (0..l.ns).map(|m| x[l.static_var(m)]).collect(),
        trajectory: Trajectory::from_nlp(gpm, &r.x),
        mesh: gpm.mesh.clone(),
        iterations: r.iterations,
        qp_iterations: r.qp_iterations,
        max_violation: worst,
        max_violation_at: at,
        seconds: r.seconds,
        costates: (r.lambda.len() == l.m).then(|| gpm.costates(&r.x, &r.lambda)),
        multipliers: if r.lambda.len() == l.m {
            gpm.multipliers_unscaled(&r.lambda)
        } else {
            Vec::new()
        },
        sqp: r,
    }
}

/// One mesh of a refinement run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeshIteration {
    /// Mesh intervals.
    pub intervals: usize,
    /// LG points in all.
    pub points: usize,
    /// How its SQP ended.
    pub status: SqpStatus,
    /// Its objective.
    pub objective: f64,
    /// Its SQP iterations.
    pub iterations: usize,
    /// Its QP iterations.
    pub qp_iterations: usize,
    /// Largest relative ODE error over the intervals.
    pub max_ode_error: f64,
    /// Smallest dense-grid margin of a path constraint or bound.
    pub min_margin: f64,
    /// Seconds its solve and checks took.
    pub seconds: f64,
    /// The SQP's tolerance on this mesh: 100 x `tol` on the meshes solved
    /// as steps of the refinement, `tol` on the one whose answer is taken.
    #[serde(default)]
    pub tol: f64,
    /// The previous entry's mesh solved again, to `tol` (not a refinement).
    #[serde(default)]
    pub again: bool,
}

/// How a refinement run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MeshOutcome {
    /// One mesh only (`mesh = none`).
    Fixed,
    /// Error and margin tolerances met.
    Converged,
    /// `max_mesh_iter` refinements made without meeting them.
    MaxMeshIterations,
    /// The time limit ran out before the tolerances were met (between two
    /// meshes, or in the SQP on a finer one: then the previous mesh's
    /// solution is the answer).
    TimeLimit,
    /// The next mesh would have more than `max_total_points` points.
    TooManyPoints,
    /// The SQP failed on a mesh; the run stopped there, with the previous
    /// mesh's solution (if any) as the answer.
    SolveFailed,
}

/// A solve with its mesh history.
#[derive(Clone, Debug)]
pub struct RefinedSolution {
    /// The answer: the last mesh's solution (or the last good one).
    pub solution: OcpSolution,
    /// Every mesh solved, in order.
    pub history: Vec<MeshIteration>,
    /// Why the refinement stopped.
    pub outcome: MeshOutcome,
}

impl RefinedSolution {
    /// Refinements made: the meshes after the first, not counting a mesh
    /// solved again to the requested tolerance.
    pub fn refinements(&self) -> usize {
        refinements(&self.history)
    }
    /// SQP iterations over every mesh.
    pub fn total_iterations(&self) -> usize {
        self.history.iter().map(|h| h.iterations).sum()
    }
    /// SQP seconds over every mesh.
    pub fn total_seconds(&self) -> f64 {
        self.history.iter().map(|h| h.seconds).sum()
    }
}

/// The guess of a solved trajectory, for the next mesh.
pub fn trajectory_guess(traj: Trajectory) -> InitialGuess<'static> {
    let (t0, span) = (traj.t0, traj.tf - traj.t0);
    InitialGuess {
        statics: traj.statics.clone(),
        trajectory: Box::new(move |frac: f64| {
            let t = t0 + span * frac;
            (traj.state_at(t), traj.control_at(t))
        }),
        warm: None,
    }
}

/// The guess of a solution, with its multipliers on its mesh (when it has
/// them): a solve on that mesh starts at the answer, one on another mesh
/// from the multipliers mapped onto it.
pub fn answer_guess(sol: &OcpSolution) -> InitialGuess<'static> {
    let warm = (!sol.multipliers.is_empty()).then(|| WarmStart {
        intervals: (sol.mesh.intervals.iter())
            .map(|iv| (iv.start, iv.end, iv.points))
            .collect(),
        multipliers: sol.multipliers.clone(),
        statics: sol.statics.clone(),
        from: sol.trajectory.t0,
    });
    InitialGuess {
        warm,
        ..trajectory_guess(sol.trajectory.clone())
    }
}

/// The largest relative ODE error of a solution whose switches are taken
/// as the controls' structure: a coarser one's nodes may show switches
/// the answer does not have.
const SWITCH_TRUST: f64 = 1e-3;

/// Solves on `options.mesh`, then, with `options.refine`, refines the mesh
/// until every interval's ODE error and dense-grid margin meet the
/// tolerances, warm-starting each mesh from the previous solution. Without
/// `refine` this is [`solve`] with a one-entry history. The SQP's and the
/// refinement's progress go to `observer`.
pub fn solve_refined(
    model: &dyn OcpModel,
    guess: &InitialGuess,
    options: &SolveOptions,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> Result<RefinedSolution, TranscriptionError> {
    let started = std::time::Instant::now();
    let mut history = Vec::new();
    let tight = options.sqp.tol;
    let Some(rs) = &options.refine else {
        let sol = solve_keep(model, guess, options, qp, observer)?.1;
        let check = check_mesh(model, &sol.trajectory, 100);
        history.push(entry(&sol, &check, tight, false));
        return Ok(RefinedSolution {
            solution: sol,
            history,
            outcome: MeshOutcome::Fixed,
        });
    };
    // Steps of the refinement are solved to 100 x `tol`, but no looser than
    // `mesh_tol`, which the estimates made on them aim at (below it a fine
    // mesh's iterations buy nothing the next mesh keeps); the answer's mesh
    // is then solved again to `tol`, and checked again if it had converged.
    let step_tol = (100.0 * tight).min(rs.tol).max(tight);
    let mut opts = options.clone();
    opts.sqp.tol = step_tol;
    // `sol` and the transcription it was solved on
    let (mut gpm, mut sol) = solve_keep(model, guess, &opts, qp, observer)?;
    // the tolerance `sol` was solved to
    let mut sol_tol = opts.sqp.tol;
    // whether `sol` is the previous entry's mesh solved again
    let mut sol_again = false;
    let mut last_good: Option<(OcpSolution, f64)> = None;
    let mut use_switches = rs.switches;
    // controls given the proximal term on singular arcs, once found
    let mut singular: Vec<usize> = Vec::new();
    // time_limit bounds the whole run, not each mesh
    let time_left = || options.sqp.time_limit - started.elapsed().as_secs_f64();
    // a solution as the answer, as what it is against `tol`
    let answer = |sol: OcpSolution, solved_to: f64| {
        if solved_to > tight {
            acceptable(sol)
        } else {
            sol
        }
    };
    loop {
        let check = check_mesh(model, &sol.trajectory, 100);
        history.push(entry(&sol, &check, sol_tol, sol_again));
        sol_again = false;
        report_mesh(
            observer,
            &history,
            &sol.mesh,
            started.elapsed().as_secs_f64(),
        );
        // a finer mesh's solve that stalled in its line search at a point
        // meeting the constraints (the AUV's ninth mesh: violation 7e-13,
        // dual infeasibility 2e-6 against tol 1e-8) is still the better
        // start for the next mesh: the refinement goes on from it, and the
        // last mesh solved stays the answer if no later one is
        let stalled = sol.status == crate::sqp::SqpStatus::LineSearchFailed
            && sol.max_violation <= opts.sqp.constr_tol
            && last_good.is_some();
        let retry = !sol.status.is_success() && !stalled && use_switches;
        if let Some((good, _)) = last_good.as_ref().filter(|_| retry) {
            if let Some(m) = freed(&opts.mesh, &sol, refinements(&history), observer) {
                use_switches = false;
                opts.mesh = m;
                let warm = trajectory_guess(good.trajectory.clone());
                (gpm, sol) = solve_keep(model, &warm, &opts, qp, observer)?;
                sol_tol = opts.sqp.tol;
                continue;
            }
        }
        if !sol.status.is_success() && !stalled {
            // the previous mesh's solution is the answer, if there is one
            let outcome = if sol.status == crate::sqp::SqpStatus::TimeLimit && last_good.is_some() {
                MeshOutcome::TimeLimit
            } else {
                MeshOutcome::SolveFailed
            };
            let (sol, t) = last_good.take().unwrap_or((sol, sol_tol));
            return Ok(done(answer(sol, t), history, outcome));
        }
        let refined = next_mesh(model, &sol, &check, rs, use_switches);
        let next = match refined {
            Ok(m) if refinements(&history) < rs.max_iter => m,
            stop => {
                let outcome = match stop {
                    Err(RefineStop::Converged) => MeshOutcome::Converged,
                    Err(RefineStop::TooManyPoints) => MeshOutcome::TooManyPoints,
                    Ok(_) => MeshOutcome::MaxMeshIterations,
                };
                if sol_tol <= tight {
                    return Ok(done(sol, history, outcome));
                }
                let again_sqp = SqpSettings {
                    tol: tight,
                    max_iter: options.sqp.max_iter.min(options.sqp.acceptable_iter.max(1)),
                    time_limit: time_left(),
                    ..opts.sqp.clone()
                };
                if again_sqp.time_limit <= 0.0 {
                    return Ok(done(answer(sol, sol_tol), history, MeshOutcome::TimeLimit));
                }
                let number = refinements(&history);
                let Some(again) =
                    solve_again(&gpm, &sol, &again_sqp, sol_tol, number, qp, observer)
                else {
                    // the first answer stands, as what it is against `tol`
                    return Ok(done(answer(sol, sol_tol), history, outcome));
                };
                if outcome == MeshOutcome::Converged {
                    // checked again: the answer to `tol` may have moved
                    sol = again;
                    sol_tol = tight;
                    sol_again = true;
                    continue;
                }
                let again_check = check_mesh(model, &again.trajectory, 100);
                let again_entry = entry(&again, &again_check, tight, true);
                // on a mesh the refinement did not finish, the answer to
                // `tol` can cross where the looser one did not (its
                // iterations exploit the gaps between the nodes); the one
                // that holds better stands
                let before = history.last().map_or(f64::NEG_INFINITY, |h| h.min_margin);
                let after = again_entry.min_margin;
                history.push(again_entry);
                if after < before.min(0.0) - MARGIN_TOL {
                    observer.observe(&Event::MeshNote(&format!(
                        "mesh {number:>2} again: the answer to tol {tight:.0e} is cut between the nodes by {:.3e}, the one to {sol_tol:.0e} by {:.3e}; that one stands",
                        -after, -before
                    )));
                    return Ok(done(answer(sol, sol_tol), history, outcome));
                }
                return Ok(done(again, history, outcome));
            }
        };
        opts.mesh = next;
        let left = time_left();
        if left <= 0.0 {
            return Ok(done(answer(sol, sol_tol), history, MeshOutcome::TimeLimit));
        }
        opts.sqp.time_limit = left;
        // a solution whose ODE error is of the order of the states themselves
        // is no better a start than the original guess
        if rs.singular && options.gpm.control_penalty == 0.0 {
            mark_singular(model, &sol, &mut singular, observer);
        }
        let proximal = (!singular.is_empty()).then(|| {
            (
                &singular[..],
                SINGULAR_WEIGHT * sol.objective.abs().max(1.0),
            )
        });
        let (next_gpm, next_sol) = if history.last().is_some_and(|h| h.max_ode_error < 1.0) {
            let warm = trajectory_guess(sol.trajectory.clone());
            solve_warm(
                model,
                &warm,
                Some((&gpm, &sol)),
                proximal,
                &opts,
                qp,
                observer,
            )?
        } else {
            solve_keep(model, guess, &opts, qp, observer)?
        };
        gpm = next_gpm;
        let previous = std::mem::replace(&mut sol, next_sol);
        let previous_tol = std::mem::replace(&mut sol_tol, opts.sqp.tol);
        if !stalled {
            last_good = Some((previous, previous_tol));
        }
    }
}

/// A mesh that holds controls at their bounds from a wrong reading of the
/// switches may have no solution: `mesh` with every control free, to be
/// solved again from the last good solution (the refinement then goes on
/// without switches), said to `observer`; `None` when `mesh` holds none.
fn freed(
    mesh: &Mesh,
    failed: &OcpSolution,
    number: usize,
    observer: &dyn Observer,
) -> Option<Mesh> {
    if !mesh.holds_controls() {
        return None;
    }
    observer.observe(&Event::MeshNote(&format!(
        "mesh {number:>2}: the solve holding the controls at their bounds ended {}; solving it again with the controls free",
        failed.status
    )));
    Some(mesh.without_holds())
}

/// Tells `observer` of the last mesh of `history`, solved on `mesh`.
fn report_mesh(observer: &dyn Observer, history: &[MeshIteration], mesh: &Mesh, seconds: f64) {
    let backed_off = mesh
        .intervals
        .iter()
        .filter(|iv| iv.backoff.iter().chain(&iv.state_backoff).any(|&b| b > 0.0))
        .count();
    if let Some(entry) = history.last() {
        observer.observe(&Event::Mesh(MeshReport {
            number: refinements(history),
            entry,
            backed_off,
            seconds,
        }));
    }
}

/// The proximal term's weight on singular arcs, relative to the
/// objective: large enough to stop the chatter, small enough not to hold
/// the finer meshes to the coarse meshes' path (the weights measured are
/// in docs/benchmarks.md).
const SINGULAR_WEIGHT: f64 = 1e-3;

/// Adds the controls of `sol` on a singular arc to `singular`, saying so
/// to `observer` for those not there yet.
fn mark_singular(
    model: &dyn OcpModel,
    sol: &OcpSolution,
    singular: &mut Vec<usize>,
    observer: &dyn Observer,
) {
    let new: Vec<usize> = (singular_controls(model, sol).into_iter())
        .filter(|c| !singular.contains(c))
        .collect();
    if new.is_empty() {
        return;
    }
    let names: Vec<&str> = (new.iter())
        .map(|&c| model.info().controls[c].name.as_str())
        .collect();
    observer.observe(&Event::MeshNote(&format!(
        "singular arcs: {} (entering linearly, inside the bounds); each finer mesh measures them from the last one's control (see docs/solver.md)",
        names.join(", ")
    )));
    singular.extend(new);
}

/// The controls of `sol` on a singular arc: each enters the dynamics, path
/// constraints and integrands affinely (no second derivative in it and a
/// control, though its coefficients may depend on the states), so the
/// Hamiltonian has no curvature in it, and it has an interior arc there.
fn singular_controls(model: &dyn OcpModel, sol: &OcpSolution) -> Vec<usize> {
    let info = model.info();
    let nx = info.states.len();
    let nu = info.controls.len();
    let pattern = model.point_hessian_pattern();
    let structure = switches::detect(&sol.trajectory, &info.controls);
    let is_control = |i: usize| (nx..nx + nu).contains(&i);
    (0..nu)
        .filter(|&c| {
            let z = nx + c;
            !(pattern.entries.iter())
                .any(|&(i, j)| (i == z && is_control(j)) || (j == z && is_control(i)))
        })
        .filter(|&c| structure.interior_arc(c))
        .collect()
}

/// The mesh after `sol`'s: with free breaks at the switches of its
/// bang-bang controls when `sol` is accurate enough to read them from
/// (`SWITCH_TRUST`) and that changes the mesh, else refined by the error
/// estimates of `check`.
fn next_mesh(
    model: &dyn OcpModel,
    sol: &OcpSolution,
    check: &MeshCheck,
    rs: &RefineSettings,
    use_switches: bool,
) -> Result<Mesh, RefineStop> {
    let trusted = check.ode_error.iter().all(|&e| e <= SWITCH_TRUST);
    if use_switches && trusted {
        let structure = switches::detect(&sol.trajectory, &model.info().controls);
        if let Some(m) = sol.mesh.with_switches(&structure, rs.min_points) {
            if m.total_points() <= rs.max_total_points {
                return Ok(m);
            }
        }
    }
    sol.mesh.refine(
        &check.ode_error,
        &check.control_error,
        &check.interval_state_margin,
        &check.interval_path_margin,
        rs,
    )
}

/// The answer's mesh solved again from its point and multipliers to the
/// requested tolerance (`settings.tol`), for as many iterations as the SQP
/// waits at the acceptable level (a fine mesh may stay at that level, and
/// then ends SolvedAcceptable, where it started); `None`, said to the
/// observer, when that solve does not succeed. It runs on the same
/// transcription: a fresh one would scale its rows at this point, and the
/// point's dual infeasibility would change.
fn solve_again(
    gpm: &Gpm,
    sol: &OcpSolution,
    settings: &SqpSettings,
    sol_tol: f64,
    number: usize,
    qp: &mut dyn QpSolver,
    observer: &dyn Observer,
) -> Option<OcpSolution> {
    qp.set_intervals(gpm.mesh.intervals.len());
    let r = sqp::solve_from(
        gpm,
        &sol.sqp.x,
        sqp::Start::Answer(&sol.sqp.lambda),
        settings,
        qp,
        observer,
    );
    let again = solution_of(gpm, r);
    if again.status.is_success() {
        return Some(again);
    }
    observer.observe(&Event::MeshNote(&format!(
        "mesh {number:>2} again: the solve to tol {:.0e} ended {} after {} iterations ({:.2} s); the answer is the one to {sol_tol:.0e}",
        settings.tol,
        again.status,
        again.iterations,
        again.seconds,
    )));
    None
}

/// A solution of a refinement step (solved to at most 100 x `tol`) as the
/// answer: `Solved` there is `SolvedAcceptable` against `tol`.
fn acceptable(mut sol: OcpSolution) -> OcpSolution {
    if sol.status == crate::sqp::SqpStatus::Solved {
        sol.status = crate::sqp::SqpStatus::SolvedAcceptable;
        sol.sqp.status = crate::sqp::SqpStatus::SolvedAcceptable;
    }
    sol
}

/// See [`RefinedSolution::refinements`].
fn refinements(history: &[MeshIteration]) -> usize {
    history
        .iter()
        .filter(|h| !h.again)
        .count()
        .saturating_sub(1)
}

fn entry(sol: &OcpSolution, check: &MeshCheck, tol: f64, again: bool) -> MeshIteration {
    MeshIteration {
        tol,
        again,
        intervals: sol.mesh.intervals.len(),
        points: sol.mesh.total_points(),
        status: sol.status,
        objective: sol.objective,
        iterations: sol.iterations,
        qp_iterations: sol.qp_iterations,
        max_ode_error: check.ode_error.iter().cloned().fold(0.0, f64::max),
        min_margin: check
            .interval_margin
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min),
        seconds: sol.seconds,
    }
}

fn done(
    solution: OcpSolution,
    history: Vec<MeshIteration>,
    outcome: MeshOutcome,
) -> RefinedSolution {
    RefinedSolution {
        solution,
        history,
        outcome,
    }
}
