//! The KKT error at an iterate, as the SQP's stopping tests measure it:
//! violation, dual infeasibility (with bound multipliers chosen to make it
//! smallest) and complementarity, scaled as IPOPT scales them.

use super::solver::{violation, Point};
use crate::sparse::{norm_inf, Csc};

/// The KKT error's parts at an iterate.
pub(super) struct Kkt {
    /// l1 violation of the constraints.
    pub theta: f64,
    /// Largest violation of a constraint.
    pub pr: f64,
    /// Scaled dual infeasibility.
    pub du: f64,
    /// Scaled complementarity.
    pub comp: f64,
}

/// The KKT error at `p` with constraint multipliers `lambda`, gradient `g`
/// and Jacobian `jac`; `zb` receives the bound multipliers.
pub(super) fn measure(
    g: &[f64],
    jac: &Csc,
    lambda: &[f64],
    p: &Point,
    (xl, xu): (&[f64], &[f64]),
    (cl, cu): (&[f64], &[f64]),
    zb: &mut [f64],
) -> Kkt {
    let (n, m) = (g.len(), lambda.len());
    let mut r = g.to_vec();
    jac.tr_mul_add(lambda, &mut r);
    // Each bound's multiplier is the one that makes its share of the KKT
    // error smallest: -r (its sign permitting) within 1e-6 (relative) of
    // the bound, and still -r within WIDE when r pushes into the bound,
    // where the complementarity charges |r| times the distance instead of
    // the dual infeasibility charging |r| in full. Interior-point QPs leave
    // active bounds 1e-6 to 1e-5 away; a band much wider than WIDE stops
    // ill-conditioned singular arcs early (the PROPT Goddard rocket).
    let act = 1e-6;
    const WIDE: f64 = 1e-3;
    let mut bound_comp: f64 = 0.0;
    for j in 0..n {
        // within 1e-6 of bound `b`, or within WIDE with r pushing into it
        let at = |dist: f64, b: f64, pushed: bool| {
            b.is_finite()
                && (dist <= act * (1.0 + b.abs()) || (pushed && dist < WIDE * (1.0 + b.abs())))
        };
        let at_lo = at(p.x[j] - xl[j], xl[j], r[j] > 0.0);
        let at_hi = at(xu[j] - p.x[j], xu[j], r[j] < 0.0);
        zb[j] = match (at_lo, at_hi) {
            (true, true) => -r[j],
            (true, false) => (-r[j]).min(0.0),
            (false, true) => (-r[j]).max(0.0),
            _ => 0.0,
        };
        if zb[j] < 0.0 {
            bound_comp = bound_comp.max(-zb[j] * (p.x[j] - xl[j]));
        } else if zb[j] > 0.0 {
            bound_comp = bound_comp.max(zb[j] * (xu[j] - p.x[j]));
        }
    }
    let dual: Vec<f64> = r.iter().zip(zb.iter()).map(|(a, b)| a + b).collect();
    let smax = 100.0;
    let sd = ((lambda.iter().map(|v| v.abs()).sum::<f64>()
        + zb.iter().map(|v| v.abs()).sum::<f64>())
        / (n + m).max(1) as f64)
        .max(smax)
        / smax;
    let du = norm_inf(&dual) / sd;
    let (theta, pr) = violation(&p.c, cl, cu);
    let mut comp: f64 = 0.0;
    for i in 0..m {
        if lambda[i] > 0.0 && cu[i].is_finite() {
            comp = comp.max(lambda[i] * (cu[i] - p.c[i]).max(0.0));
        } else if lambda[i] < 0.0 && cl[i].is_finite() {
            comp = comp.max(-lambda[i] * (p.c[i] - cl[i]).max(0.0));
        }
    }
    let comp = comp.max(bound_comp) / sd;
    Kkt {
        theta,
        pr,
        du,
        comp,
    }
}
