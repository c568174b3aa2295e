//! A problem in phases reported in each phase's own time: the solve runs
//! every phase on one normalized clock with a copy of its variables
//! (`out.x`), and a person reads `x` against `t`, phase after phase.

use super::Dense;
use ocp_core::solve::OcpSolution;
use ocp_core::OcpModel;

/// A variable as the user wrote it: its name, unit and bounds (its first
/// copy's).
pub struct Column {
    pub name: String,
    pub unit: Option<String>,
    pub bounds: (f64, f64),
}

/// The dense samples of every phase in its own time, phase after phase.
pub struct Stitched {
    /// The phases' names.
    pub names: Vec<String>,
    /// Each sample's phase (an index into `names`) and time.
    pub phase: Vec<usize>,
    pub t: Vec<f64>,
    pub states: Vec<Column>,
    pub controls: Vec<Column>,
    /// Per sample, the value of each column (NaN where the phase has none).
    pub x: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
    /// The times where one phase ends and the next begins.
    pub boundaries: Vec<f64>,
}

/// `None` for a problem in one phase.
pub fn stitched(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> Option<Stitched> {
    let info = model.info();
    if info.phases.is_empty() {
        return None;
    }
    let columns = |pick: &dyn Fn(&ocp_core::problem::PhaseInfo) -> &Vec<(usize, String)>,
                   vars: &[ocp_core::problem::VariableInfo]| {
        let mut out: Vec<(Column, Vec<Option<usize>>)> = Vec::new();
        for (k, p) in info.phases.iter().enumerate() {
            for (i, name) in pick(p) {
                let at = match out.iter().position(|(c, _)| &c.name == name) {
                    Some(at) => at,
                    None => {
                        let v = &vars[*i];
                        out.push((
                            Column {
                                name: name.clone(),
                                unit: v.unit.clone(),
                                bounds: (v.lower, v.upper),
                            },
                            vec![None; info.phases.len()],
                        ));
                        out.len() - 1
                    }
                };
                out[at].1[k] = Some(*i);
            }
        }
        out
    };
    let states = columns(&|p| &p.states, &info.states);
    let controls = columns(&|p| &p.controls, &info.controls);
    let (t0, tf) = (sol.trajectory.t0, sol.trajectory.tf);
    let mut s = Stitched {
        names: info.phases.iter().map(|p| p.name.clone()).collect(),
        phase: Vec::new(),
        t: Vec::new(),
        states: Vec::new(),
        controls: Vec::new(),
        x: Vec::new(),
        u: Vec::new(),
        boundaries: Vec::new(),
    };
    let value = |row: &[f64], at: Option<usize>| at.and_then(|i| row.get(i).copied());
    for (k, p) in info.phases.iter().enumerate() {
        if k > 0 {
            s.boundaries.push(p.time_at(&sol.statics, 0.0));
        }
        for (j, &tau) in d.t.iter().enumerate() {
            let frac = if tf > t0 { (tau - t0) / (tf - t0) } else { 0.0 };
            s.phase.push(k);
            s.t.push(p.time_at(&sol.statics, frac));
            s.x.push(
                states
                    .iter()
                    .map(|(_, at)| value(&d.x[j], at[k]).unwrap_or(f64::NAN))
                    .collect(),
            );
            s.u.push(
                controls
                    .iter()
                    .map(|(_, at)| value(&d.u[j], at[k]).unwrap_or(f64::NAN))
                    .collect(),
            );
        }
    }
    s.states = states.into_iter().map(|(c, _)| c).collect();
    s.controls = controls.into_iter().map(|(c, _)| c).collect();
    Some(s)
}

/// The CSV of a problem in phases: `phase,t,` then the states and controls
/// by the names the user wrote, one row per sample, phase after phase (a
/// name a phase lacks is left empty).
pub fn csv(s: &Stitched) -> String {
    use std::fmt::Write;
    let mut out = String::from("phase,t");
    for c in s.states.iter().chain(&s.controls) {
        out.push(',');
        out.push_str(&c.name);
    }
    out.push('\n');
    for k in 0..s.t.len() {
        let _ = write!(out, "{},{}", s.names[s.phase[k]], s.t[k]);
        for v in s.x[k].iter().chain(&s.u[k]) {
            if v.is_nan() {
                out.push(',');
            } else {
                let _ = write!(out, ",{v}");
            }
        }
        out.push('\n');
    }
    out
}

/// `solution.json`'s `phases` section: per phase its name, start, end and
/// its samples in its own time by the names the user wrote.
pub fn json(s: &Stitched) -> serde_json::Value {
    let per = |k: usize| {
        let rows: Vec<usize> = (0..s.t.len()).filter(|&j| s.phase[j] == k).collect();
        let series =
            |cols: &[Column], vals: &[Vec<f64>]| -> serde_json::Map<String, serde_json::Value> {
                cols.iter()
                    .enumerate()
                    .filter(|(c, _)| rows.iter().any(|&j| !vals[j][*c].is_nan()))
                    .map(|(c, col)| {
                        let v: Vec<f64> = rows.iter().map(|&j| vals[j][c]).collect();
                        (col.name.clone(), serde_json::json!(v))
                    })
                    .collect()
            };
        let t: Vec<f64> = rows.iter().map(|&j| s.t[j]).collect();
        serde_json::json!({
            "name": s.names[k],
            "start": t.first(),
            "end": t.last(),
            "t": t,
            "states": series(&s.states, &s.x),
            "controls": series(&s.controls, &s.u),
        })
    };
    serde_json::Value::Array((0..s.names.len()).map(per).collect())
}
