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
        "trajectory": serde_json::to_value(&sol.trajectory).unwrap_or(Value::Null),
    })
}

/// `solution.csv`: the dense grid, one row per time.
pub fn solution_csv(model: &dyn OcpModel, d: &Dense) -> String {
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

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xr: (f64, f64),
    yr: (f64, f64),
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.x0 + (x - self.xr.0) / (self.xr.1 - self.xr.0) * self.w
    }
    fn py(&self, y: f64) -> f64 {
        self.y0 + self.h - (y - self.yr.0) / (self.yr.1 - self.yr.0) * self.h
    }
    fn axes(&self, out: &mut String, xlabel: &str, ylabel: &str) {
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444"/>"##,
            self.x0, self.y0, self.w, self.h
        );
        for k in 0..=4 {
            let fx = self.xr.0 + (self.xr.1 - self.xr.0) * k as f64 / 4.0;
            let fy = self.yr.0 + (self.yr.1 - self.yr.0) * k as f64 / 4.0;
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle" fill="#444">{}</text>"##,
                self.px(fx),
                self.y0 + self.h + 13.0,
                tick(fx)
            );
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end" fill="#444">{}</text>"##,
                self.x0 - 4.0,
                self.py(fy) + 3.0,
                tick(fy)
            );
        }
        let _ = writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            self.x0 + self.w / 2.0,
            self.y0 + self.h + 27.0,
            esc(xlabel)
        );
        let _ = writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="start">{}</text>"##,
            self.x0,
            self.y0 - 5.0,
            esc(ylabel)
        );
    }
    fn polyline(
        &self,
        out: &mut String,
        xs: &[f64],
        ys: &[f64],
        color: &str,
        width: f64,
        dash: &str,
    ) {
        let pts: Vec<String> = xs
            .iter()
            .zip(ys)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(&a, &b)| format!("{:.2},{:.2}", self.px(a), self.py(b)))
            .collect();
        let _ = writeln!(
            out,
            r##"<polyline points="{}" fill="none" stroke="{color}" stroke-width="{width}" stroke-dasharray="{dash}"/>"##,
            pts.join(" ")
        );
    }
}

