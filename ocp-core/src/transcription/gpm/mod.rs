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

mod costates;
mod eval;
mod guess;
mod names;
mod nlp;
mod penalty;
mod scaling;

pub use costates::Costates;
use scaling::{row_bounds, variable_bounds};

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

        let (var_scale, xl, xu) = variable_bounds(info, &layout, &mesh, settings);
        let (cl, cu, row_scale) = row_bounds(info, &layout, &mesh, settings);
        let scale_of = |v: &crate::problem::VariableInfo| scaling::scale_of(v, settings);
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

    pub fn model(&self) -> &'m dyn OcpModel {
        self.model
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
