//! Mesh hops: the best candidate's answer solved on neighbouring meshes
//! and back. One mesh's NLP has many local optima in one corridor (which
//! nodes touch an obstacle, how a control on a singular arc alternates
//! from node to node), and the SQP stops at the nearest. The optimum of a
//! mesh with a few points more or fewer lies elsewhere; solved back on the
//! first mesh from there, the SQP often ends at a lower optimum of it.
//! Rounds of hops go on while one of them does better.

use crate::candidates::{rank_better, rank_of, Contestants, TIE};
use crate::solver::qp_solver;
use crate::Error;
use ocp_core::observe::Silent;
use ocp_core::qp::QpStats;
use ocp_core::solve::{answer_guess, solve_refined, OcpSolution, RefinedSolution, SolveOptions};
use ocp_core::transcription::Mesh;
use ocp_core::verify::verify;
use ocp_core::OcpModel;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The neighbouring meshes' points per interval, as shares of the first
/// mesh's: near enough that the SQP from the answer stays in its corridor,
/// far enough that the nodes fall elsewhere along the path.
const SHARES: [f64; 4] = [0.8, 0.9, 1.1, 1.2];

/// A round of hops that did better.
#[derive(Clone, Debug, PartialEq)]
pub struct Hop {
    /// The objective before it, with the user's sign.
    pub from: f64,
    /// The objective after it.
    pub to: f64,
    /// LG points of the neighbouring mesh it went through.
    pub via: usize,
}

/// The answer after the hops, the hops that did better, and the QP counts
/// of every hop's solves.
pub(crate) struct Hopped {
    pub run: RefinedSolution,
    pub hops: Vec<Hop>,
    pub qp_stats: QpStats,
}

/// Up to `rounds` rounds of hops from `run` (on `options`' first mesh,
/// `verified` as the contest judged it): each round solves its answer on
/// every neighbouring mesh, each of those answers back on the first mesh,
/// side by side, and keeps the best if it ranks above the answer as the
/// contest ranks candidates (successful, verified, then an objective
/// better by more than the contest's tie). Each solve starts from the
/// answer before it alone, so the result does not depend on the threads.
pub(crate) fn hop(
    model: &dyn OcpModel,
    mut run: RefinedSolution,
    mut verified: Option<bool>,
    options: &SolveOptions,
    how: &Contestants,
    rounds: usize,
) -> Result<Hopped, Error> {
    let first = SolveOptions {
        refine: None,
        ..options.clone()
    };
    let meshes = neighbours(&first.mesh);
    let threads = how
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let rank = |sol: &OcpSolution, verified: Option<bool>| {
        rank_of(model, sol.status, verified, sol.objective)
    };
    let (mut hops, mut qp_stats) = (Vec::new(), QpStats::default());
    let tried: Vec<&Mesh> = meshes.iter().collect();
    for _ in 0..rounds {
        if tried.is_empty() || !run.solution.status.is_success() {
            break;
        }
        let mut results = hop_from(model, &run.solution, &tried, &first, how, threads);
        qp_stats = (results.iter().flatten()).fold(qp_stats, |acc, (_, _, s)| acc + *s);
        // the first best, so that equal answers keep the meshes' order
        let mut best: Option<usize> = None;
        for (i, r) in results.iter().enumerate() {
            if let Some((b, v, _)) = r {
                let better = match best.and_then(|j| results[j].as_ref()) {
                    None => true,
                    Some((bb, bv, _)) => {
                        rank_better(rank(&b.solution, *v), rank(&bb.solution, *bv), 0.0)
                    }
                };
                if better {
                    best = Some(i);
                }
            }
        }
        let Some((j, (back, v, _))) = best.and_then(|j| Some((j, results[j].take()?))) else {
            break;
        };
        if !rank_better(rank(&back.solution, v), rank(&run.solution, verified), TIE) {
            break;
        }
        hops.push(Hop {
            from: run.solution.objective,
            to: back.solution.objective,
            via: tried[j].total_points(),
        });
        (run, verified) = (back, v);
    }
    Ok(Hopped {
        run,
        hops,
        qp_stats,
    })
}

