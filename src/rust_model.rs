//! Optimal control problems written in Rust instead of the language: the
//! dynamics, costs and path constraints are closures over hyper-dual
//! numbers, so one closure gives the values and the exact first and second
//! derivatives the transcription needs. Variables are reached by name
//! (`p["v"]`); the layout of the NLP stays the transcription's business.
//!
//! Derivatives are taken one input (Jacobians) or one pair of inputs
//! (Hessians) at a time over dense patterns: simple and exact, and meant for
//! models of a few states. Large models are better written in the language,
//! whose compiler keeps the sparsity.

use crate::Error;
pub use num_dual::DualNum;
use num_dual::HyperDual64;
use ocp_core::problem::{
    ConstraintInfo, GuessValues, OcpModel, ProblemInfo, Sense, SparsityPattern, TimeEnd, TimeInfo,
    VariableInfo,
};
use std::ops::Index;

/// The scalar the closures compute with.
pub type D = HyperDual64;

type PointFn = Box<dyn Fn(&Point) -> Vec<D> + Send + Sync>;
type PointScalar = Box<dyn Fn(&Point) -> D + Send + Sync>;
type EndScalar = Box<dyn Fn(&Endpoints) -> D + Send + Sync>;

/// The variables at one instant: states, controls, statics by name, and
/// the time as `p[TIME]` or [`Point::t`].
pub struct Point<'a> {
    names: &'a [String],
    z: &'a [D],
}

/// The name the time has in a [`Point`].
pub const TIME: &str = "t";

impl Point<'_> {
    /// The time.
    pub fn t(&self) -> D {
        self.z[self.z.len() - 1]
    }
}

impl Index<&str> for Point<'_> {
    type Output = D;
    fn index(&self, name: &str) -> &D {
        if name == TIME {
            return &self.z[self.z.len() - 1];
        }
        match self.names.iter().position(|n| n == name) {
            Some(i) => &self.z[i],
            None => panic!("the model has no state, control or static named '{name}'"),
        }
    }
}

/// The states at both ends and the statics, for the final cost.
pub struct Endpoints<'a> {
    states: &'a [String],
    statics: &'a [String],
    e: &'a [D],
}

impl Endpoints<'_> {
    fn state(&self, name: &str) -> usize {
        self.states
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("the model has no state named '{name}'"))
    }
    /// A state at the start.
    pub fn initial(&self, name: &str) -> D {
        self.e[self.state(name)]
    }
    /// A state at the end.
    pub fn last(&self, name: &str) -> D {
        self.e[self.states.len() + self.state(name)]
    }
    /// A static variable (such as a free final time `tf`).
    pub fn statics(&self, name: &str) -> D {
        let m = self
            .statics
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("the model has no static named '{name}'"));
        self.e[2 * self.states.len() + m]
    }
}

/// Builds a [`RustModel`]: variables with their bounds, the end values
/// fixed, then the functions.
pub struct ModelBuilder {
    info: ProblemInfo,
    dynamics: Option<PointFn>,
    path: Vec<PointScalar>,
    running: Option<PointScalar>,
    final_cost: Option<EndScalar>,
}

/// A model written in Rust; see the module documentation.
pub struct RustModel {
    info: ProblemInfo,
    point_names: Vec<String>,
    state_names: Vec<String>,
    static_names: Vec<String>,
    dynamics: PointFn,
    path: Vec<PointScalar>,
    running: Option<PointScalar>,
    final_cost: Option<EndScalar>,
    point_jac: SparsityPattern,
    point_hess: SparsityPattern,
    end_jac: SparsityPattern,
    end_hess: SparsityPattern,
}

