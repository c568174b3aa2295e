//! Names of constraint rows for messages and summaries.

use super::*;

impl Gpm<'_> {
    pub(super) fn point_name(&self, o: usize, nd: &Node, t: f64) -> (String, String) {
        let info = self.model.info();
        let nx = info.states.len();
        let np = info.path.len();
        let f = if o < nx {
            format!("dynamics der({})", info.states[o].name)
        } else if o < nx + np {
            format!("path constraint {}", info.path[o - nx].name)
        } else {
            format!("integrand {}", info.integrals[o - nx - np])
        };
        (
            f,
            format!("at interval {} point {} (t = {t:.6})", nd.k + 1, nd.i),
        )
    }
}
