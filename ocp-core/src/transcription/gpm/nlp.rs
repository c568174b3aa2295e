//! The transcription as an [`Nlp`]: the scaled problem the SQP solves.

use super::*;

impl Nlp for Gpm<'_> {
    fn n(&self) -> usize {
        self.layout.n
    }
    fn m(&self) -> usize {
        self.layout.m
    }
    fn variable_bounds(&self) -> (&[f64], &[f64]) {
        (&self.xl, &self.xu)
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.cl_s, &self.cu_s)
    }
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(self.objective_unscaled(&self.unscale(x))? * self.obj_scale)
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.gradient_unscaled(&self.unscale(x), g)?;
        for (gj, s) in g.iter_mut().zip(&self.var_scale) {
            *gj *= s * self.obj_scale;
        }
        Ok(())
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        self.constraints_unscaled(&self.unscale(x), c)?;
        for (ci, s) in c.iter_mut().zip(&self.row_scale) {
            *ci *= s;
        }
        Ok(())
    }
    fn constraint_scales(&self) -> Option<&[f64]> {
        Some(&self.row_scale)
    }
    fn jacobian_structure(&self) -> &[(usize, usize)] {
        &self.jac_structure
    }
    fn jacobian(&self, x: &[f64], values: &mut [f64]) -> Result<(), EvalError> {
        self.jacobian_unscaled(&self.unscale(x), values);
        for (v, &(r, c)) in values.iter_mut().zip(&self.jac_structure) {
            *v *= self.row_scale[r] * self.var_scale[c];
        }
        crate::nlp::check_finite(values, |t| {
            let (r, c) = self.jac_structure[t];
            (
                format!("Jacobian of {}", self.constraint_name(r)),
                format!("w.r.t. {}", self.variable_name(c)),
            )
        })
    }
    fn hessian_elements(&self) -> &[HessianElement] {
        &self.elements
    }
    fn hessian(
        &self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [Vec<f64>],
    ) -> Result<(), EvalError> {
        let lam: Vec<f64> = lambda
            .iter()
            .zip(&self.row_scale)
            .map(|(l, s)| l * s)
            .collect();
        self.hessian_unscaled(&self.unscale(x), sigma * self.obj_scale, &lam, values)?;
        for (el, v) in self.elements.iter().zip(values.iter_mut()) {
            let k = el.indices.len();
            for a in 0..k {
                for b in 0..k {
                    v[a * k + b] *= self.var_scale[el.indices[a]] * self.var_scale[el.indices[b]];
                }
            }
        }
        Ok(())
    }
    fn constraint_name(&self, r: usize) -> String {
        self.row_name(r, None)
    }
    fn constraint_name_at(&self, r: usize, x: &[f64]) -> String {
        self.row_name(r, Some(&self.unscale(x)))
    }
    fn variable_name_at(&self, j: usize, x: &[f64]) -> String {
        let name = self.variable_name(j);
        let (k, node) = match self.layout.locate_var(j) {
            Some(VarLocation::State { interval, node, .. })
            | Some(VarLocation::Control { interval, node, .. }) => (interval, node),
            _ => return name,
        };
        let xu = self.unscale(x);
        let frac = if node == 0 {
            (k < self.mesh.intervals.len()).then(|| self.span(&xu, k).0)
        } else {
            self.node_of_row(k, node).map(|nd| self.frac_at(&xu, nd))
        };
        match frac {
            // the initial state is named `(t0)` already
            Some(f) if k > 0 || node > 0 => {
                format!("{name} (t = {:.4})", self.time_at(&xu, f))
            }
            _ => name,
        }
    }
    fn objective_display(&self, f: f64) -> f64 {
        let v = f / self.obj_scale;
        if self.model.info().sense == crate::problem::Sense::Maximize {
            -v
        } else {
            v
        }
    }
    fn variable_name(&self, j: usize) -> String {
        let info = self.model.info();
        match self.layout.locate_var(j) {
            Some(VarLocation::State {
                interval: 0,
                node: 0,
                component,
            }) => format!("{}(t0)", info.states[component].name),
            Some(VarLocation::State {
                interval,
                node,
                component,
            }) => {
                format!(
                    "{} at interval {} point {}",
                    info.states[component].name,
                    interval + 1,
                    node
                )
            }
            Some(VarLocation::Control {
                interval,
                node,
                component,
            }) => {
                format!(
                    "{} at interval {} point {}",
                    info.controls[component].name,
                    interval + 1,
                    node
                )
            }
            Some(VarLocation::FinalState(c)) => format!("{}(tf)", info.states[c].name),
            Some(VarLocation::Static(m)) => info.statics[m].name.clone(),
            Some(VarLocation::Integral(q)) => format!("integral {}", info.integrals[q]),
            Some(VarLocation::Break(k)) => format!("the free break before interval {}", k + 1),
            None => format!("x[{j}]"),
        }
    }
}

impl Gpm<'_> {
    /// Constraint `r`'s name; with the unscaled point `x`, its node's time
    /// (else the node's normalized time).
    fn row_name(&self, r: usize, x: Option<&[f64]>) -> String {
        let info = self.model.info();
        let at = |k: usize, i: usize| -> String {
            match (self.node_of_row(k, i), x) {
                (Some(nd), Some(x)) => format!(
                    "interval {} point {} (t = {:.4})",
                    k + 1,
                    i,
                    self.time_at(x, self.frac_at(x, nd))
                ),
                (Some(nd), None) => format!(
                    "interval {} point {} (normalized time {:.4})",
                    k + 1,
                    i,
                    nd.frac
                ),
                (None, _) => String::new(),
            }
        };
        match self.layout.locate_row(r) {
            Some(RowLocation::Defect {
                interval,
                node,
                component,
            }) => {
                format!(
                    "defect of {} at {}",
                    info.states[component].name,
                    at(interval, node)
                )
            }
            Some(RowLocation::Path {
                interval,
                node,
                index,
            }) => {
                format!("{} at {}", info.path[index].name, at(interval, node))
            }
            Some(RowLocation::Quadrature {
                interval,
                component,
            }) => {
                let name = &info.states[component].name;
                if interval + 1 == self.mesh.intervals.len() {
                    format!(
                        "{name}(tf) from the dynamics (end of interval {})",
                        interval + 1
                    )
                } else {
                    format!("end of interval {} for {name}", interval + 1)
                }
            }
            Some(RowLocation::Integral(j)) => format!("integral {}", info.integrals[j]),
            Some(RowLocation::Boundary(b)) => info.boundary[b].name.clone(),
            None => format!("row {r}"),
        }
    }
}
