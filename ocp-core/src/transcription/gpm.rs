//! The Gauss pseudospectral transcription of an [`OcpModel`] on a [`Mesh`],
//! as a sparse [`Nlp`] with exact derivatives.
//!
//! On interval `k`, covering the fraction `[a_k, b_k]` of the horizon, the
//! state is the degree-`N_k` polynomial through `X[k,0]` (at local
//! `tau = -1`) and the LG points `X[k,1..N]`. With `alpha = (tf - t0)/2` and
//! `rho_k = b_k - a_k`, the constraints are
//!
//! ```text
//! defect  D_k X[k,.] - alpha rho_k f(X[k,i], U[k,i], s, t_i) = 0      (i = 1..N_k)
//! path    g(X[k,i], U[k,i], s, t_i) in [gl, gu]
//! quad    X[k+1,0] - X[k,0] - alpha rho_k sum_i w_i f(...) = 0      (X[K+1,0] = X_f)
//! integr  q_j - alpha sum_k rho_k sum_i w_i L_j(...) = 0
//! bound   b(X[1,0], X_f, s, q) in [bl, bu],   objective J(X[1,0], X_f, s, q)
//! ```
//!
//! Scaling: the NLP unknowns are `x / S_x` (declared `scale`, else the
//! largest finite bound magnitude when `scaling = bounds`), defect and
//! quadrature rows are divided by their state's scale, path and boundary
//! rows and the objective by their gradient size at the initial guess
//! ([`Gpm::scale_rows_at`]). Everything is reversible with
//! [`Gpm::unscale`] and [`Gpm::multipliers_unscaled`].

use super::layout::{Layout, RowLocation, VarLocation};
use super::legendre::{differentiation_matrix, lg_nodes_weights};
use super::mesh::{Mesh, MeshError};
use crate::nlp::{EvalError, HessianElement, Nlp};
use crate::problem::InitialGuess;
use crate::problem::{OcpModel, TimeEnd};
use std::cell::RefCell;

/// Options of the transcription.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GpmSettings {
    /// Scale variables from their bounds and rows from their gradients
    /// (default true; `solver { scaling = none; }` turns it off).
    pub scaling: bool,
    /// Weight `eps` of the control penalty added to the objective (in the
    /// objective's units; 0, the default, adds none): `eps` times the mean
    /// over normalized time of `sum_c ((u_c - m_c) / h_c)^2`, with `m_c` the
    /// middle of control `c`'s bounds and `h_c` half their width (0 and the
    /// control's scale when a bound is infinite). It regularizes bang-bang
    /// and singular arcs, whose switches otherwise move by one node per
    /// SQP iteration on fine meshes (`solver { control_penalty = eps; }`).
    #[serde(default)]
    pub control_penalty: f64,
}

impl Default for GpmSettings {
    fn default() -> Self {
        GpmSettings {
            scaling: true,
            control_penalty: 0.0,
        }
    }
}

/// The control penalty: its weight and the penalized controls (a fixed
/// one is not) as (control, middle, inverse half-width).
#[derive(Clone, Debug)]
struct Penalty {
    eps: f64,
    controls: Vec<(usize, f64, f64)>,
}

/// Setup errors of the transcription.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TranscriptionError {
    #[error(transparent)]
    Mesh(#[from] MeshError),
    #[error("the initial guess is not finite: {0}")]
    Guess(String),
}

#[derive(Clone, Debug)]
struct Interval {
    rho: f64,
    start: f64,
    tau: Vec<f64>,
    w: Vec<f64>,
    d: Vec<Vec<f64>>,
}

/// One collocation point.
#[derive(Clone, Debug)]
struct Node {
    k: usize,
    i: usize,
    /// Normalized time in [0, 1].
    frac: f64,
    /// Quadrature weight times rho_k.
    wq: f64,
}

/// How `alpha` and `t` at a node depend on the static variables.
#[derive(Clone, Debug, Default)]
struct TimeMap {
    /// `(static, d alpha / d static)`.
    alpha: Vec<(usize, f64)>,
    t0_static: Option<usize>,
    tf_static: Option<usize>,
}

#[derive(Default)]
struct Work {
    z: Vec<f64>,
    out: Vec<f64>,
    jac: Vec<f64>,
    hz: Vec<f64>,
    weights: Vec<f64>,
    e: Vec<f64>,
    eout: Vec<f64>,
    ejac: Vec<f64>,
    ehess: Vec<f64>,
}

/// The transcribed problem.
pub struct Gpm<'m> {
    model: &'m dyn OcpModel,
    pub mesh: Mesh,
    pub layout: Layout,
    intervals: Vec<Interval>,
    nodes: Vec<Node>,
    time: TimeMap,
    t0: TimeEnd,
    tf: TimeEnd,
    /// Point-Jacobian entries per output: (entry, z column).
    pj_by_out: Vec<Vec<(usize, usize)>>,
    /// Variable scales (unscaled = scale * scaled).
    pub var_scale: Vec<f64>,
    /// Row scales (scaled row = scale * unscaled row).
    pub row_scale: Vec<f64>,
    pub obj_scale: f64,
    xl: Vec<f64>,
    xu: Vec<f64>,
    cl: Vec<f64>,
    cu: Vec<f64>,
    cl_s: Vec<f64>,
    cu_s: Vec<f64>,
    jac_structure: Vec<(usize, usize)>,
    jac_slot: Vec<usize>,
    elements: Vec<HessianElement>,
    penalty: Option<Penalty>,
    work: RefCell<Work>,
}