fn tick(v: f64) -> String {
    if v == 0.0 || (v.abs() >= 0.01 && v.abs() < 1e4) {
        format!("{}", (v * 100.0).round() / 100.0)
    } else {
        format!("{v:.1e}")
    }
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Time histories in a grid of small panels; `bounds` draws each variable's
/// finite bounds as dashed lines.
fn panels(
    title: &str,
    t: &[f64],
    names: &[String],
    series: &[Vec<f64>],
    bounds: &[(f64, f64)],
) -> String {
    let cols = if names.len() > 3 { 2 } else { 1 };
    let rows = names.len().div_ceil(cols).max(1);
    let (pw, ph) = (360.0, 170.0);
    let width = 70.0 + cols as f64 * (pw + 70.0);
    let height = 40.0 + rows as f64 * (ph + 60.0);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"##
    );
    let _ = writeln!(out, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = writeln!(
        out,
        r##"<text x="10" y="20" font-size="14">{}</text>"##,
        esc(title)
    );
    for (k, name) in names.iter().enumerate() {
        let (r, c) = (k / cols, k % cols);
        let (lo, hi) = bounds
            .get(k)
            .copied()
            .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        let extra = [lo, hi].into_iter().filter(|v| v.is_finite());
        let yr = range(series[k].iter().copied().chain(extra));
        let f = Frame {
            x0: 70.0 + c as f64 * (pw + 70.0),
            y0: 50.0 + r as f64 * (ph + 60.0),
            w: pw,
            h: ph,
            xr: range(t.iter().copied()),
            yr,
        };
        f.axes(&mut out, "t", name);
        for b in [lo, hi] {
            if b.is_finite() {
                f.polyline(&mut out, &[f.xr.0, f.xr.1], &[b, b], "#c33", 1.0, "4 3");
            }
        }
        f.polyline(&mut out, t, &series[k], "#1f5fbf", 1.6, "none");
    }
    out.push_str("</svg>\n");
    out
}

/// The states against time, a panel each.
pub fn states_svg(model: &dyn OcpModel, d: &Dense) -> String {
    let info = model.info();
    let names: Vec<String> = info
        .states
        .iter()
        .map(|v| label(&v.name, &v.unit))
        .collect();
    let series: Vec<Vec<f64>> = (0..names.len())
        .map(|c| d.x.iter().map(|x| x[c]).collect())
        .collect();
    let bounds: Vec<(f64, f64)> = info.states.iter().map(|v| (v.lower, v.upper)).collect();
    panels(
        &format!("{}: states", info.name),
        &d.t,
        &names,
        &series,
        &bounds,
    )
}

/// The controls against time with their bounds, a panel each.
pub fn controls_svg(model: &dyn OcpModel, d: &Dense) -> String {
    let info = model.info();
    let names: Vec<String> = info
        .controls
        .iter()
        .map(|v| label(&v.name, &v.unit))
        .collect();
    let series: Vec<Vec<f64>> = (0..names.len())
        .map(|c| d.u.iter().map(|u| u[c]).collect())
        .collect();
    let bounds: Vec<(f64, f64)> = info.controls.iter().map(|v| (v.lower, v.upper)).collect();
    panels(
        &format!("{}: controls (dashed: bounds)", info.name),
        &d.t,
        &names,
        &series,
        &bounds,
    )
}

fn label(name: &str, unit: &Option<String>) -> String {
    match unit {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
}

/// Whether some path constraint depends on an input of the point
/// functions other than the plane's two states and the heading state
/// (another state, a control, or time; static variables are constant
/// along the path), by the model's Jacobian pattern.
fn path_depends_on_more_than(
    model: &dyn OcpModel,
    ix: usize,
    iy: usize,
    heading: Option<usize>,
) -> bool {
    let d = model.info().dims();
    let (nx, nu, ns) = (d.nx, d.nu, d.ns);
    let statics = nx + nu..nx + nu + ns;
    model
        .point_jacobian_pattern()
        .entries
        .iter()
        .any(|&(r, c)| {
            (nx..nx + d.n_path).contains(&r)
                && c != ix
                && c != iy
                && Some(c) != heading
                && !statics.contains(&c)
        })
}

/// The path in the plane (the seed's `plane` states, else the first two
/// states), with the regions where the model's path constraints fail for
/// every heading shaded (the obstacles, as the constraints see them; at
/// the closest approach when they depend on more than the plane), and
/// the heading drawn along the path.
pub fn trajectory_svg(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> Option<String> {
    let info = model.info();
    let (plane, heading) = match &info.seed {
        Some(s) if s.plane.len() >= 2 => ((s.plane[0], s.plane[1]), s.heading),
        _ if info.states.len() >= 2 => ((0, 1), None),
        _ => return None,
    };
    let (ix, iy) = plane;
    let (vx, vy) = (&info.states[ix], &info.states[iy]);
    let xs: Vec<f64> = d.x.iter().map(|x| x[ix]).collect();
    let ys: Vec<f64> = d.x.iter().map(|x| x[iy]).collect();
    let finite = |v: &ocp_core::problem::VariableInfo| v.lower.is_finite() && v.upper.is_finite();
    let xr = if finite(vx) {
        (vx.lower, vx.upper)
    } else {
        range(xs.iter().copied())
    };
    let yr = if finite(vy) {
        (vy.lower, vy.upper)
    } else {
        range(ys.iter().copied())
    };
    let side = 560.0;
    let aspect = (yr.1 - yr.0) / (xr.1 - xr.0);
    let (w, h) = if aspect <= 1.0 {
        (side, side * aspect.max(0.2))
    } else {
        (side / aspect.min(5.0), side)
    };
    let f = Frame {
        x0: 60.0,
        y0: 40.0,
        w,
        h,
        xr,
        yr,
    };
    let mut out = String::new();
    let (width, height) = (w + 100.0, h + 90.0);
    let _ = writeln!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"##
    );
    let _ = writeln!(out, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let statics: Vec<String> = info
        .statics
        .iter()
        .zip(&sol.statics)
        .map(|(v, x)| format!("{} = {x:.4}", v.name))
        .collect();
    let _ = writeln!(
        out,
        r##"<text x="10" y="20" font-size="14">{}: {} ({})</text>"##,
        esc(&info.name),
        esc(&statics.join(", ")),
        sol.status
    );
    // obstacles: grid cells where some path constraint fails at every
    // heading. Constraints that also depend on time or on other states and
    // controls (a moving obstacle, a third coordinate) are drawn as they are
    // at one instant: where the path's smallest margin is.
    let dims = info.dims();
    let mut snapshot: Option<(f64, Vec<f64>)> = None;
    if dims.n_path > 0 {
        let grid = 140;
        let mut outv = vec![0.0; dims.point_outputs()];
        let point_at = |t: f64, x: &[f64], u: &[f64]| {
            let mut z = x.to_vec();
            z.extend_from_slice(u);
            z.extend_from_slice(&sol.statics);
            z.push(t);
            z
        };
        let mut t_draw = 0.5 * (sol.trajectory.t0 + sol.trajectory.tf);
        let moving = path_depends_on_more_than(model, ix, iy, heading);
        if moving {
            let mut worst = f64::INFINITY;
            for ((t, x), u) in d.t.iter().zip(&d.x).zip(&d.u) {
                model.point(&point_at(*t, x, u), &mut outv);
                for (p, c) in info.path.iter().enumerate() {
                    let g = outv[dims.nx + p];
                    let margin = (g - c.lower).min(c.upper - g);
                    if margin < worst {
                        (worst, t_draw) = (margin, *t);
                    }
                }
            }
        }
        let x_draw = sol.trajectory.state_at(t_draw);
        let mut z = point_at(t_draw, &x_draw, &sol.trajectory.control_at(t_draw));
        if moving {
            snapshot = Some((t_draw, x_draw));
        }
        let headings: Vec<f64> = match heading {
            Some(_) => (0..8)
                .map(|k| -std::f64::consts::PI + k as f64 * std::f64::consts::PI / 4.0)
                .collect(),
            None => vec![f64::NAN],
        };
        let (cw, ch) = (w / grid as f64, h / grid as f64);
        let _ = writeln!(out, r##"<g fill="#e8a0a0" stroke="none">"##);
        for gi in 0..grid {
            for gj in 0..grid {
                let px = xr.0 + (gi as f64 + 0.5) / grid as f64 * (xr.1 - xr.0);
                let py = yr.0 + (gj as f64 + 0.5) / grid as f64 * (yr.1 - yr.0);
                z[ix] = px;
                z[iy] = py;
                let blocked = headings.iter().all(|&hd| {
                    if let Some(hi) = heading {
                        z[hi] = hd;
                    }
                    model.point(&z, &mut outv);
                    info.path.iter().enumerate().any(|(p, c)| {
                        let g = outv[dims.nx + p];
                        g < c.lower - 1e-9 || g > c.upper + 1e-9
                    })
                });
                if blocked {
                    let _ = writeln!(
                        out,
                        r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}"/>"##,
                        f.px(px) - cw / 2.0,
                        f.py(py) - ch / 2.0,
                        cw + 0.3,
                        ch + 0.3
                    );
                }
            }
        }
        let _ = writeln!(out, "</g>");
    }
    f.axes(
        &mut out,
        &label(&vx.name, &vx.unit),
        &label(&vy.name, &vy.unit),
    );
    f.polyline(&mut out, &xs, &ys, "#1f5fbf", 2.0, "none");
    // nodes and heading arrows
    let tr = &sol.trajectory;
    for (k, t) in tr.node_times().iter().enumerate() {
        let x = tr.state_at(*t);
        let _ = writeln!(
            out,
            r##"<circle cx="{:.2}" cy="{:.2}" r="2" fill="#1f5fbf"/>"##,
            f.px(x[ix]),
            f.py(x[iy])
        );
        if let (Some(hi), true) = (heading, k % 5 == 0) {
            let len = 0.04 * (xr.1 - xr.0);
            let (ex, ey) = (x[ix] + len * x[hi].cos(), x[iy] + len * x[hi].sin());
            let _ = writeln!(
                out,
                r##"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="#222" stroke-width="1.2"/>"##,
                f.px(x[ix]),
                f.py(x[iy]),
                f.px(ex),
                f.py(ey)
            );
        }
    }
    let caption = match &snapshot {
        None => "shaded: where a path constraint fails for every heading; dots: collocation nodes; ticks: heading".to_string(),
        Some((t, x)) => {
            let _ = writeln!(
                out,
                r##"<circle cx="{:.2}" cy="{:.2}" r="6" fill="none" stroke="#b02020" stroke-width="1.5"/>"##,
                f.px(x[ix]),
                f.py(x[iy])
            );
            format!(
                "shaded: path constraints failing at t = {t:.4} (closest approach; they depend on more than {}, {}), ring: the vehicle then",
                vx.name, vy.name
            )
        }
    };
    let _ = writeln!(
        out,
        r##"<text x="60" y="{:.0}" font-size="10" fill="#844">{}</text>"##,
        height - 8.0,
        esc(&caption)
    );
    out.push_str("</svg>\n");
    Some(out)
}
