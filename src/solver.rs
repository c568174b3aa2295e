//! One solve from a model and a guess to a checked solution.

use crate::candidates::{contest, Candidate, Contestants};
use crate::guess::{self, Guess, PsoReport};
use crate::hops::{hop, Hop};
use crate::Error;
use ocp_core::observe::{Event, Observer, Silent};
use ocp_core::settings::{QpBackend, Settings};
use ocp_core::solve::{
    solve_refined, trajectory_guess, MeshOutcome, OcpSolution, RefinedSolution, SolveOptions,
};
use ocp_core::sqp::SqpStatus;
use ocp_core::verify::{verify, VerificationReport};
use ocp_core::OcpModel;
use std::time::Instant;

/// Solves optimal control problems with one set of [`Settings`].
///
/// ```no_run
/// let model = ocp::compile_file("models/bryson_denham.ocp")?;
/// let solution = ocp::Solver::for_model(&model).solve(&model, &ocp::Guess::Auto)?;
/// println!("J = {}", solution.objective());
/// # Ok::<(), ocp::Error>(())
/// ```
pub struct Solver<'o> {
    /// What the solve is set up with.
    pub settings: Settings,
    /// Check the answer between the nodes after the solve (default true).
    pub verify: bool,
    observer: &'o dyn Observer,
}

impl Solver<'static> {
    /// A solver with `settings`, reporting nothing.
    pub fn new(settings: Settings) -> Solver<'static> {
        Solver {
            settings,
            verify: true,
            observer: &Silent,
        }
    }

    /// A solver with the settings of the model's `solver { }` block.
    pub fn for_model(model: &dyn OcpModel) -> Solver<'static> {
        Solver::new(model.info().solver.clone())
    }
}

impl<'o> Solver<'o> {
    /// This solver reporting the SQP's iterations and the refinement's
    /// meshes to `observer`.
    pub fn with_observer<'p>(self, observer: &'p dyn Observer) -> Solver<'p> {
        Solver {
            settings: self.settings,
            verify: self.verify,
            observer,
        }
    }

    /// Makes the guess and solves from it (through the mesh refinement
    /// with `mesh = hp`), then checks the answer between the nodes. A solve
    /// that runs is `Ok` whatever its status; `Err` is for what stops it
    /// from starting.
    pub fn solve(&self, model: &dyn OcpModel, guess: &Guess) -> Result<Solution, Error> {
        self.settings.validate()?;
        let guess = guess.resolved(model);
        let started = Instant::now();
        let seeds = guess::make(
            model,
            &guess,
            self.settings.sqp.time_limit,
            self.settings.candidates,
            self.settings.threads,
        )?;
        let seed_seconds = started.elapsed().as_secs_f64();
        if let Some(p) = seeds.first().and_then(|s| s.pso.as_ref()) {
            self.observer.observe(&Event::Pso(p));
        }
        let options = SolveOptions::from_settings(&self.settings);
        let solving = Instant::now();
        let check = self.verify.then_some(self.settings.refine.tol);
        let guess_from = seeds.first().and_then(|s| s.from);
        let mut hops = Vec::new();
        let (run, qp_stats, pso, candidates, chosen, skipped) = if seeds.len() > 1 {
            let how = Contestants {
                backend: self.settings.qp,
                check,
                threads: self.settings.threads,
            };
            let c = contest(model, &seeds, &options, &how, self.observer)?;
            let pso = seeds[c.winner].pso.clone();
            let verified = c.candidates[c.winner].verified;
            let h = hop(model, c.run, verified, &options, &how, self.settings.hops)?;
            hops = h.hops;
            let (run, stats) = match options.refine {
                // the winner's corridor is refined from its first mesh
                Some(_) => {
                    let warm = trajectory_guess(h.run.solution.trajectory.clone());
                    let mut qp = self.qp()?;
                    let run = solve_refined(model, &warm, &options, qp.as_mut(), self.observer)?;
                    (run, c.qp_stats + h.qp_stats + qp.stats())
                }
                None => (h.run, c.qp_stats + h.qp_stats),
            };
            (run, stats, pso, c.candidates, Some(c.winner), c.skipped)
        } else {
            let seed = seeds.into_iter().next().ok_or(Error::Candidates)?;
            let mut qp = self.qp()?;
            let run = solve_refined(model, &seed.guess, &options, qp.as_mut(), self.observer)?;
            (run, qp.stats(), seed.pso, Vec::new(), None, 0)
        };
        let solve_seconds = solving.elapsed().as_secs_f64();
        let verification = self.verify.then(|| {
            let mut v = verify(model, &run.solution.trajectory, 100);
            v.judge(self.settings.refine.tol);
            if let Some(c) = &run.solution.costates {
                v.attach_costates_of(c, model, &run.solution.trajectory);
            }
            v
        });
        let info = model.info();
        Ok(Solution {
            statics: info
                .statics
                .iter()
                .map(|v| v.name.clone())
                .zip(run.solution.statics.iter().copied())
                .collect(),
            states: info.states.iter().map(|v| v.name.clone()).collect(),
            controls: info.controls.iter().map(|v| v.name.clone()).collect(),
            run,
            guess,
            pso,
            guess_from,
            seed_seconds,
            solve_seconds,
            verification,
            qp_stats,
            candidates,
            chosen,
            skipped_candidates: skipped,
            hops,
        })
    }

    /// A QP solver of the settings' backend.
    fn qp(&self) -> Result<Box<dyn ocp_core::qp::QpSolver>, Error> {
        qp_solver(self.settings.qp)
    }
}