impl<'m> Gpm<'m> {
    pub fn try_new(
        model: &'m dyn OcpModel,
        mesh: Mesh,
        settings: &GpmSettings,
    ) -> Result<Self, TranscriptionError> {
        mesh.validate()?;
        let info = model.info();
        let d = info.dims();
        let layout = Layout::new(
            &mesh,
            d.nx,
            d.nu,
            d.ns,
            d.n_integral,
            d.n_path,
            d.n_boundary,
        );
        let mut intervals = Vec::new();
        let mut nodes = Vec::new();
        for (k, iv) in mesh.intervals.iter().enumerate() {
            let (tau, w) = lg_nodes_weights(iv.points);
            let dm = differentiation_matrix(&tau);
            let rho = iv.end - iv.start;
            for i in 1..=iv.points {
                nodes.push(Node {
                    k,
                    i,
                    frac: iv.start + rho * (tau[i - 1] + 1.0) / 2.0,
                    wq: rho * w[i - 1],
                });
            }
            intervals.push(Interval {
                rho,
                start: iv.start,
                tau,
                w,
                d: dm,
            });
        }
        let (t0, tf) = (info.time.start, info.time.end);
        let mut time = TimeMap::default();
        if let TimeEnd::Static(m) = tf {
            time.alpha.push((m, 0.5));
            time.tf_static = Some(m);
        }
        if let TimeEnd::Static(m) = t0 {
            time.alpha.push((m, -0.5));
            time.t0_static = Some(m);
        }
        let pj = model.point_jacobian_pattern();
        let mut pj_by_out = vec![Vec::new(); d.point_outputs()];
        for (e, &(r, c)) in pj.entries.iter().enumerate() {
            pj_by_out[r].push((e, c));
        }

        // variable scales and bounds
        let n = layout.n;
        let mut var_scale = vec![1.0; n];
        let mut xl = vec![f64::NEG_INFINITY; n];
        let mut xu = vec![f64::INFINITY; n];
        let scale_of = |v: &crate::problem::VariableInfo| -> f64 {
            variable_scale(v, settings.scaling).unwrap_or(1.0)
        };
        for j in 0..n {
            let (lo, hi, s) = match layout.locate_var(j).unwrap() {
                VarLocation::State {
                    interval,
                    node,
                    component,
                } => {
                    let v = &info.states[component];
                    let (mut lo, mut hi) = (v.lower, v.upper);
                    // a fixed initial state keeps its value, with no back-off
                    let fixed = if interval == 0 && node == 0 {
                        info.initial_fixed[component]
                    } else {
                        None
                    };
                    // else the refinement's back-off
                    if let Some(f) = fixed {
                        (lo, hi) = (f, f);
                    } else {
                        let b = mesh.intervals[interval].state_backoff.get(component);
                        (lo, hi) = backed_off(lo, hi, b);
                    }
                    (lo, hi, scale_of(v))
                }
                VarLocation::FinalState(c) => {
                    let v = &info.states[c];
                    match info.final_fixed[c] {
                        Some(f) => (f, f, scale_of(v)),
                        None => (v.lower, v.upper, scale_of(v)),
                    }
                }
                VarLocation::Control { component, .. } => {
                    let v = &info.controls[component];
                    (v.lower, v.upper, scale_of(v))
                }
                VarLocation::Static(m) => {
                    let v = &info.statics[m];
                    (v.lower, v.upper, scale_of(v))
                }
                VarLocation::Integral(_) => (f64::NEG_INFINITY, f64::INFINITY, 1.0),
            };
            var_scale[j] = s;
            xl[j] = lo / s;
            xu[j] = hi / s;
        }
        // row bounds (unscaled) and default row scales
        let m = layout.m;
        let mut cl = vec![0.0; m];
        let mut cu = vec![0.0; m];
        let mut row_scale = vec![1.0; m];
        for r in 0..m {
            match layout.locate_row(r).unwrap() {
                RowLocation::Defect { component, .. }
                | RowLocation::Quadrature { component, .. } => {
                    row_scale[r] = 1.0 / scale_of(&info.states[component]);
                }
                RowLocation::Path {
                    interval, index, ..
                } => {
                    let (lo, hi) = (info.path[index].lower, info.path[index].upper);
                    // the refinement's back-off (not on equalities)
                    let b = mesh.intervals[interval].backoff.get(index);
                    (cl[r], cu[r]) = backed_off(lo, hi, b);
                }
                RowLocation::Boundary(b) => {
                    cl[r] = info.boundary[b].lower;
                    cu[r] = info.boundary[b].upper;
                }
                RowLocation::Integral(_) => {}
            }
        }
        let mut elements = Vec::with_capacity(nodes.len() + 1);
        for nd in &nodes {
            let mut idx = Vec::with_capacity(d.nx + d.nu + d.ns);
            idx.extend((0..d.nx).map(|c| layout.state(nd.k, nd.i, c)));
            idx.extend((0..d.nu).map(|c| layout.control(nd.k, nd.i, c)));
            idx.extend((0..d.ns).map(|c| layout.static_var(c)));
            elements.push(HessianElement { indices: idx });
        }
        elements.push(HessianElement {
            indices: endpoint_indices(&layout),
        });
        let penalty = (settings.control_penalty > 0.0).then(|| Penalty {
            eps: settings.control_penalty,
            controls: info
                .controls
                .iter()
                .enumerate()
                .filter_map(|(c, v)| {
                    if v.lower.is_finite() && v.upper.is_finite() {
                        let half = 0.5 * (v.upper - v.lower);
                        (half > 0.0).then(|| (c, 0.5 * (v.lower + v.upper), 1.0 / half))
                    } else {
                        Some((c, 0.0, 1.0 / scale_of(v)))
                    }
                })
                .collect(),
        });
        let mut g = Gpm {
            model,
            mesh,
            layout,
            intervals,
            nodes,
            time,
            t0,
            tf,
            pj_by_out,
            var_scale,
            row_scale,
            obj_scale: 1.0,
            xl,
            xu,
            cl_s: cl.clone(),
            cu_s: cu.clone(),
            cl,
            cu,
            jac_structure: Vec::new(),
            jac_slot: Vec::new(),
            elements,
            penalty,
            work: RefCell::new(Work::default()),
        };
        // Jacobian structure: run the triplet generator once
        let mut trip = Vec::new();
        let x0: Vec<f64> = (0..g.layout.n).map(|j| g.safe_point(j)).collect();
        g.jac_triplets(&x0, &mut |r, c, _| trip.push((r, c)));
        let mut uniq = trip.clone();
        uniq.sort_unstable_by_key(|&(r, c)| (c, r));
        uniq.dedup();
        let pos: std::collections::HashMap<(usize, usize), usize> =
            uniq.iter().enumerate().map(|(i, &p)| (p, i)).collect();
        g.jac_slot = trip.iter().map(|p| pos[p]).collect();
        g.jac_structure = uniq;
        g.update_scaled_bounds();
        Ok(g)
    }