impl ModelBuilder {
    /// A problem on `0 <= t <= 1` with nothing in it yet.
    pub fn new(name: &str) -> ModelBuilder {
        ModelBuilder {
            info: ProblemInfo {
                name: name.into(),
                description: None,
                time: TimeInfo {
                    name: TIME.into(),
                    unit: None,
                    start: TimeEnd::Fixed(0.0),
                    end: TimeEnd::Fixed(1.0),
                },
                states: vec![],
                controls: vec![],
                statics: vec![],
                path: vec![],
                boundary: vec![],
                integrals: vec![],
                sense: Sense::Minimize,
                objective: String::new(),
                initial_fixed: vec![],
                final_fixed: vec![],
                seed: None,
                solver: Default::default(),
                phases: Vec::new(),
            },
            dynamics: None,
            path: vec![],
            running: None,
            final_cost: None,
        }
    }
    /// The fixed horizon `t0 <= t <= tf`.
    pub fn time(mut self, t0: f64, tf: f64) -> Self {
        self.info.time.start = TimeEnd::Fixed(t0);
        self.info.time.end = TimeEnd::Fixed(tf);
        self
    }
    /// A free final time `tf` within `[lower, upper]`, a static named `tf`.
    pub fn free_final_time(mut self, lower: f64, upper: f64) -> Self {
        self.info.time.end = TimeEnd::Static(self.info.statics.len());
        self.info
            .statics
            .push(VariableInfo::new("tf", lower, upper));
        self
    }
    /// A state within `[lower, upper]` (infinite for none).
    pub fn state(mut self, name: &str, lower: f64, upper: f64) -> Self {
        self.info.states.push(VariableInfo::new(name, lower, upper));
        self.info.initial_fixed.push(None);
        self.info.final_fixed.push(None);
        self
    }
    /// A control within `[lower, upper]`.
    pub fn control(mut self, name: &str, lower: f64, upper: f64) -> Self {
        self.info
            .controls
            .push(VariableInfo::new(name, lower, upper));
        self
    }
    /// State `name` starts at `value`.
    pub fn initial(mut self, name: &str, value: f64) -> Self {
        if let Some(i) = self.info.state_index(name) {
            self.info.initial_fixed[i] = Some(value);
        }
        self
    }
    /// State `name` ends at `value`.
    pub fn last(mut self, name: &str, value: f64) -> Self {
        if let Some(i) = self.info.state_index(name) {
            self.info.final_fixed[i] = Some(value);
        }
        self
    }
    /// The derivatives of the states, in the order they were declared.
    pub fn dynamics(mut self, f: impl Fn(&Point) -> Vec<D> + Send + Sync + 'static) -> Self {
        self.dynamics = Some(Box::new(f));
        self
    }
    /// A path constraint `lower <= g <= upper` at every instant.
    pub fn path(
        mut self,
        name: &str,
        lower: f64,
        upper: f64,
        g: impl Fn(&Point) -> D + Send + Sync + 'static,
    ) -> Self {
        self.info.path.push(ConstraintInfo::new(name, lower, upper));
        self.path.push(Box::new(g));
        self
    }
    /// The integrand of the objective's integral.
    pub fn running_cost(mut self, l: impl Fn(&Point) -> D + Send + Sync + 'static) -> Self {
        self.running = Some(Box::new(l));
        self
    }
    /// The objective's term at the ends (states at both ends, statics).
    pub fn final_cost(mut self, phi: impl Fn(&Endpoints) -> D + Send + Sync + 'static) -> Self {
        self.final_cost = Some(Box::new(phi));
        self
    }
    /// Maximize the objective instead of minimizing it.
    pub fn maximize(mut self) -> Self {
        self.info.sense = Sense::Maximize;
        self
    }

    /// The model, once its dynamics give one derivative per state.
    pub fn build(self) -> Result<RustModel, Error> {
        let bad = |m: String| Error::RustModel(m);
        let dynamics = self
            .dynamics
            .ok_or_else(|| bad("the model has no dynamics".into()))?;
        let mut info = self.info;
        if info.states.is_empty() {
            return Err(bad("the model has no states".into()));
        }
        if self.running.is_none() && self.final_cost.is_none() {
            return Err(bad("the model has no objective".into()));
        }
        if self.running.is_some() {
            info.integrals.push("integral(running_cost)".into());
        }
        info.objective = match (&self.running, &self.final_cost) {
            (Some(_), Some(_)) => "final_cost + integral(running_cost)",
            (Some(_), None) => "integral(running_cost)",
            _ => "final_cost",
        }
        .into();
        let d = info.dims();
        let point_names: Vec<String> = (info.states.iter())
            .chain(&info.controls)
            .chain(&info.statics)
            .map(|v| v.name.clone())
            .collect();
        let zero = vec![D::from(0.0); d.point_inputs()];
        let n = dynamics(&Point {
            names: &point_names,
            z: &zero,
        })
        .len();
        if n != d.nx {
            return Err(bad(format!(
                "the dynamics give {n} derivatives for {} states",
                d.nx
            )));
        }
        let dense = |rows: usize, cols: usize| {
            let e = (0..rows).flat_map(|r| (0..cols).map(move |c| (r, c)));
            SparsityPattern::new(rows, cols, e.collect())
        };
        let lower = |n: usize| {
            let e = (0..n).flat_map(|r| (0..=r).map(move |c| (r, c)));
            SparsityPattern::new(n, n, e.collect())
        };
        Ok(RustModel {
            point_jac: dense(d.point_outputs(), d.point_inputs()),
            point_hess: lower(d.point_inputs()),
            end_jac: dense(d.endpoint_outputs(), d.endpoint_inputs()),
            end_hess: lower(d.endpoint_inputs()),
            state_names: info.states.iter().map(|v| v.name.clone()).collect(),
            static_names: info.statics.iter().map(|v| v.name.clone()).collect(),
            info,
            point_names,
            dynamics,
            path: self.path,
            running: self.running,
            final_cost: self.final_cost,
        })
    }
}