/// A solve's answer with its mesh history and its checks between the nodes.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The last mesh's solution, every mesh's summary and how the
    /// refinement ended.
    pub run: RefinedSolution,
    /// The guess it started from (`Auto` resolved).
    pub guess: Guess,
    /// What the swarm found, for a PSO guess.
    pub pso: Option<PsoReport>,
    /// For a guess from a solution file whose path passes through the
    /// model's initial states after its start (a re-plan from further
    /// along it): the file's time the guess starts from.
    pub guess_from: Option<f64>,
    /// Seconds spent making the guess.
    pub seed_seconds: f64,
    /// Seconds from the guess to the answer: every candidate's solve (side
    /// by side) and the mesh refinement.
    pub solve_seconds: f64,
    /// Dense-grid margins, re-simulation, ODE error and Hamiltonian
    /// (`None` when the solver's `verify` is off).
    pub verification: Option<VerificationReport>,
    /// The QP solver's counts over every mesh's solves (factorizations,
    /// hot starts...; zeros for backends that keep none).
    pub qp_stats: ocp_core::qp::QpStats,
    /// With PSO candidates, how each corridor's solve ended (empty for one
    /// seed).
    pub candidates: Vec<Candidate>,
    /// Which of [`candidates`](Self::candidates) is the answer.
    pub chosen: Option<usize>,
    /// The rounds of mesh hops after the candidates that did better, in
    /// order (empty when none did, or without candidates).
    pub hops: Vec<Hop>,
    /// Candidates not solved because the first ones all ended
    /// `LocallyInfeasible` (see [`INFEASIBLE_AGREE`](crate::INFEASIBLE_AGREE)).
    pub skipped_candidates: usize,
    statics: Vec<(String, f64)>,
    states: Vec<String>,
    controls: Vec<String>,
}

impl Solution {
    /// Why the SQP stopped on the last mesh.
    pub fn status(&self) -> SqpStatus {
        self.run.solution.status
    }
    /// `Solved` or `SolvedAcceptable`.
    pub fn is_success(&self) -> bool {
        self.status().is_success()
    }
    /// The model's objective with the user's sign, without a control penalty.
    pub fn objective(&self) -> f64 {
        self.run.solution.objective
    }
    /// The static variables (such as a free final time) by name.
    pub fn statics(&self) -> &[(String, f64)] {
        &self.statics
    }
    /// One static variable's value.
    pub fn static_value(&self, name: &str) -> Option<f64> {
        self.statics.iter().find(|(n, _)| n == name).map(|x| x.1)
    }
    /// The time horizon `(t0, tf)`.
    pub fn horizon(&self) -> (f64, f64) {
        let tr = &self.run.solution.trajectory;
        (tr.t0, tr.tf)
    }
    /// A state's value at time `t` from the interpolating polynomials.
    pub fn state(&self, name: &str, t: f64) -> Option<f64> {
        let c = self.states.iter().position(|n| n == name)?;
        Some(self.run.solution.trajectory.state_at(t)[c])
    }
    /// A control's value at time `t` from the interpolating polynomials.
    pub fn control(&self, name: &str, t: f64) -> Option<f64> {
        let c = self.controls.iter().position(|n| n == name)?;
        Some(self.run.solution.trajectory.control_at(t)[c])
    }
    /// The last mesh's solution in the core's terms.
    pub fn last(&self) -> &OcpSolution {
        &self.run.solution
    }
    /// How the mesh refinement ended (`Fixed` without refinement).
    pub fn mesh_outcome(&self) -> MeshOutcome {
        self.run.outcome
    }
}

/// A QP solver of `backend`, or the error naming the backends compiled in.
pub(crate) fn qp_solver(backend: QpBackend) -> Result<Box<dyn ocp_core::qp::QpSolver>, Error> {
    ocp_core::qp::solver_for(backend).ok_or_else(|| Error::Backend {
        name: backend.name().into(),
        available: ocp_core::qp::backends().join(", "),
    })
}