    fn update_scaled_bounds(&mut self) {
        for r in 0..self.layout.m {
            self.cl_s[r] = self.cl[r] * self.row_scale[r];
            self.cu_s[r] = self.cu[r] * self.row_scale[r];
        }
    }

    /// A finite point inside the bounds, used to probe structure.
    fn safe_point(&self, j: usize) -> f64 {
        let (l, u) = (
            self.xl[j] * self.var_scale[j],
            self.xu[j] * self.var_scale[j],
        );
        match (l.is_finite(), u.is_finite()) {
            (true, true) => 0.5 * (l + u),
            (true, false) => l + 1.0,
            (false, true) => u - 1.0,
            _ => 0.5,
        }
    }

    pub fn model(&self) -> &'m dyn OcpModel {
        self.model
    }

    fn ends(&self, x: &[f64]) -> (f64, f64) {
        let v = |e: TimeEnd| match e {
            TimeEnd::Fixed(t) => t,
            TimeEnd::Static(m) => x[self.layout.static_var(m)],
        };
        (v(self.t0), v(self.tf))
    }

    /// The NLP point (scaled) of an initial guess.
    pub fn initial_point(&self, guess: &InitialGuess) -> Result<Vec<f64>, TranscriptionError> {
        let l = &self.layout;
        let mut x = vec![0.0; l.n];
        for (m, v) in guess.statics.iter().enumerate() {
            x[l.static_var(m)] = *v;
        }
        for (k, iv) in self.intervals.iter().enumerate() {
            let (xs, _) = (guess.trajectory)(iv.start);
            for c in 0..l.nx {
                x[l.state(k, 0, c)] = xs[c];
            }
            for i in 1..=iv.tau.len() {
                let frac = iv.start + iv.rho * (iv.tau[i - 1] + 1.0) / 2.0;
                let (xs, us) = (guess.trajectory)(frac);
                for c in 0..l.nx {
                    x[l.state(k, i, c)] = xs[c];
                }
                for c in 0..l.nu {
                    x[l.control(k, i, c)] = us[c];
                }
            }
        }
        let (xf, _) = (guess.trajectory)(1.0);
        for c in 0..l.nx {
            x[l.final_state + c] = xf[c];
        }
        // fixed ends are exact; everything clipped into the bounds
        for j in 0..l.n {
            let (lo, hi) = (
                self.xl[j] * self.var_scale[j],
                self.xu[j] * self.var_scale[j],
            );
            x[j] = x[j].max(lo).min(hi);
        }
        // integral variables consistent with the guess
        if l.nq > 0 {
            let mut c = vec![0.0; l.m];
            if self.constraints_unscaled(&x, &mut c).is_ok() {
                for j in 0..l.nq {
                    x[l.integral(j)] -= c[l.integral_row(j)];
                }
            }
        }
        if let Some(j) = x.iter().position(|v| !v.is_finite()) {
            return Err(TranscriptionError::Guess(self.variable_name(j)));
        }
        Ok(self.scale_point(&x))
    }

    pub fn scale_point(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.var_scale).map(|(v, s)| v / s).collect()
    }

    /// The unscaled variables of a scaled NLP point.
    pub fn unscale(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.var_scale).map(|(v, s)| v * s).collect()
    }

    /// Multipliers of the unscaled constraints (for a scaled objective
    /// multiplier of 1), from those of the scaled NLP.
    pub fn multipliers_unscaled(&self, lambda: &[f64]) -> Vec<f64> {
        lambda
            .iter()
            .zip(&self.row_scale)
            .map(|(l, s)| l * s / self.obj_scale)
            .collect()
    }

    /// Sets the path, boundary and integral row scales and the objective
    /// scale from gradient sizes at `x` (scaled): each row's largest
    /// gradient entry with respect to the scaled unknowns becomes about 1.
    pub fn scale_rows_at(&mut self, x: &[f64]) {
        let xu = self.unscale(x);
        let mut vals = vec![0.0; self.jac_slot.len()];
        let mut k = 0;
        let mut ok = true;
        self.jac_triplets(&xu, &mut |_, _, v| {
            vals[k] = v;
            k += 1;
            ok &= v.is_finite();
        });
        let mut row_max = vec![0.0f64; self.layout.m];
        for (t, v) in vals.iter().enumerate() {
            let (r, c) = self.jac_structure[self.jac_slot[t]];
            row_max[r] = row_max[r].max((v * self.var_scale[c]).abs());
        }
        for r in 0..self.layout.m {
            match self.layout.locate_row(r).unwrap() {
                RowLocation::Path { .. } | RowLocation::Boundary(_) | RowLocation::Integral(_) => {
                    let g = row_max[r];
                    self.row_scale[r] = if g.is_finite() && g > 0.0 {
                        (1.0 / g).clamp(1e-6, 1e6)
                    } else {
                        1.0
                    };
                }
                _ => {}
            }
        }
        // path rows share one scale per constraint (the largest over nodes)
        let np = self.layout.n_path;
        for p in 0..np {
            let s = self
                .nodes
                .iter()
                .map(|nd| self.row_scale[self.layout.path_row(nd.k, nd.i, p)])
                .fold(f64::INFINITY, f64::min);
            for nd in &self.nodes {
                self.row_scale[self.layout.path_row(nd.k, nd.i, p)] = s;
            }
        }
        let mut g = vec![0.0; self.layout.n];
        self.obj_scale = 1.0;
        if self.gradient_unscaled(&xu, &mut g).is_ok() {
            let gm = g
                .iter()
                .zip(&self.var_scale)
                .map(|(g, s)| (g * s).abs())
                .fold(0.0, f64::max);
            if gm.is_finite() && gm > 0.0 {
                self.obj_scale = (1.0 / gm).clamp(1e-6, 1e6);
            }
        }
        self.update_scaled_bounds();
    }

    fn fill_z(&self, x: &[f64], nd: &Node, z: &mut Vec<f64>) {
        let l = &self.layout;
        z.clear();
        z.extend((0..l.nx).map(|c| x[l.state(nd.k, nd.i, c)]));
        z.extend((0..l.nu).map(|c| x[l.control(nd.k, nd.i, c)]));
        z.extend((0..l.ns).map(|m| x[l.static_var(m)]));
        let (t0, tf) = self.ends(x);
        z.push(t0 + (tf - t0) * nd.frac);
    }

    fn fill_e(&self, x: &[f64], e: &mut Vec<f64>) {
        e.clear();
        e.extend(endpoint_indices(&self.layout).iter().map(|&j| x[j]));
    }

    /// `d t / d static` at a node.
    fn t_deriv(&self, nd: &Node) -> Vec<(usize, f64)> {
        let mut v = Vec::new();
        if let Some(m) = self.time.tf_static {
            v.push((m, nd.frac));
        }
        if let Some(m) = self.time.t0_static {
            v.push((m, 1.0 - nd.frac));
        }
        v
    }

    fn point_name(&self, o: usize, nd: &Node, t: f64) -> (String, String) {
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

    fn eval_point(&self, x: &[f64], nd: &Node, w: &mut Work) -> Result<(), EvalError> {
        let mut z = std::mem::take(&mut w.z);
        self.fill_z(x, nd, &mut z);
        w.out.resize(self.model.info().dims().point_outputs(), 0.0);
        self.model.point(&z, &mut w.out);
        let t = *z.last().unwrap();
        w.z = z;
        crate::nlp::check_finite(&w.out, |o| self.point_name(o, nd, t))
    }

    fn eval_endpoint(&self, x: &[f64], w: &mut Work) -> Result<(), EvalError> {
        let mut e = std::mem::take(&mut w.e);
        self.fill_e(x, &mut e);
        w.eout.resize(1 + self.layout.n_boundary, 0.0);
        self.model.endpoint(&e, &mut w.eout);
        w.e = e;
        let info = self.model.info();
        crate::nlp::check_finite(&w.eout, |o| {
            if o == 0 {
                ("objective".to_string(), String::new())
            } else {
                (
                    format!("boundary constraint {}", info.boundary[o - 1].name),
                    String::new(),
                )
            }
        })
    }

    /// Unscaled constraint values at unscaled `x`.
    pub fn constraints_unscaled(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        let l = &self.layout;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let mut w = self.work.borrow_mut();
        for r in l.quadrature_rows..l.m {
            c[r] = 0.0;
        }
        for nd in &self.nodes {
            self.eval_point(x, nd, &mut w)?;
            let iv = &self.intervals[nd.k];
            let drow = &iv.d[nd.i - 1];
            for s in 0..l.nx {
                let dx: f64 = (0..=iv.tau.len())
                    .map(|j| drow[j] * x[l.state(nd.k, j, s)])
                    .sum();
                c[l.defect_row(nd.k, nd.i, s)] = dx - alpha * iv.rho * w.out[s];
                c[l.quadrature_row(nd.k, s)] -= alpha * nd.wq * w.out[s];
            }
            for p in 0..l.n_path {
                c[l.path_row(nd.k, nd.i, p)] = w.out[l.nx + p];
            }
            for j in 0..l.nq {
                c[l.integral_row(j)] -= alpha * nd.wq * w.out[l.nx + l.n_path + j];
            }
        }
        for k in 0..l.intervals() {
            for s in 0..l.nx {
                c[l.quadrature_row(k, s)] +=
                    x[l.state(k, l.points[k] + 1, s)] - x[l.state(k, 0, s)];
            }
        }
        for j in 0..l.nq {
            c[l.integral_row(j)] += x[l.integral(j)];
        }
        if l.n_boundary > 0 {
            self.eval_endpoint(x, &mut w)?;
            for b in 0..l.n_boundary {
                c[l.boundary_row(b)] = w.eout[1 + b];
            }
        }
        Ok(())
    }

    /// The NLP's objective: the model's plus the control penalty.
    pub fn objective_unscaled(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(self.model_objective_unscaled(x)? + self.penalty_unscaled(x))
    }

    /// The model's own objective (as minimized: negated for `maximize`).
    pub fn model_objective_unscaled(&self, x: &[f64]) -> Result<f64, EvalError> {
        let mut w = self.work.borrow_mut();
        self.eval_endpoint(x, &mut w)?;
        Ok(w.eout[0])
    }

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
    fn for_each_penalized(&self, mut f: impl FnMut(f64, &Node, usize, f64, f64)) {
        let Some(p) = &self.penalty else { return };
        for nd in &self.nodes {
            for &(c, m, inv) in &p.controls {
                f(p.eps, nd, self.layout.control(nd.k, nd.i, c), m, inv);
            }
        }
    }

    pub fn gradient_unscaled(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut w = self.work.borrow_mut();
        self.eval_endpoint(x, &mut w)?;
        let pat = self.model.endpoint_jacobian_pattern();
        w.ejac.resize(pat.nnz(), 0.0);
        let mut ej = std::mem::take(&mut w.ejac);
        self.model.endpoint_jacobian(&w.e, &mut ej);
        let idx = endpoint_indices(&self.layout);
        for (&(r, c), v) in pat.entries.iter().zip(&ej) {
            if r == 0 {
                g[idx[c]] += v;
            }
        }
        w.ejac = ej;
        self.for_each_penalized(|eps, nd, j, m, inv| {
            g[j] += eps * nd.wq * (x[j] - m) * inv * inv;
        });
        crate::nlp::check_finite(g, |j| {
            (
                "objective gradient".into(),
                format!("w.r.t. {}", self.variable_name(j)),
            )
        })
    }

    /// Emits d(coef * [alpha] * out_o)/d(node variables) for one output.
    #[allow(clippy::too_many_arguments)]
    fn emit_output(
        &self,
        emit: &mut dyn FnMut(usize, usize, f64),
        nd: &Node,
        row: usize,
        o: usize,
        coef: f64,
        alpha: Option<f64>,
        jv: &[f64],
        out: &[f64],
        tder: &[(usize, f64)],
    ) {
        let l = &self.layout;
        let (nx, nu, ns) = (l.nx, l.nu, l.ns);
        let a = alpha.unwrap_or(1.0);
        for &(e, zc) in &self.pj_by_out[o] {
            let v = coef * a * jv[e];
            if zc < nx {
                emit(row, l.state(nd.k, nd.i, zc), v);
            } else if zc < nx + nu {
                emit(row, l.control(nd.k, nd.i, zc - nx), v);
            } else if zc < nx + nu + ns {
                emit(row, l.static_var(zc - nx - nu), v);
            } else {
                for &(m, dt) in tder {
                    emit(row, l.static_var(m), v * dt);
                }
            }
        }
        if alpha.is_some() {
            for &(m, da) in &self.time.alpha {
                emit(row, l.static_var(m), coef * da * out[o]);
            }
        }
    }

    /// Emits every Jacobian entry `(row, col, value)` of the unscaled
    /// constraints at unscaled `x`, always in the same order (duplicates
    /// are summed by the caller).
    fn jac_triplets(&self, x: &[f64], emit: &mut dyn FnMut(usize, usize, f64)) {
        let l = &self.layout;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let pj = self.model.point_jacobian_pattern();
        let nx = l.nx;
        let (mut out, mut jv) = {
            let mut w = self.work.borrow_mut();
            (std::mem::take(&mut w.out), std::mem::take(&mut w.jac))
        };
        for nd in &self.nodes {
            {
                let mut w = self.work.borrow_mut();
                std::mem::swap(&mut w.out, &mut out);
                // a non-finite value is reported by the constraint evaluation
                let _ = self.eval_point(x, nd, &mut w);
                std::mem::swap(&mut w.out, &mut out);
                jv.resize(pj.nnz(), 0.0);
                self.model.point_jacobian(&w.z, &mut jv);
            }
            let iv = &self.intervals[nd.k];
            let tder = self.t_deriv(nd);
            let drow = &iv.d[nd.i - 1];
            for s in 0..nx {
                let row = l.defect_row(nd.k, nd.i, s);
                for (j, dj) in drow.iter().enumerate() {
                    emit(row, l.state(nd.k, j, s), *dj);
                }
                self.emit_output(emit, nd, row, s, -iv.rho, Some(alpha), &jv, &out, &tder);
            }
            for p in 0..l.n_path {
                let row = l.path_row(nd.k, nd.i, p);
                self.emit_output(emit, nd, row, nx + p, 1.0, None, &jv, &out, &tder);
            }
            for s in 0..nx {
                let row = l.quadrature_row(nd.k, s);
                self.emit_output(emit, nd, row, s, -nd.wq, Some(alpha), &jv, &out, &tder);
            }
            for j in 0..l.nq {
                let row = l.integral_row(j);
                self.emit_output(
                    emit,
                    nd,
                    row,
                    nx + l.n_path + j,
                    -nd.wq,
                    Some(alpha),
                    &jv,
                    &out,
                    &tder,
                );
            }
        }
        {
            let mut w = self.work.borrow_mut();
            w.out = out;
            w.jac = jv;
        }
        for k in 0..l.intervals() {
            for s in 0..nx {
                let row = l.quadrature_row(k, s);
                emit(row, l.state(k, 0, s), -1.0);
                emit(row, l.state(k, l.points[k] + 1, s), 1.0);
            }
        }
        for j in 0..l.nq {
            emit(l.integral_row(j), l.integral(j), 1.0);
        }
        if l.n_boundary > 0 {
            let mut w = self.work.borrow_mut();
            let _ = self.eval_endpoint(x, &mut w);
            let pat = self.model.endpoint_jacobian_pattern();
            w.ejac.resize(pat.nnz(), 0.0);
            let mut ej = std::mem::take(&mut w.ejac);
            self.model.endpoint_jacobian(&w.e, &mut ej);
            let idx = endpoint_indices(l);
            for (&(r, c), v) in pat.entries.iter().zip(&ej) {
                if r > 0 {
                    emit(l.boundary_row(r - 1), idx[c], *v);
                }
            }
            w.ejac = ej;
        }
    }

    /// Unscaled Jacobian values (in the order of `jacobian_structure`).
    pub fn jacobian_unscaled(&self, x: &[f64], values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        let mut t = 0;
        let slots = &self.jac_slot;
        self.jac_triplets(x, &mut |_, _, v| {
            values[slots[t]] += v;
            t += 1;
        });
    }

    /// Unscaled Hessian elements of `sigma J + lambda' c` at unscaled `x`.
    pub fn hessian_unscaled(
        &self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [Vec<f64>],
    ) -> Result<(), EvalError> {
        let l = &self.layout;
        let (nx, nu, ns, np, nq) = (l.nx, l.nu, l.ns, l.n_path, l.nq);
        let nv = nx + nu + ns;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let mut w = self.work.borrow_mut();
        let ph = self.model.point_hessian_pattern();
        let pj = self.model.point_jacobian_pattern();
        let n_out = nx + np + nq;
        // alpha as a function of the node variables
        let mut alpha_v = vec![0.0; nv];
        for &(m, da) in &self.time.alpha {
            alpha_v[nx + nu + m] += da;
        }
        let mut omega = vec![0.0; n_out];
        let mut hz = std::mem::take(&mut w.hz);
        let mut weights = std::mem::take(&mut w.weights);
        let mut jv = std::mem::take(&mut w.jac);
        for (el, nd) in self.nodes.iter().enumerate() {
            self.eval_point(x, nd, &mut w)?;
            let iv = &self.intervals[nd.k];
            // weights of the alpha-scaled outputs (omega) and of the path outputs
            weights.clear();
            weights.resize(n_out, 0.0);
            for s in 0..nx {
                omega[s] = -iv.rho * lambda[l.defect_row(nd.k, nd.i, s)]
                    - nd.wq * lambda[l.quadrature_row(nd.k, s)];
                weights[s] = alpha * omega[s];
            }
            for p in 0..np {
                omega[nx + p] = 0.0;
                weights[nx + p] = lambda[l.path_row(nd.k, nd.i, p)];
            }
            for j in 0..nq {
                omega[nx + np + j] = -nd.wq * lambda[l.integral_row(j)];
                weights[nx + np + j] = alpha * omega[nx + np + j];
            }
            hz.resize(ph.nnz(), 0.0);
            self.model.point_hessian(&w.z, &weights, &mut hz);
            let hv = &mut values[el];
            hv.clear();
            hv.resize(nv * nv, 0.0);
            if let Some(p) = &self.penalty {
                for &(c, _, inv) in &p.controls {
                    hv[(nx + c) * nv + nx + c] += sigma * p.eps * nd.wq * inv * inv;
                }
            }
            let tder = self.t_deriv(nd);
            // z index -> up to two (v index, coefficient): t depends on t0 and tf
            let map = |i: usize| -> ([(usize, f64); 2], usize) {
                if i < nv {
                    ([(i, 1.0), (0, 0.0)], 1)
                } else {
                    let mut a = [(0, 0.0); 2];
                    for (slot, &(m, d)) in a.iter_mut().zip(&tder) {
                        *slot = (nx + nu + m, d);
                    }
                    (a, tder.len())
                }
            };
            for (&(i, j), &h) in ph.entries.iter().zip(hz.iter()) {
                let (mi, ni) = map(i);
                let (mj, nj) = map(j);
                for &(a, ca) in &mi[..ni] {
                    for &(b, cb) in &mj[..nj] {
                        let v = ca * cb * h;
                        hv[a * nv + b] += v;
                        if i != j {
                            hv[b * nv + a] += v;
                        }
                    }
                }
            }
            if !self.time.alpha.is_empty() {
                // gradient of sum omega_o out_o in v (through A)
                jv.resize(pj.nnz(), 0.0);
                self.model.point_jacobian(&w.z, &mut jv);
                let mut g = vec![0.0; nv];
                for (&(r, c), v) in pj.entries.iter().zip(jv.iter()) {
                    if omega[r] != 0.0 {
                        let (mc, nc) = map(c);
                        for &(a, ca) in &mc[..nc] {
                            g[a] += omega[r] * ca * v;
                        }
                    }
                }
                for a in 0..nv {
                    for b in 0..nv {
                        hv[a * nv + b] += alpha_v[a] * g[b] + g[a] * alpha_v[b];
                    }
                }
            }
        }
        w.hz = hz;
        w.weights = weights;
        w.jac = jv;
        // the endpoint element
        self.eval_endpoint(x, &mut w)?;
        let eh = self.model.endpoint_hessian_pattern();
        let ne = 2 * nx + ns + nq;
        let mut ew = vec![sigma];
        ew.extend((0..l.n_boundary).map(|b| lambda[l.boundary_row(b)]));
        w.ehess.resize(eh.nnz(), 0.0);
        let mut ehv = std::mem::take(&mut w.ehess);
        self.model.endpoint_hessian(&w.e, &ew, &mut ehv);
        let last = values.len() - 1;
        let hv = &mut values[last];
        hv.clear();
        hv.resize(ne * ne, 0.0);
        for (&(i, j), &h) in eh.entries.iter().zip(ehv.iter()) {
            hv[i * ne + j] += h;
            if i != j {
                hv[j * ne + i] += h;
            }
        }
        w.ehess = ehv;
        for (e, v) in values.iter().enumerate() {
            crate::nlp::check_finite(v, |_| {
                if e == last {
                    ("Hessian of the endpoint functions".into(), String::new())
                } else {
                    let nd = &self.nodes[e];
                    (
                        "Hessian of the point functions".into(),
                        format!("at interval {} point {}", nd.k + 1, nd.i),
                    )
                }
            })?;
        }
        Ok(())
    }

    /// Number of collocation points.
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Normalized times in [0, 1] of the collocation points.
    pub fn node_fractions(&self) -> Vec<f64> {
        self.nodes.iter().map(|n| n.frac).collect()
    }

    /// The unscaled quadrature weights (times rho_k) of the collocation points.
    pub fn node_weights(&self) -> Vec<f64> {
        self.nodes.iter().map(|n| n.wq).collect()
    }

    /// Per interval: local LG points, weights, differentiation matrix.
    pub fn interval_data(&self, k: usize) -> (&[f64], &[f64], &[Vec<f64>]) {
        let iv = &self.intervals[k];
        (&iv.tau, &iv.w, &iv.d)
    }

    /// The time at normalized time `frac` for unscaled `x`.
    pub fn time_at(&self, x: &[f64], frac: f64) -> f64 {
        let (t0, tf) = self.ends(x);
        t0 + (tf - t0) * frac
    }

    /// `(t0, tf)` at unscaled `x`.
    pub fn time_span(&self, x: &[f64]) -> (f64, f64) {
        self.ends(x)
    }

    fn node_of_row(&self, k: usize, i: usize) -> Option<&Node> {
        self.nodes.iter().find(|n| n.k == k && n.i == i)
    }
}

