//! What a solve returns, and how it is closed: the best iterate, the
//! largest violations, the closing lines of the log.

use super::log::Log;
use super::SqpStatus;
use crate::nlp::Nlp;
use std::time::Instant;

/// The outcome of a solve: the status and the best iterate, never only an error.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SqpResult {
    /// Why the SQP stopped.
    pub status: SqpStatus,
    /// The final (or best) point of the NLP.
    pub x: Vec<f64>,
    /// Constraint multipliers (`L = f + lambda'c + z'x`).
    pub lambda: Vec<f64>,
    /// Bound multipliers.
    pub z: Vec<f64>,
    /// The objective at `x` (the NLP's, scaled as solved).
    pub objective: f64,
    /// SQP iterations.
    pub iterations: usize,
    /// QP iterations over all SQP iterations.
    pub qp_iterations: usize,
    /// Largest constraint violation at `x`.
    pub primal_infeasibility: f64,
    /// KKT stationarity error at `x`.
    pub dual_infeasibility: f64,
    /// Complementarity error at `x`.
    pub complementarity: f64,
    /// Seconds the solve took.
    pub seconds: f64,
    /// The constraints with the largest violation at `x`: (name, violation).
    pub worst_constraints: Vec<(String, f64)>,
    /// For a `LocallyInfeasible` stop: the bounds and constraints that hold
    /// but keep the violation from falling (active, with a large share of
    /// its gradient), strongest first, one entry per name.
    #[serde(default)]
    pub blocking: Vec<String>,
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
    /// The last step was Newton's on the active set `x` ends on, with a
    /// reduced Hessian a Cholesky factor showed positive definite: `x`
    /// passes the second-order check, which is then not computed again.
    #[serde(default)]
    pub second_order_shown: bool,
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
    let evaluated = nlp.constraints(&r.x, &mut c).is_ok();
    if evaluated {
        let mut v: Vec<(usize, f64)> = (0..c.len())
            .map(|i| (i, (cl[i] - c[i]).max(c[i] - cu[i]).max(0.0)))
            .filter(|(_, v)| *v > 0.0)
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        r.primal_infeasibility = v.first().map(|x| x.1).unwrap_or(0.0);
        r.worst_constraints = v
            .iter()
            .take(5)
            .map(|&(i, v)| (nlp.constraint_name_at(i, &r.x), v))
            .collect();
    }
    if r.status == SqpStatus::LocallyInfeasible && evaluated {
        r.blocking = blocking(nlp, &r.x, &c, &r.lambda, (cl, cu));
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
    if !r.blocking.is_empty() {
        log.line(&format!("SQP: held up by {}", r.blocking.join("; ")));
    }
    r
}

/// Names at most this many blocking bounds and constraints.
const BLOCKING: usize = 8;

/// The active bounds and satisfied active constraints that hold the
/// violation up at a stationary point of it: with multipliers `lambda` from
/// the elastic QPs (the violated rows' near the penalty), `J' lambda` is
/// the gradient the violation would follow, and a bound it pushes against,
/// or a satisfied row with a multiplier at least 1% of the violated rows'
/// largest, blocks it. Repeats of a name at other points are counted, not
/// listed. `c` holds the constraints at `x`.
fn blocking(
    nlp: &dyn Nlp,
    x: &[f64],
    c: &[f64],
    lambda: &[f64],
    (cl, cu): (&[f64], &[f64]),
) -> Vec<String> {
    let (n, m) = (nlp.n(), nlp.m());
    let structure = nlp.jacobian_structure();
    let mut jv = vec![0.0; structure.len()];
    if lambda.len() != m || nlp.jacobian(x, &mut jv).is_err() {
        return vec![];
    }
    let near = |a: f64, b: f64| b.is_finite() && (a - b).abs() <= 1e-6 * (1.0 + b.abs());
    let violated = |i: usize| {
        c[i] < cl[i] - 1e-6 * (1.0 + cl[i].abs()) || c[i] > cu[i] + 1e-6 * (1.0 + cu[i].abs())
    };
    let scale = (0..m)
        .filter(|&i| violated(i))
        .map(|i| lambda[i].abs())
        .fold(0.0, f64::max);
    if scale == 0.0 || !scale.is_finite() {
        return vec![];
    }
    let mut r = vec![0.0; n];
    for (&(i, j), v) in structure.iter().zip(&jv) {
        r[j] += v * lambda[i];
    }
    let (xl, xu) = nlp.variable_bounds();
    // (strength, variable (true) or row, index, side); named once filtered
    let mut found: Vec<(f64, bool, usize, &str)> = Vec::new();
    for j in 0..n {
        let side = if near(xl[j], xu[j]) {
            Some("fixed")
        } else if near(x[j], xl[j]) && r[j] > 0.0 {
            Some("at its lower bound")
        } else if near(x[j], xu[j]) && r[j] < 0.0 {
            Some("at its upper bound")
        } else {
            None
        };
        if let Some(side) = side {
            found.push((r[j].abs(), true, j, side));
        }
    }
    for i in 0..m {
        let active =
            (near(c[i], cl[i]) && lambda[i] < 0.0) || (near(c[i], cu[i]) && lambda[i] > 0.0);
        if active && !violated(i) && cl[i] != cu[i] {
            found.push((lambda[i].abs(), false, i, ""));
        }
    }
    found.retain(|f| f.0 >= 1e-2 * scale);
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    // one entry per name and side: the name is what comes before " at "
    let mut groups: Vec<(String, String, usize)> = Vec::new();
    for (_, var, k, side) in found {
        let name = if var {
            nlp.variable_name_at(k, x)
        } else {
            nlp.constraint_name_at(k, x)
        };
        let key = format!("{} {side}", name.split(" at ").next().unwrap_or(&name));
        let name = if side.is_empty() {
            name
        } else {
            format!("{name} ({side})")
        };
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.2 += 1,
            None => groups.push((key, name, 1)),
        }
    }
    groups
        .into_iter()
        .take(BLOCKING)
        .map(|(_, name, count)| match count {
            1 => name,
            k => format!("{name} and {} more point(s)", k - 1),
        })
        .collect()
}
