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
    /// Light lines at the ticks, drawn under the data.
    fn grid(&self, out: &mut String) {
        for fx in nice_ticks(self.xr.0, self.xr.1).0 {
            let _ = writeln!(
                out,
                r##"<line x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="#eee"/>"##,
                self.px(fx),
                self.y0,
                self.y0 + self.h
            );
        }
        for fy in nice_ticks(self.yr.0, self.yr.1).0 {
            let _ = writeln!(
                out,
                r##"<line x1="{0:.1}" y1="{1:.1}" x2="{2:.1}" y2="{1:.1}" stroke="#eee"/>"##,
                self.x0,
                self.py(fy),
                self.x0 + self.w
            );
        }
    }
    /// The frame, the tick labels and the axis labels.
    fn axes(&self, out: &mut String, xlabel: &str, ylabel: &str) {
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444"/>"##,
            self.x0, self.y0, self.w, self.h
        );
        let (xt, xstep) = nice_ticks(self.xr.0, self.xr.1);
        for fx in xt {
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle" fill="#444">{}</text>"##,
                self.px(fx),
                self.y0 + self.h + 13.0,
                tick(fx, xstep)
            );
        }
        let (yt, ystep) = nice_ticks(self.yr.0, self.yr.1);
        for fy in yt {
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end" fill="#444">{}</text>"##,
                self.x0 - 4.0,
                self.py(fy) + 3.0,
                tick(fy, ystep)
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

/// Round tick values inside `[lo, hi]`: 4 to 10 multiples of a step of
/// 1, 2 or 5 times a power of ten, and the step.
fn nice_ticks(lo: f64, hi: f64) -> (Vec<f64>, f64) {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return (vec![], 1.0);
    }
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| (hi - lo) / s <= 7.0)
        .unwrap_or(10.0 * mag);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last)
        .map(|k| k as f64 * step)
        // -0 prints as 0
        .map(|v| if v.abs() < 1e-12 * step { 0.0 } else { v })
        .collect();
    (ticks, step)
}

