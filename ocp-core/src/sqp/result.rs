//! What a solve returns, and how it is closed: the best iterate, the
//! largest violations, the closing lines of the log.

use super::log::Log;
use super::SqpStatus;
use crate::nlp::Nlp;
use std::time::Instant;

/// The outcome of a solve: the status and the best iterate, never only an error.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SqpResult {
    pub status: SqpStatus,
    /// The final (or best) point of the NLP.
    pub x: Vec<f64>,
    /// Constraint multipliers (`L = f + lambda'c + z'x`).
    pub lambda: Vec<f64>,
    /// Bound multipliers.
    pub z: Vec<f64>,
    pub objective: f64,
    pub iterations: usize,
    pub qp_iterations: usize,
    pub primal_infeasibility: f64,
    pub dual_infeasibility: f64,
    pub complementarity: f64,
    pub seconds: f64,
    /// The constraints with the largest violation at `x`: (name, violation).
    pub worst_constraints: Vec<(String, f64)>,
    /// The error behind a `NumericalError` or `QpFailed`.
    pub message: Option<String>,
    /// The most negative eigenvalue of the reduced Hessian when `x` is a
    /// saddle point the solve could not leave: a point beside it along
    /// that direction has a lower merit, and the solve from there did not
    /// end lower (see [`SqpSettings::second_order`](super::SqpSettings::second_order)).
    #[serde(default)]
    pub saddle: Option<f64>,
    /// The solve was started again from its initial point with the elastic
    /// penalty 1e4 after 10 elastic QPs in a row (the iterations count both
    /// attempts).
    #[serde(default)]
    pub elastic_restart: bool,
}

/// `r` ended with `status` at the point `(x, f)` with multipliers
/// `lambda` and bound multipliers `z`.
pub(super) fn done_at(
    mut r: SqpResult,
    (status, message): (SqpStatus, Option<String>),
    (x, f): (Vec<f64>, f64),
    (lambda, z): (Vec<f64>, Vec<f64>),
    start: Instant,
) -> SqpResult {
    r.status = status;
    r.message = message;
    r.x = x;
    r.objective = f;
    r.lambda = lambda;
    r.z = z;
    r.seconds = start.elapsed().as_secs_f64();
    r
}

pub(super) fn finish(
    nlp: &dyn Nlp,
    mut r: SqpResult,
    cl: &[f64],
    cu: &[f64],
    log: &Log,
) -> SqpResult {
    let mut c = vec![0.0; nlp.m()];
    if nlp.constraints(&r.x, &mut c).is_ok() {
        let mut v: Vec<(usize, f64)> = (0..c.len())
            .map(|i| (i, (cl[i] - c[i]).max(c[i] - cu[i]).max(0.0)))
            .filter(|(_, v)| *v > 0.0)
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        r.primal_infeasibility = v.first().map(|x| x.1).unwrap_or(0.0);
        r.worst_constraints = v
            .iter()
            .take(5)
            .map(|&(i, x)| (nlp.constraint_name(i), x))
            .collect();
    }
    log.line(&format!(
        "SQP: {} ({}) after {} iterations, {:.3} s",
        r.status,
        r.status.describe(),
        r.iterations,
        r.seconds
    ));
    if let Some(msg) = &r.message {
        log.line(&format!("SQP: {msg}"));
    }
    if !r.status.is_success() && !r.worst_constraints.is_empty() {
        log.line("SQP: largest constraint violations:");
        for (name, v) in &r.worst_constraints {
            log.line(&format!("  {v:10.3e}  {name}"));
        }
    }
    r
}
