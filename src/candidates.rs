//! Several seeds solved side by side, the best answer kept: the PSO
//! seed's candidate corridors. A local solver keeps the corridor it starts
//! in, so the corridor is chosen by solving from each and comparing the
//! answers, not by the seeds' lengths.

use crate::guess::Seed;
use crate::solver::qp_solver;
use crate::Error;
use ocp_core::observe::{Observer, Silent};
use ocp_core::problem::Sense;
use ocp_core::qp::QpStats;
use ocp_core::seed::corridor::Class;
use ocp_core::seed::pso::{block_map, class_of_trajectory, PsoSettings};
use ocp_core::settings::QpBackend;
use ocp_core::solve::{solve_refined, RefinedSolution, SolveOptions};
use ocp_core::sqp::SqpStatus;
use ocp_core::verify::verify;
use ocp_core::OcpModel;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

/// Objectives closer than this (relative) are one optimum reached twice.
pub(crate) const TIE: f64 = 1e-6;

/// An answer's rank, lowest best: failed, not verified, then the objective
/// to minimize (the user's negated for a maximum, infinite when not finite).
pub(crate) fn rank_of(
    model: &dyn OcpModel,
    status: SqpStatus,
    verified: Option<bool>,
    objective: f64,
) -> (bool, bool, f64) {
    let sign = match model.info().sense {
        Sense::Minimize => 1.0,
        Sense::Maximize => -1.0,
    };
    let obj = if objective.is_finite() {
        sign * objective
    } else {
        f64::INFINITY
    };
    (!status.is_success(), verified != Some(true), obj)
}

/// Whether rank `a` (failed, not verified, objective to minimize) is above
/// rank `b`: success first, then verified, then an objective lower by more
/// than `tie` relative.
pub(crate) fn rank_better(a: (bool, bool, f64), b: (bool, bool, f64), tie: f64) -> bool {
    match (a.0, a.1).cmp(&(b.0, b.1)) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Greater => false,
        std::cmp::Ordering::Equal => a.2 < b.2 - tie * b.2.abs().max(1.0),
    }
}

/// When this many first candidates all end `LocallyInfeasible`, the later
/// ones are not solved: two starts in different corridors that each end
/// at a stationary point of the violation say the constraints cannot be
/// met, and a verdict should not cost every candidate's solve.
pub const INFEASIBLE_AGREE: usize = 2;

/// How one candidate's solve ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Its seed: `pso`, `linear`, `pso, heading held`, `spline` or `pso
    /// corridor N`.
    pub seed: String,
    /// The corridor of its answer: the winding number of its path around
    /// each blocked region the seeder found (see [`ocp_core::seed::corridor`]).
    pub class: Class,
    /// Why its SQP stopped.
    pub status: SqpStatus,
    /// The objective it reached, with the user's sign.
    pub objective: f64,
    /// SQP iterations.
    pub iterations: usize,
    /// Its solve's seconds (on its own thread).
    pub seconds: f64,
    /// Whether its answer held between the nodes (`None` when not checked).
    pub verified: Option<bool>,
}

/// What the candidates' solves gave: the winner's run, every candidate's
/// summary and the QP counts of them all.
pub(crate) struct Contest {
    pub winner: usize,
    pub run: RefinedSolution,
    pub candidates: Vec<Candidate>,
    pub qp_stats: QpStats,
    /// Candidates left unsolved after the first [`INFEASIBLE_AGREE`] ended
    /// `LocallyInfeasible`.
    pub skipped: usize,
}

/// How the candidates are solved and judged.
pub(crate) struct Contestants {
    pub backend: QpBackend,
    /// The ODE tolerance to verify each answer with (`None`: not verified).
    pub check: Option<f64>,
    /// Threads (`None`: one per core).
    pub threads: Option<usize>,
}