/// The scale the transcription divides a variable by: its declared
/// `scale`, else (with `scaling` on) its largest finite bound magnitude
/// when both bounds are finite; `None` when it stays unscaled (1).
pub fn variable_scale(v: &crate::problem::VariableInfo, scaling: bool) -> Option<f64> {
    if v.scale.is_some() {
        return v.scale;
    }
    let m = v.lower.abs().max(v.upper.abs());
    (scaling && v.lower.is_finite() && v.upper.is_finite() && m > 0.0).then_some(m)
}

/// `[lo + b, hi - b]` (an infinite side stays), or the middle of a band
/// narrower than `2 b`; `[lo, hi]` itself without a positive finite `b`
/// (the mesh has none for this constraint) or for an equality.
fn backed_off(lo: f64, hi: f64, b: Option<&f64>) -> (f64, f64) {
    let Some(&b) = b.filter(|b| b.is_finite() && **b > 0.0 && lo < hi) else {
        return (lo, hi);
    };
    let l = if lo.is_finite() { lo + b } else { lo };
    let h = if hi.is_finite() { hi - b } else { hi };
    if l > h {
        let mid = 0.5 * (lo + hi);
        (mid, mid)
    } else {
        (l, h)
    }
}

fn endpoint_indices(l: &Layout) -> Vec<usize> {
    let mut idx = Vec::with_capacity(2 * l.nx + l.ns + l.nq);
    idx.extend((0..l.nx).map(|c| l.state(0, 0, c)));
    idx.extend((0..l.nx).map(|c| l.final_state + c));
    idx.extend((0..l.ns).map(|m| l.static_var(m)));
    idx.extend((0..l.nq).map(|j| l.integral(j)));
    idx
}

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
        let info = self.model.info();
        let at = |k: usize, i: usize| -> String {
            match self.node_of_row(k, i) {
                Some(nd) => format!(
                    "interval {} point {} (normalized time {:.4})",
                    k + 1,
                    i,
                    nd.frac
                ),
                None => String::new(),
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
                format!(
                    "end of interval {} for {}",
                    interval + 1,
                    info.states[component].name
                )
            }
            Some(RowLocation::Integral(j)) => format!("integral {}", info.integrals[j]),
            Some(RowLocation::Boundary(b)) => info.boundary[b].name.clone(),
            None => format!("row {r}"),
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
            None => format!("x[{j}]"),
        }
    }
}