/// A tick label with as many decimals as the step needs.
fn tick(v: f64, step: f64) -> String {
    let big = v.abs().max(step);
    if v != 0.0 && !(1e-3..1e5).contains(&big) {
        return format!("{v:.1e}");
    }
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// The smallest and largest finite values (or 0 and 1 when there are none).
fn span(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() || hi - lo < 1e-12 {
        return range([lo, hi].into_iter());
    }
    (lo, hi)
}

/// The values' range with a margin of 5% on each side.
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
    time: &str,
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
            xr: span(t.iter().copied()),
            yr,
        };
        f.grid(&mut out);
        f.axes(&mut out, time, name);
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
        &format!("{}: states (dashed: bounds)", info.name),
        &label(&info.time.name, &info.time.unit),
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
        &label(&info.time.name, &info.time.unit),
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
    f.grid(&mut out);
    let dims = info.dims();
    let mut snapshot: Option<(f64, Vec<f64>)> = None;
    if dims.n_path > 0 {
        let grid = 120;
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
        // the field: how far the point is outside the constraints that see
        // the plane, at the heading that suits it best (> 0: blocked)
        let rows = plane_rows(model, ix, iy);
        let n = grid + 1;
        let mut field = vec![0.0; n * n];
        for gi in 0..n {
            for gj in 0..n {
                z[ix] = xr.0 + gi as f64 / grid as f64 * (xr.1 - xr.0);
                z[iy] = yr.0 + gj as f64 / grid as f64 * (yr.1 - yr.0);
                field[gi * n + gj] = headings
                    .iter()
                    .map(|&hd| {
                        if let Some(hi) = heading {
                            z[hi] = hd;
                        }
                        model.point(&z, &mut outv);
                        rows.iter()
                            .map(|&p| {
                                let (g, c) = (outv[dims.nx + p], &info.path[p]);
                                (c.lower - g).max(g - c.upper)
                            })
                            .fold(f64::NEG_INFINITY, f64::max)
                    })
                    .fold(f64::INFINITY, f64::min);
            }
        }
        let at = |gi: usize, gj: usize| {
            (
                xr.0 + gi as f64 / grid as f64 * (xr.1 - xr.0),
                yr.0 + gj as f64 / grid as f64 * (yr.1 - yr.0),
            )
        };
        let (fill, outline) = contour(&field, n, 1e-9, at);
        let pt = |(x, y): (f64, f64)| format!("{:.2},{:.2}", f.px(x), f.py(y));
        let _ = write!(
            out,
            r##"<path fill="#f0c0c0" stroke="#f0c0c0" stroke-width="0.4" d=""##
        );
        for poly in &fill {
            let pts: Vec<String> = poly.iter().map(|&q| pt(q)).collect();
            let _ = write!(out, "M{}Z", pts.join("L"));
        }
        let _ = writeln!(out, r##""/>"##);
        let _ = write!(
            out,
            r##"<path fill="none" stroke="#b04040" stroke-width="1.2" d=""##
        );
        for (p, q) in &outline {
            let _ = write!(out, "M{}L{}", pt(*p), pt(*q));
        }
        let _ = writeln!(out, r##""/>"##);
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
    let obstacles = match &snapshot {
        None if heading.is_some() => {
            "where the path constraints fail for every heading".to_string()
        }
        None => "where the path constraints fail".to_string(),
        Some((t, x)) => {
            let _ = writeln!(
                out,
                r##"<circle cx="{:.2}" cy="{:.2}" r="6" fill="none" stroke="#b02020" stroke-width="1.5"/>"##,
                f.px(x[ix]),
                f.py(x[iy])
            );
            format!(
                "path constraints failing at t = {t:.4} (the closest approach; ring: the vehicle then)"
            )
        }
    };
    let y = height - 14.0;
    let mut items = vec![(
        r##"<line x1="0" y1="0" x2="16" y2="0" stroke="#1f5fbf" stroke-width="2"/><circle cx="8" cy="0" r="2" fill="#1f5fbf"/>"##,
        "path, collocation nodes".to_string(),
    )];
    if heading.is_some() {
        items.push((
            r##"<line x1="4" y1="4" x2="12" y2="-4" stroke="#222" stroke-width="1.2"/>"##,
            "heading".to_string(),
        ));
    }
    if dims.n_path > 0 {
        items.push((
            r##"<rect x="0" y="-5" width="16" height="10" fill="#f0c0c0" stroke="#b04040"/>"##,
            obstacles,
        ));
    }
    let mut x = 60.0;
    for (symbol, text) in items {
        let _ = writeln!(
            out,
            r##"<g transform="translate({x:.0},{y:.0})">{symbol}<text x="22" y="4" font-size="10" fill="#333">{}</text></g>"##,
            esc(&text)
        );
        x += 32.0 + 5.6 * text.chars().count() as f64;
    }
    out.push_str("</svg>\n");
    Some(out)
}

/// The path-constraint rows that depend on the plane's states `ix`, `iy`
/// (by the model's Jacobian pattern): only those can be drawn in the plane.
fn plane_rows(model: &dyn OcpModel, ix: usize, iy: usize) -> Vec<usize> {
    let nx = model.info().states.len();
    let np = model.info().path.len();
    let mut rows: Vec<usize> = model
        .point_jacobian_pattern()
        .entries
        .iter()
        .filter(|&&(r, c)| (nx..nx + np).contains(&r) && (c == ix || c == iy))
        .map(|&(r, _)| r - nx)
        .collect();
    rows.sort_unstable();
    rows.dedup();
    rows
}

/// Marching squares on a field sampled on an `n x n` grid (`field[i * n +
/// j]` at `at(i, j)`): the polygons of the region above `level`, one or
/// two per cell, and the segments of its boundary, both with the crossing
/// points interpolated linearly along the cells' edges.
#[allow(clippy::type_complexity)]
fn contour(
    field: &[f64],
    n: usize,
    level: f64,
    at: impl Fn(usize, usize) -> (f64, f64),
) -> (Vec<Vec<(f64, f64)>>, Vec<((f64, f64), (f64, f64))>) {
    let (mut fill, mut outline) = (Vec::new(), Vec::new());
    for i in 0..n.saturating_sub(1) {
        for j in 0..n.saturating_sub(1) {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let v: Vec<f64> = corners
                .iter()
                .map(|&(a, b)| field[a * n + b] - level)
                .collect();
            if v.iter().all(|&x| x <= 0.0 || x.is_nan()) {
                continue;
            }
            let (mut poly, mut cross) = (Vec::new(), Vec::new());
            for k in 0..4 {
                let (a, b) = (k, (k + 1) % 4);
                let (pa, pb) = (
                    at(corners[a].0, corners[a].1),
                    at(corners[b].0, corners[b].1),
                );
                if v[a] > 0.0 {
                    poly.push(pa);
                }
                if (v[a] > 0.0) != (v[b] > 0.0) && v[a].is_finite() && v[b].is_finite() {
                    let w = v[a] / (v[a] - v[b]);
                    let q = (pa.0 + w * (pb.0 - pa.0), pa.1 + w * (pb.1 - pa.1));
                    poly.push(q);
                    cross.push(q);
                }
            }
            if poly.len() >= 3 {
                fill.push(poly);
            }
            for pair in cross.chunks_exact(2) {
                outline.push((pair[0], pair[1]));
            }
        }
    }
    (fill, outline)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside_the_range() {
        // a new user's control plot ran from -0.79 to 16.58 in steps of 4.34
        let (t, step) = nice_ticks(0.0, 16.58);
        assert_eq!(step, 5.0);
        assert_eq!(t, vec![0.0, 5.0, 10.0, 15.0]);
        let (t, step) = nice_ticks(-0.079, 0.0413);
        assert_eq!(step, 0.02);
        assert_eq!(t.first(), Some(&-0.06));
        assert_eq!(t.last(), Some(&0.04));
        assert_eq!(tick(0.04, step), "0.04");
        assert_eq!(tick(-0.06000000000000001, step), "-0.06");
        let (t, _) = nice_ticks(53.0, 54.2);
        assert!(
            t.len() >= 3 && t.iter().all(|v| (53.0..=54.2).contains(v)),
            "{t:?}"
        );
        assert!(nice_ticks(1.0, 1.0).0.is_empty());
        assert!(nice_ticks(f64::NAN, 1.0).0.is_empty());
    }

    #[test]
    fn only_path_constraints_on_the_plane_are_drawn_in_it() {
        let text = "time t in [0, 1];\nstates { x; y; v; }\ncontrols { u; }\ndynamics { der(x) = v; der(y) = v; der(v) = u; }\npath { disc: (x - 5)^2 + y^2 >= 1; thrust: u^2 <= 2; speed: v <= 3; wall: x + y <= 30; }\nminimize integral(u^2);\n";
        let c = ocp_dsl::compile_str("rows.ocp", text, &[]).unwrap();
        assert_eq!(plane_rows(&c.model, 0, 1), vec![0, 3]);
    }

    #[test]
    fn marching_squares_outline_a_disc() {
        // 1 - r^2 on [-2, 2]^2: the boundary is the unit circle
        let n = 41;
        let at = |i: usize, j: usize| (-2.0 + 0.1 * i as f64, -2.0 + 0.1 * j as f64);
        let field: Vec<f64> = (0..n * n)
            .map(|k| {
                let (x, y) = at(k / n, k % n);
                1.0 - x * x - y * y
            })
            .collect();
        let (fill, outline) = contour(&field, n, 0.0, at);
        assert!(!outline.is_empty());
        for (p, q) in &outline {
            for (x, y) in [p, q] {
                let r = (x * x + y * y).sqrt();
                assert!((r - 1.0).abs() < 0.01, "r = {r}");
            }
        }
        // the filled area is about pi
        let area: f64 = fill
            .iter()
            .map(|poly| {
                let k = poly.len();
                0.5 * (0..k)
                    .map(|i| {
                        let (a, b) = (poly[i], poly[(i + 1) % k]);
                        a.0 * b.1 - b.0 * a.1
                    })
                    .sum::<f64>()
                    .abs()
            })
            .sum();
        assert!((area - std::f64::consts::PI).abs() < 0.02, "area {area}");
    }
}