/// Solves from every seed on `options`' first mesh, on up to as many
/// threads as the machine has cores, and picks the answer to keep: a
/// successful one before a failed one, a verified one before one that is
/// not, then the best objective (within 1e-6 relative: the earlier seed). Each candidate is
/// solved alone from its seed, so the choice does not depend on the
/// number of threads; nor does the rule of [`INFEASIBLE_AGREE`], which
/// counts the first candidates in order (a later one waits for their
/// outcome once one of them has ended `LocallyInfeasible`, and one solved
/// meanwhile on a third thread is dropped). Only the first seed's solve
/// (the best path) reports to `observer`.
pub(crate) fn contest(
    model: &dyn OcpModel,
    seeds: &[Seed],
    options: &SolveOptions,
    how: &Contestants,
    observer: &dyn Observer,
) -> Result<Contest, Error> {
    let (backend, check) = (how.backend, how.check);
    let first_mesh = SolveOptions {
        refine: None,
        ..options.clone()
    };
    let threads = how
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, seeds.len().max(1));
    let map = model
        .info()
        .seed
        .as_ref()
        .and_then(|spec| block_map(model, &PsoSettings::from_spec(spec)).ok());
    // each candidate is judged (verified, classed) on its own thread too
    let judge = |seed: &Seed, run: &RefinedSolution, seconds: f64| {
        let sol = &run.solution;
        let verified = check.filter(|_| sol.status.is_success()).map(|tol| {
            let mut v = verify(model, &sol.trajectory, 100);
            v.judge(tol);
            v.verified
        });
        let tr = &sol.trajectory;
        let class = map
            .as_ref()
            .and_then(|m| {
                class_of_trajectory(model, m, 400, |tau| {
                    tr.state_at(tr.t0 + tau * (tr.tf - tr.t0))
                })
            })
            .unwrap_or_default();
        Candidate {
            seed: seed.name.clone(),
            class,
            status: sol.status,
            objective: sol.objective,
            iterations: sol.iterations,
            seconds,
            verified,
        }
    };
    let next = AtomicUsize::new(0);
    type Outcome = Result<(RefinedSolution, QpStats, Candidate), Error>;
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..seeds.len()).map(|_| None).collect());
    let decided = Condvar::new();
    let infeasible = |o: &Option<Outcome>| matches!(o, Some(Ok((run, _, _))) if run.solution.status == SqpStatus::LocallyInfeasible);
    // whether candidate `i` is to be solved: later candidates wait while
    // the first ones are undecided and one of them ended infeasible
    let go_on = |i: usize| -> bool {
        if i < INFEASIBLE_AGREE {
            return true;
        }
        let Ok(mut r) = results.lock() else {
            return false;
        };
        loop {
            let first = &r[..INFEASIBLE_AGREE];
            let verdicts = first.iter().filter(|o| infeasible(o)).count();
            if verdicts == INFEASIBLE_AGREE {
                return false;
            }
            let pending = first.iter().any(Option::is_none);
            if verdicts == 0 || !pending {
                return true;
            }
            r = match decided.wait(r) {
                Ok(r) => r,
                Err(_) => return false,
            };
        }
    };
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= seeds.len() || !go_on(i) {
            break;
        }
        let started = Instant::now();
        let quiet = Silent;
        let obs: &dyn Observer = if i == 0 { observer } else { &quiet };
        // a solve that panicked must still fill its slot, or a later
        // candidate waiting on it would wait for ever
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            qp_solver(backend).and_then(|mut qp| {
                let run = solve_refined(model, &seeds[i].guess, &first_mesh, qp.as_mut(), obs)?;
                let seconds = started.elapsed().as_secs_f64();
                let summary = judge(&seeds[i], &run, seconds);
                Ok((run, qp.stats(), summary))
            })
        }))
        .unwrap_or(Err(Error::Candidates));
        if let Ok(mut r) = results.lock() {
            r[i] = Some(outcome);
        }
        decided.notify_all();
    };
    std::thread::scope(|s| {
        for _ in 1..threads {
            s.spawn(work);
        }
        work();
    });
    let mut results = results.into_inner().unwrap_or_default();
    let agreed =
        seeds.len() > INFEASIBLE_AGREE && results[..INFEASIBLE_AGREE].iter().all(infeasible);
    let skipped = if agreed {
        results.truncate(INFEASIBLE_AGREE);
        seeds.len() - INFEASIBLE_AGREE
    } else {
        0
    };
    let mut runs = Vec::with_capacity(results.len());
    for r in results {
        // a thread that died leaves its slot empty: an error, not a candidate less
        runs.push(r.ok_or(Error::Candidates)??);
    }
    let candidates: Vec<Candidate> = runs.iter().map(|(_, _, c)| c.clone()).collect();
    let rank = |c: &Candidate| rank_of(model, c.status, c.verified, c.objective);
    let best = (0..candidates.len())
        .min_by(|&a, &b| {
            let (ra, rb) = (rank(&candidates[a]), rank(&candidates[b]));
            ra.0.cmp(&rb.0)
                .then(ra.1.cmp(&rb.1))
                .then(ra.2.total_cmp(&rb.2))
        })
        .ok_or(Error::Candidates)?;
    // two seeds that reach one optimum differ at the solver's tolerance:
    // the earliest seed within TIE of the best is kept, so that noise in
    // the last digits does not pick the answer
    let rb = rank(&candidates[best]);
    let winner = (0..candidates.len())
        .find(|&i| {
            let r = rank(&candidates[i]);
            (r.0, r.1) == (rb.0, rb.1) && r.2 <= rb.2 + TIE * rb.2.abs().max(1.0)
        })
        .unwrap_or(best);
    let qp_stats = runs
        .iter()
        .fold(QpStats::default(), |acc, (_, s, _)| acc + *s);
    let run = runs.swap_remove(winner).0;
    Ok(Contest {
        winner,
        run,
        candidates,
        qp_stats,
        skipped,
    })
}