/// Costate estimates from the NLP multipliers (the Gauss pseudospectral
/// costate mapping of Benson et al. and Garg et al., per mesh interval).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Costates {
    /// Times of the LG points.
    pub t: Vec<f64>,
    /// `lambda[i][c]`: costate of state `c` at LG point `i`, as the
    /// sensitivity `d J* / d x(t)` of the objective as written (for
    /// `maximize`, of the maximum).
    pub lambda: Vec<Vec<f64>>,
    /// Costate at `tf` (from the last quadrature row).
    pub lambda_final: Vec<f64>,
    /// The Hamiltonian `sum_q dJ/dq L_q + lambda' f` at the LG points.
    pub hamiltonian: Vec<f64>,
    /// Whether no dynamics, path or integrand function depends on `t`
    /// explicitly (then the Hamiltonian is constant along an optimum).
    pub autonomous: bool,
}

impl Costates {
    /// The mean of the Hamiltonian over the LG points (0 without any).
    pub fn hamiltonian_mean(&self) -> f64 {
        self.hamiltonian.iter().sum::<f64>() / self.hamiltonian.len().max(1) as f64
    }

    /// `(max H - min H) / max(1, |mean H|)`: about 0 for an autonomous optimum.
    pub fn hamiltonian_variation(&self) -> f64 {
        let h = &self.hamiltonian;
        if h.is_empty() {
            return 0.0;
        }
        let (lo, hi) = h
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        (hi - lo) / self.hamiltonian_mean().abs().max(1.0)
    }
}

