//! The second-order check at a solution: negative curvature of the
//! Lagrangian on the active constraints marks a saddle, and the solve goes
//! on from a lower point beside it.

use super::curvature::{negative_curvature, NegativeCurvature};
use super::log::Log;
use super::result::SqpResult;
use super::solver::{solve_once, violation, Start};
use super::SqpSettings;
use crate::nlp::Nlp;
use crate::qp::QpSolver;
use crate::sparse::norm_inf;

/// How many times a solve may leave a saddle point.
const SADDLE_ESCAPES: usize = 2;

/// Checks the solution `r` and, at a saddle with a lower point beside it,
/// solves again from there (at most [`SADDLE_ESCAPES`] times), keeping the
/// lower answer.
pub(super) fn escape_saddles(
    nlp: &dyn Nlp,
    mut r: SqpResult,
    settings: &SqpSettings,
    qp: &mut dyn QpSolver,
    log: &Log,
) -> SqpResult {
    for escape in 0..=SADDLE_ESCAPES {
        if !r.status.is_success() {
            break;
        }
        let nc = match negative_curvature(nlp, &r.x, &r.lambda) {
            Ok(Some(nc)) => nc,
            _ => break,
        };
        let what = format!(
            "negative curvature at the solution (eigenvalue {:.3e} of the reduced Hessian, largest {:.3e})",
            nc.eigenvalue, nc.scale
        );
        // a direction that a bound or row just off its side (an
        // interior-point QP leaves active ones 1e-6 to 1e-5 away) blocks
        // finds no lower point: only then is the point known not to be a minimum
        let Some(x1) = leave_saddle(nlp, &r, &nc) else {
            log.line(&format!(
                "SQP: {what}, but no point along it lowers the merit (a bound or row just off its side may block it): kept"
            ));
            break;
        };
        r.saddle = Some(nc.eigenvalue);
        let left = settings.time_limit - log.start.elapsed().as_secs_f64();
        let iters_left = settings.max_iter.saturating_sub(r.iterations);
        if escape == SADDLE_ESCAPES || left <= 0.0 || iters_left == 0 {
            log.line(&format!(
                "SQP: {what}, with a lower point beside it; kept (no solves left)"
            ));
            break;
        }
        log.line(&format!(
            "SQP: {what}; solving again from a point along its direction"
        ));
        let again = SqpSettings {
            time_limit: left,
            max_iter: iters_left,
            ..settings.clone()
        };
        let r2 = solve_once(nlp, &x1, Start::Near(&r.lambda), &again, qp, log.observer);
        let lower = r2.objective < r.objective - 1e-9 * (1.0 + r.objective.abs());
        let (iterations, qp_iterations) = (
            r.iterations + r2.iterations,
            r.qp_iterations + r2.qp_iterations,
        );
        let left_it = r2.status.is_success() && lower;
        if left_it {
            log.line(&format!(
                "SQP: left the saddle: objective {:.10e} (was {:.10e})",
                nlp.objective_display(r2.objective),
                nlp.objective_display(r.objective)
            ));
            r = r2;
        } else {
            log.line(&format!(
                "SQP: the solve from beside the saddle ended {} at {:.10e}: the saddle point is kept",
                r2.status,
                nlp.objective_display(r2.objective)
            ));
        }
        r.iterations = iterations;
        r.qp_iterations = qp_iterations;
        if !left_it {
            break;
        }
    }
    r
}

/// A point beside the saddle `r.x` along the negative curvature (either
/// way) with a lower l1 merit `f + nu * violation` (`nu` above the largest
/// multiplier): for the largest of the steps 1, 1/2, ... 1/256 (scaled
/// variables, the direction of unit length) that has one, the lowest-merit
/// point among the step and up to three least-norm corrections of it back
/// onto the active constraints. Along the direction alone the merit rises
/// with the constraints' curvature; back on them the objective falls by
/// about the eigenvalue times step^2 / 2.
fn leave_saddle(nlp: &dyn Nlp, r: &SqpResult, nc: &NegativeCurvature) -> Option<Vec<f64>> {
    let (n, m) = (nlp.n(), nlp.m());
    let (xl, xu) = nlp.variable_bounds();
    let (cl, cu) = nlp.constraint_bounds();
    let nu = 1.0 + norm_inf(&r.lambda);
    // the merit and the constraint values at x
    let merit = |x: &[f64]| -> Option<(f64, Vec<f64>)> {
        let f = nlp.objective(x).ok()?;
        let mut c = vec![0.0; m];
        nlp.constraints(x, &mut c).ok()?;
        let v = f + nu * violation(&c, cl, cu).0;
        v.is_finite().then_some((v, c))
    };
    let m0 = merit(&r.x)?.0;
    let mut a = 1.0;
    for _ in 0..9 {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for sign in [1.0, -1.0] {
            let mut x: Vec<f64> = (0..n)
                .map(|j| (r.x[j] + sign * a * nc.direction[j]).clamp(xl[j], xu[j]))
                .collect();
            for round in 0..=3 {
                let Some((v, c)) = merit(&x) else { break };
                if v < m0 && best.as_ref().is_none_or(|b| v < b.0) {
                    best = Some((v, x.clone()));
                }
                if round == 3 {
                    break;
                }
                let res: Vec<f64> = nc.active.iter().map(|&(i, b)| c[i] - b).collect();
                let dx = nc.correction(&res, n);
                for j in 0..n {
                    x[j] = (x[j] + dx[j]).clamp(xl[j], xu[j]);
                }
            }
        }
        if let Some((_, x)) = best {
            return Some(x);
        }
        a *= 0.5;
    }
    None
}
