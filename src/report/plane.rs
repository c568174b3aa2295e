//! The path in the plane, with the obstacles as the model's own path
//! constraints see them.

use super::plot::{esc, label, range, Frame};
use super::Dense;
use ocp_core::problem::OcpModel;
use ocp_core::solve::OcpSolution;
use std::fmt::Write as _;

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
    f.grid(&mut out);
    let dims = info.dims();
    let snapshot = if dims.n_path > 0 {
        shade_obstacles(model, sol, d, &f, (ix, iy), heading, &mut out)
    } else {
        None
    };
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

/// Fills the regions where the path constraints that see the plane fail
/// (for every heading, when the model has one) and outlines them; returns
/// the instant and state they were drawn at when they depend on more than
/// the plane (a moving obstacle, a third coordinate): they are drawn as
/// they are at one instant, where the path's smallest margin is.
fn shade_obstacles(
    model: &dyn OcpModel,
    sol: &OcpSolution,
    d: &Dense,
    f: &Frame,
    (ix, iy): (usize, usize),
    heading: Option<usize>,
    out: &mut String,
) -> Option<(f64, Vec<f64>)> {
    let info = model.info();
    let dims = info.dims();
    let (xr, yr) = (f.xr, f.yr);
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
    let z = point_at(t_draw, &x_draw, &sol.trajectory.control_at(t_draw));
    let snapshot = moving.then(|| (t_draw, x_draw.clone()));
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
    // a column of the grid at a time; the columns go to as many threads as
    // the machine has cores, since the grid's model evaluations (over
    // 10^5 with a heading) cost more than the solve of a re-plan
    let column = |gi: usize, col: &mut [f64]| {
        let mut z = z.clone();
        let mut outv = vec![0.0; dims.point_outputs()];
        z[ix] = xr.0 + gi as f64 / grid as f64 * (xr.1 - xr.0);
        for (gj, v) in col.iter_mut().enumerate() {
            z[iy] = yr.0 + gj as f64 / grid as f64 * (yr.1 - yr.0);
            *v = headings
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
    };
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let per = n.div_ceil(threads.clamp(1, n));
    std::thread::scope(|s| {
        for (k, chunk) in field.chunks_mut(per * n).enumerate() {
            let column = &column;
            s.spawn(move || {
                for (c, col) in chunk.chunks_mut(n).enumerate() {
                    column(k * per + c, col);
                }
            });
        }
    });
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
    snapshot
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