impl Gpm<'_> {
    /// Costates and Hamiltonian at the LG points from a scaled NLP point and
    /// its constraint multipliers (`L = f + lambda'c`).
    ///
    /// With the defect multipliers `nu[k,i]` and the quadrature-row
    /// multipliers `mu[k]` of the unscaled problem, the stationarity of the
    /// Lagrangian in the LG-point states is a collocation of the costate
    /// equation with `lambda[k,i] = -(nu[k,i] / w_i + mu[k])`, and in `X_f`
    /// it gives `lambda(tf) = -mu[K]`; an integral's multiplier is
    /// `-dJ/dq`.
    pub fn costates(&self, x_scaled: &[f64], lambda_scaled: &[f64]) -> Costates {
        let l = &self.layout;
        let x = self.unscale(x_scaled);
        let lam = self.multipliers_unscaled(lambda_scaled);
        let info = self.model.info();
        let sign = if info.sense == crate::problem::Sense::Maximize {
            -1.0
        } else {
            1.0
        };
        let t_col = l.nx + l.nu + l.ns;
        let autonomous = !self
            .model
            .point_jacobian_pattern()
            .entries
            .iter()
            .any(|&(_, c)| c == t_col);
        let dj_dq: Vec<f64> = (0..l.nq).map(|j| -lam[l.integral_row(j)]).collect();
        let mut out = vec![0.0; info.dims().point_outputs()];
        let mut z = Vec::new();
        let (mut t, mut lambda, mut hamiltonian) = (vec![], vec![], vec![]);
        for nd in &self.nodes {
            let w = self.intervals[nd.k].w[nd.i - 1];
            let lk: Vec<f64> = (0..l.nx)
                .map(|c| -(lam[l.defect_row(nd.k, nd.i, c)] / w + lam[l.quadrature_row(nd.k, c)]))
                .collect();
            self.fill_z(&x, nd, &mut z);
            self.model.point(&z, &mut out);
            let h: f64 = (0..l.nx).map(|c| lk[c] * out[c]).sum::<f64>()
                + (0..l.nq)
                    .map(|j| dj_dq[j] * out[l.nx + l.n_path + j])
                    .sum::<f64>();
            t.push(*z.last().unwrap());
            lambda.push(lk.iter().map(|v| sign * v).collect());
            hamiltonian.push(sign * h);
        }
        let kl = l.intervals() - 1;
        Costates {
            t,
            lambda,
            lambda_final: (0..l.nx)
                .map(|c| -sign * lam[l.quadrature_row(kl, c)])
                .collect(),
            hamiltonian,
            autonomous,
        }
    }
}