/// One solve's outcome in a round of hops: the answer back on the first
/// mesh, whether it is verified, and the QP counts of both solves.
type Outcome = Option<(RefinedSolution, Option<bool>, QpStats)>;

/// Solves `start` on each of `meshes` and each answer back on `first`'s
/// mesh, on up to `threads` threads; `None` for a hop that failed.
fn hop_from(
    model: &dyn OcpModel,
    start: &OcpSolution,
    meshes: &[&Mesh],
    first: &SolveOptions,
    how: &Contestants,
    threads: usize,
) -> Vec<Outcome> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Outcome>> = Mutex::new(vec![None; meshes.len()]);
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= meshes.len() {
            break;
        }
        let there = SolveOptions {
            mesh: meshes[i].clone(),
            ..first.clone()
        };
        // a hop that fails or panics is a hop less, not an error
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut qp = qp_solver(how.backend).ok()?;
            let away =
                solve_refined(model, &answer_guess(start), &there, qp.as_mut(), &Silent).ok()?;
            if !away.solution.status.is_success() {
                return None;
            }
            let back = solve_refined(
                model,
                &answer_guess(&away.solution),
                first,
                qp.as_mut(),
                &Silent,
            )
            .ok()?;
            let verified = how
                .check
                .filter(|_| back.solution.status.is_success())
                .map(|tol| {
                    let mut v = verify(model, &back.solution.trajectory, 100);
                    v.judge(tol);
                    v.verified
                });
            Some((back, verified, qp.stats()))
        }))
        .unwrap_or(None);
        if let Ok(mut r) = results.lock() {
            r[i] = outcome;
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads.clamp(1, meshes.len().max(1)) {
            s.spawn(work);
        }
        work();
    });
    results.into_inner().unwrap_or_default()
}

/// The neighbouring meshes of `mesh`: its intervals with their points
/// scaled by each of [`SHARES`] (at least one point more or fewer, and at
/// least 3), each different from `mesh` and the others.
fn neighbours(mesh: &Mesh) -> Vec<Mesh> {
    let breaks: Vec<f64> = (mesh.intervals.iter().map(|iv| iv.start))
        .chain(mesh.intervals.last().map(|iv| iv.end))
        .collect();
    let own: Vec<usize> = mesh.intervals.iter().map(|iv| iv.points).collect();
    let mut seen = vec![own.clone()];
    let mut out = Vec::new();
    for share in SHARES {
        let points: Vec<usize> = (own.iter())
            .map(|&p| {
                let q = (p as f64 * share).round() as usize;
                let q = if share < 1.0 {
                    q.min(p - 1)
                } else {
                    q.max(p + 1)
                };
                q.max(3)
            })
            .collect();
        if seen.contains(&points) {
            continue;
        }
        if let Ok(m) = Mesh::try_new(&breaks, &points) {
            seen.push(points);
            out.push(m);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_scale_each_interval_and_skip_repeats() {
        let m = Mesh::try_new(&[0.0, 0.5, 1.0], &[50, 10]).unwrap();
        let n: Vec<Vec<usize>> = (neighbours(&m).iter())
            .map(|m| m.intervals.iter().map(|iv| iv.points).collect())
            .collect();
        assert_eq!(
            n,
            vec![vec![40, 8], vec![45, 9], vec![55, 11], vec![60, 12]]
        );
        // a small interval moves by one point at least, never below 3
        let m = Mesh::try_new(&[0.0, 1.0], &[4]).unwrap();
        let n: Vec<usize> = neighbours(&m).iter().map(|m| m.total_points()).collect();
        assert_eq!(n, vec![3, 5]);
    }
}
