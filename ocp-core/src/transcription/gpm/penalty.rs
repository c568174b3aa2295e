//! The control penalty (`control_penalty`): its value and the nodes it weighs.

use super::*;

impl Gpm<'_> {
    /// The control penalty's value (0 without `control_penalty`).
    pub fn penalty_unscaled(&self, x: &[f64]) -> f64 {
        let mut sum = 0.0;
        self.for_each_penalized(|_, nd, j, m, inv| {
            let r = (x[j] - m) * inv;
            sum += 0.5 * nd.wq * r * r;
        });
        self.penalty.as_ref().map_or(0.0, |p| p.eps * sum)
    }

    /// Calls `f(eps, node, variable, middle, 1 / half-width)` for every
    /// penalized control at every node.
    pub(super) fn for_each_penalized(&self, mut f: impl FnMut(f64, &Node, usize, f64, f64)) {
        let Some(p) = &self.penalty else { return };
        for nd in &self.nodes {
            for &(c, m, inv) in &p.controls {
                f(p.eps, nd, self.layout.control(nd.k, nd.i, c), m, inv);
            }
        }
    }
}
