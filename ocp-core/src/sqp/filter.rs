//! The filter of the line search (Waechter and Biegler): pairs of
//! (violation, objective) that no accepted trial point may be dominated by.

/// True if no filter entry dominates `(theta, f)`.
pub(super) fn filter_accepts(filter: &[(f64, f64)], theta: f64, f: f64) -> bool {
    filter.iter().all(|&(t, g)| theta < t || f < g)
}