/// `z` as hyper-dual numbers, with `eps1` on input `i` and `eps2` on `j`.
fn seeded(z: &[f64], i: Option<usize>, j: Option<usize>) -> Vec<D> {
    (0..z.len())
        .map(|k| {
            let e1 = if Some(k) == i { 1.0 } else { 0.0 };
            let e2 = if Some(k) == j { 1.0 } else { 0.0 };
            HyperDual64::new(z[k], e1, e2, 0.0)
        })
        .collect()
}

impl RustModel {
    fn point_d(&self, z: &[D]) -> Vec<D> {
        let p = Point {
            names: &self.point_names,
            z,
        };
        let mut out = (self.dynamics)(&p);
        out.extend(self.path.iter().map(|g| g(&p)));
        if let Some(l) = &self.running {
            out.push(l(&p));
        }
        out
    }
    fn endpoint_d(&self, e: &[D]) -> Vec<D> {
        let ends = Endpoints {
            states: &self.state_names,
            statics: &self.static_names,
            e,
        };
        let mut j = self
            .final_cost
            .as_ref()
            .map_or(D::from(0.0), |phi| phi(&ends));
        if self.running.is_some() {
            j += e[e.len() - 1];
        }
        vec![j]
    }
}

/// Values, Jacobian and weighted Hessian of a family `f` at `z`.
fn fill(
    f: impl Fn(&[D]) -> Vec<D>,
    z: &[f64],
    out: Option<&mut [f64]>,
    jac: Option<&mut [f64]>,
    hess: Option<(&[f64], &mut [f64])>,
) {
    if let Some(out) = out {
        for (o, v) in out.iter_mut().zip(f(&seeded(z, None, None))) {
            *o = v.re;
        }
    }
    let n = z.len();
    if let Some(jac) = jac {
        let rows = jac.len() / n.max(1);
        for c in 0..n {
            let col = f(&seeded(z, Some(c), None));
            for r in 0..rows {
                jac[r * n + c] = col[r].eps1;
            }
        }
    }
    if let Some((w, hess)) = hess {
        let mut k = 0;
        for r in 0..n {
            for c in 0..=r {
                let v = f(&seeded(z, Some(r), Some(c)));
                hess[k] = w.iter().zip(&v).map(|(w, v)| w * v.eps1eps2).sum();
                k += 1;
            }
        }
    }
}

impl OcpModel for RustModel {
    fn info(&self) -> &ProblemInfo {
        &self.info
    }
    fn point(&self, z: &[f64], out: &mut [f64]) {
        fill(|z| self.point_d(z), z, Some(out), None, None);
    }
    fn point_jacobian_pattern(&self) -> &SparsityPattern {
        &self.point_jac
    }
    fn point_jacobian(&self, z: &[f64], values: &mut [f64]) {
        fill(|z| self.point_d(z), z, None, Some(values), None);
    }
    fn point_hessian_pattern(&self) -> &SparsityPattern {
        &self.point_hess
    }
    fn point_hessian(&self, z: &[f64], weights: &[f64], values: &mut [f64]) {
        fill(|z| self.point_d(z), z, None, None, Some((weights, values)));
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) {
        let neg = self.info.sense == Sense::Maximize;
        fill(|e| self.endpoint_d(e), e, Some(out), None, None);
        if neg {
            out[0] = -out[0];
        }
    }
    fn endpoint_jacobian_pattern(&self) -> &SparsityPattern {
        &self.end_jac
    }
    fn endpoint_jacobian(&self, e: &[f64], values: &mut [f64]) {
        fill(|e| self.endpoint_d(e), e, None, Some(values), None);
        if self.info.sense == Sense::Maximize {
            values.iter_mut().for_each(|v| *v = -*v);
        }
    }
    fn endpoint_hessian_pattern(&self) -> &SparsityPattern {
        &self.end_hess
    }
    fn endpoint_hessian(&self, e: &[f64], weights: &[f64], values: &mut [f64]) {
        let sign = if self.info.sense == Sense::Maximize {
            -1.0
        } else {
            1.0
        };
        let w: Vec<f64> = weights.iter().map(|w| sign * w).collect();
        fill(|e| self.endpoint_d(e), e, None, None, Some((&w, values)));
    }
    fn guess_at(&self, _s: &[f64], _t: f64, _tau01: f64) -> GuessValues {
        GuessValues {
            states: vec![None; self.info.states.len()],
            controls: vec![None; self.info.controls.len()],
        }
    }
}
