//! Time histories: a grid of panels with round ticks and the bounds dashed.

use super::Dense;
use ocp_core::problem::OcpModel;
use ocp_core::solve::OcpSolution;
use std::fmt::Write as _;

pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub(super) struct Frame {
    pub x0: f64,
    pub y0: f64,
    pub w: f64,
    pub h: f64,
    pub xr: (f64, f64),
    pub yr: (f64, f64),
}

impl Frame {
    pub fn px(&self, x: f64) -> f64 {
        self.x0 + (x - self.xr.0) / (self.xr.1 - self.xr.0) * self.w
    }
    pub fn py(&self, y: f64) -> f64 {
        self.y0 + self.h - (y - self.yr.0) / (self.yr.1 - self.yr.0) * self.h
    }
    /// Light lines at the ticks, drawn under the data.
    pub fn grid(&self, out: &mut String) {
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
    pub fn axes(&self, out: &mut String, xlabel: &str, ylabel: &str) {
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
    pub fn polyline(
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
pub(super) fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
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
/// finite bounds as dashed lines, `marks` the phase boundaries as grey ones.
fn panels(
    title: &str,
    time: &str,
    t: &[f64],
    names: &[String],
    series: &[Vec<f64>],
    bounds: &[(f64, f64)],
    marks: &[f64],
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
        for &m in marks {
            f.polyline(&mut out, &[m, m], &[f.yr.0, f.yr.1], "#888", 1.0, "2 3");
        }
        f.polyline(&mut out, t, &series[k], "#1f5fbf", 1.6, "none");
    }
    out.push_str("</svg>\n");
    out
}

/// The states against time, a panel each; a problem in phases in each
/// phase's own time, the boundaries marked.
pub fn states_svg(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> String {
    history(model, sol, d, true)
}

/// The controls against time with their bounds, a panel each.
pub fn controls_svg(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense) -> String {
    history(model, sol, d, false)
}

fn history(model: &dyn OcpModel, sol: &OcpSolution, d: &Dense, states: bool) -> String {
    let info = model.info();
    let what = if states { "states" } else { "controls" };
    let title = format!("{}: {what} (dashed: bounds)", info.name);
    if let Some(s) = super::phases::stitched(model, sol, d) {
        let (cols, vals) = if states {
            (&s.states, &s.x)
        } else {
            (&s.controls, &s.u)
        };
        let names: Vec<String> = cols.iter().map(|c| label(&c.name, &c.unit)).collect();
        let series: Vec<Vec<f64>> = (0..cols.len())
            .map(|c| vals.iter().map(|r| r[c]).collect())
            .collect();
        let bounds: Vec<(f64, f64)> = cols.iter().map(|c| c.bounds).collect();
        return panels(
            &format!(
                "{title}; phases {} (dotted: their boundaries)",
                s.names.join(", ")
            ),
            &info.time.name,
            &s.t,
            &names,
            &series,
            &bounds,
            &s.boundaries,
        );
    }
    let vars = if states { &info.states } else { &info.controls };
    let rows = if states { &d.x } else { &d.u };
    let names: Vec<String> = vars.iter().map(|v| label(&v.name, &v.unit)).collect();
    let series: Vec<Vec<f64>> = (0..names.len())
        .map(|c| rows.iter().map(|x| x[c]).collect())
        .collect();
    let bounds: Vec<(f64, f64)> = vars.iter().map(|v| (v.lower, v.upper)).collect();
    panels(
        &title,
        &label(&info.time.name, &info.time.unit),
        &d.t,
        &names,
        &series,
        &bounds,
        &[],
    )
}

pub(super) fn label(name: &str, unit: &Option<String>) -> String {
    match unit {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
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
}
