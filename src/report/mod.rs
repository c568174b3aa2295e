//! Outputs a person can look at: the solution as JSON and CSV (at the nodes
//! and on a dense grid of the interpolating polynomials), and SVG plots of
//! the path in the plane, the states and the controls. Every file is
//! written to a temporary name and renamed, so an interrupted run never
//! leaves half a file.

use ocp_core::problem::{OcpModel, VariableInfo};
use ocp_core::solve::OcpSolution;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::Path;

mod plane;
mod plot;

pub use plane::trajectory_svg;
pub use plot::{controls_svg, states_svg};

mod phases;

/// Writes `contents` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or(""),
        std::process::id()
    ));
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// The solution sampled densely: times, states, controls.
pub struct Dense {
    /// Sample times, equally spaced from t0 to tf.
    pub t: Vec<f64>,
    /// The states at each sample.
    pub x: Vec<Vec<f64>>,
    /// The controls at each sample.
    pub u: Vec<Vec<f64>>,
}

/// The solution at `samples` equally spaced times.
pub fn dense(sol: &OcpSolution, samples: usize) -> Dense {
    let tr = &sol.trajectory;
    let n = samples.max(2);
    let t: Vec<f64> = (0..n)
        .map(|k| tr.t0 + (tr.tf - tr.t0) * k as f64 / (n - 1) as f64)
        .collect();
    let x = t.iter().map(|&s| tr.state_at(s)).collect();
    let u = t.iter().map(|&s| tr.control_at(s)).collect();
    Dense { t, x, u }
}

/// `{name: [row[k] for each row]}` for the variables `vars` (column `k` of
/// `rows` belongs to `vars[k]`).
fn columns(vars: &[VariableInfo], rows: &[Vec<f64>]) -> Map<String, Value> {
    vars.iter()
        .enumerate()
        .map(|(k, v)| {
            (
                v.name.clone(),
                json!(rows.iter().map(|r| r[k]).collect::<Vec<_>>()),
            )
        })
        .collect()
}

/// `{name: value}` for the variables `vars`.
fn named(vars: &[VariableInfo], values: &[f64]) -> Map<String, Value> {
    vars.iter()
        .zip(values)
        .map(|(v, x)| (v.name.clone(), json!(x)))
        .collect()
}

/// `solution.json`: values at the nodes and on a dense grid.
pub fn solution_json(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> Value {
    let info = model.info();
    let tr = &sol.trajectory;
    let node_t = tr.node_times();
    let mut node_states = Map::new();
    for (c, v) in info.states.iter().enumerate() {
        let mut vals: Vec<f64> = tr
            .intervals
            .iter()
            .flat_map(|iv| iv.states.iter().map(move |s| s[c]))
            .collect();
        vals.push(tr.final_state[c]);
        node_states.insert(v.name.clone(), json!(vals));
    }
    let mut control_t = Vec::new();
    for iv in &tr.intervals {
        for &tau in &iv.tau[1..] {
            let frac = iv.start + (iv.end - iv.start) * (tau + 1.0) / 2.0;
            control_t.push(tr.t0 + (tr.tf - tr.t0) * frac);
        }
    }
    let mut node_controls = Map::new();
    for (c, v) in info.controls.iter().enumerate() {
        let vals: Vec<f64> = tr
            .intervals
            .iter()
            .flat_map(|iv| iv.controls.iter().map(move |s| s[c]))
            .collect();
        node_controls.insert(v.name.clone(), json!(vals));
    }
    let ds = columns(&info.states, &d.x);
    let dc = columns(&info.controls, &d.u);
    let statics = named(&info.statics, &sol.statics);
    let costates = sol.costates.as_ref().map(|c| {
        json!({"t": c.t, "lambda": columns(&info.states, &c.lambda),
               "lambda_final": named(&info.states, &c.lambda_final),
               "hamiltonian": c.hamiltonian, "autonomous": c.autonomous})
    });
    json!({
        "problem": info.name,
        "status": sol.status.to_string(),
        "objective": sol.objective,
        "statics": statics,
        "t0": tr.t0,
        "tf": tr.tf,
        "mesh": sol.mesh.intervals.iter().map(|iv| json!({"start": iv.start, "end": iv.end, "points": iv.points})).collect::<Vec<_>>(),
        "nodes": {"t": node_t, "states": node_states, "t_controls": control_t, "controls": node_controls},
        "dense": {"t": d.t, "states": ds, "controls": dc},
        "costates": costates,
        "multipliers": sol.multipliers,
        "phases": phases::stitched(model, sol, d).map(|s| phases::json(&s)),
        "trajectory": serde_json::to_value(&sol.trajectory).unwrap_or(Value::Null),
    })
}

/// `solution.csv`: the dense grid, one row per time; for a problem in
/// phases, each phase's samples in its own time by the names the user wrote.
pub fn solution_csv(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> String {
    if let Some(s) = phases::stitched(model, sol, d) {
        return phases::csv(&s);
    }
    let info = model.info();
    let mut s = String::from("t");
    for v in info.states.iter().chain(&info.controls) {
        s.push(',');
        s.push_str(&v.name);
    }
    s.push('\n');
    for k in 0..d.t.len() {
        let _ = write!(s, "{}", d.t[k]);
        for v in d.x[k].iter().chain(&d.u[k]) {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    s
}
