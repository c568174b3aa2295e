//! Where a solve starts: the initial guesses a user can name.

use crate::Error;
pub use ocp_core::observe::PsoReport;
use ocp_core::problem::{time_span, TimeEnd, WarmStart};
use ocp_core::seed::pso::{pso_candidates, PsoSettings};
use ocp_core::seed::{default_guess, spline_guess, InitialGuess};
use ocp_core::transcription::Trajectory;
use ocp_core::OcpModel;
use std::path::{Path, PathBuf};

/// An initial guess of a solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Guess {
    /// The model's `seed` block if it has one, else [`Guess::Linear`].
    #[default]
    Auto,
    /// Straight lines between the boundary values (the model's `guess`
    /// block where it has one).
    Linear,
    /// A clamped cubic between the boundary values.
    Spline,
    /// The model's `seed pso { }` block, with its `rng` replaced when given.
    Pso {
        /// The swarm's random seed in place of the block's `rng`.
        rng: Option<u64>,
    },
    /// A `solution.json` written by an earlier solve (`ocp solve --out`),
    /// on any mesh.
    File(PathBuf),
}

impl Guess {
    /// The guess a command-line word names: `pso`, `linear`, `spline` or a
    /// path ending in `.json`.
    pub fn parse(word: &str, rng: Option<u64>) -> Result<Guess, Error> {
        Ok(match word {
            "linear" => Guess::Linear,
            "spline" => Guess::Spline,
            "pso" => Guess::Pso { rng },
            path if path.ends_with(".json") => Guess::File(path.into()),
            other => return Err(Error::UnknownGuess(other.into())),
        })
    }

    /// This guess with `Auto` replaced by what it stands for on `model`.
    pub fn resolved(&self, model: &dyn OcpModel) -> Guess {
        match self {
            Guess::Auto if model.info().seed.is_some() => Guess::Pso { rng: None },
            Guess::Auto => Guess::Linear,
            g => g.clone(),
        }
    }

    /// The guess's name in summaries: `pso`, `linear`, `spline` or the file.
    pub fn name(&self) -> String {
        match self {
            Guess::Auto => "auto".into(),
            Guess::Linear => "linear".into(),
            Guess::Spline => "spline".into(),
            Guess::Pso { .. } => "pso".into(),
            Guess::File(p) => p.display().to_string(),
        }
    }
}

/// A guess made for a solve, with what the seeder found for it.
pub(crate) struct Seed<'a> {
    /// What it is, in summaries: `pso`, `linear`...
    pub name: String,
    pub guess: InitialGuess<'a>,
    pub pso: Option<PsoReport>,
    /// For a guess from a solution file that starts further along the
    /// file's path: the file's time it starts from.
    pub from: Option<f64>,
}

/// Makes `guess` (not `Auto`) for `model`: one seed, or for a PSO guess
/// with `candidates` above 1 (`None`: the seed block's `candidates`) up to
/// that many, in this order: the best path, the straight-line guess, the
/// best path with the heading held at its default guess (with a `heading`
/// in the seed block), the clamped cubic, then the best paths of further
/// corridors (`pso corridor N`) and the other swarms' best paths (`pso
/// path N`). Different starts end in different local optima: the
/// straight line and the cubic let the SQP push the path off the
/// obstacles its own way, which on obstacle fields is as often the best
/// answer as the swarm's path. A swarm stops at `time_limit` seconds with
/// its best path so far.
pub(crate) fn make<'a>(
    model: &'a dyn OcpModel,
    guess: &Guess,
    time_limit: f64,
    candidates: Option<usize>,
    threads: Option<usize>,
) -> Result<Vec<Seed<'a>>, Error> {
    let plain = |name: &str, guess| Seed {
        name: name.into(),
        guess,
        pso: None,
        from: None,
    };
    let one = |name: &str, guess| vec![plain(name, guess)];
    Ok(match guess.resolved(model) {
        Guess::Linear | Guess::Auto => one("linear", default_guess(model)),
        Guess::Spline => one("spline", spline_guess(model)),
        Guess::Pso { rng } => {
            let spec = model.info().seed.as_ref().ok_or(Error::NoSeedBlock)?;
            let mut ps = PsoSettings::from_spec(spec);
            if let Some(r) = rng {
                ps.rng = r;
            }
            if let Some(k) = candidates {
                ps.candidates = k;
            }
            ps.time_limit = Some(time_limit);
            ps.threads = threads;
            let k = ps.candidates.max(1);
            let mut corridors = pso_candidates(model, &ps)?.into_iter();
            let best = corridors
                .next()
                .ok_or(ocp_core::seed::pso::PsoError::NoPath)?;
            let report = best.report.clone();
            let mut seeds = vec![Seed {
                name: "pso".into(),
                guess: best.guess,
                pso: Some(report.clone()),
                from: None,
            }];
            if k > 1 {
                seeds.push(plain("linear", default_guess(model)));
                if let Some(held) = best.heading_held {
                    seeds.push(Seed {
                        name: "pso, heading held".into(),
                        guess: held,
                        pso: Some(report),
                        from: None,
                    });
                }
                seeds.push(plain("spline", spline_guess(model)));
                // a path in a class met before is another swarm's best
                let mut classes = vec![best.class.clone()];
                let (mut corridor, mut path) = (1, 1);
                for c in corridors {
                    let name = if classes.contains(&c.class) {
                        path += 1;
                        format!("pso path {path}")
                    } else {
                        corridor += 1;
                        classes.push(c.class.clone());
                        format!("pso corridor {corridor}")
                    };
                    seeds.push(Seed {
                        name,
                        guess: c.guess,
                        pso: Some(c.report),
                        from: None,
                    });
                }
                seeds.truncate(k);
            }
            seeds
        }
        Guess::File(path) => {
            let (guess, from) = file_guess(model, &path)?;
            vec![Seed {
                from,
                ..plain(&path.display().to_string(), guess)
            }]
        }
    })
}

/// A guess from a previous `solution.json`: its own interpolating
/// polynomials (its `trajectory`) when it was written for a model with
/// these variables, so a solve on the same mesh starts at the answer's
/// nodes exactly; else its dense samples by name, linearly interpolated
/// in normalized time. Its static variables by name either way.
///
/// When the model's fixed initial states are not the answer's first ones
/// but lie on its path at a later time `ts` (the vehicle has moved on
/// along it), the guess is the answer's remainder from `ts`, on the
/// model's horizon, with a free end time shortened by `ts - t0`: the tail
/// of an optimal path is optimal from where it starts, so the re-plan
/// starts near its answer. `ts` is returned with the guess.
fn file_guess<'a>(
    model: &'a dyn OcpModel,
    path: &Path,
) -> Result<(InitialGuess<'a>, Option<f64>), Error> {
    let bad = |message: String| Error::GuessFile {
        path: path.into(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
    let j: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("it is not valid JSON: {e}")))?;
    let info = model.info();
    let dense = j
        .get("dense")
        .ok_or_else(|| bad("it has no \"dense\" section (write it with ocp solve --out)".into()))?;
    let t: Vec<f64> = serde_json::from_value(dense["t"].clone())
        .map_err(|_| bad("dense.t is not a list of numbers".into()))?;
    if !increasing(&t) {
        return Err(bad(
            "dense.t must increase and have at least two samples".into()
        ));
    }
    let column = |section: &str, name: &str| -> Result<Option<Vec<f64>>, Error> {
        match dense[section].get(name) {
            None => Ok(None),
            Some(v) => {
                let col: Vec<f64> = serde_json::from_value(v.clone())
                    .map_err(|_| bad(format!("dense.{section}.{name} is not a list of numbers")))?;
                if col.len() != t.len() || col.iter().any(|x| !x.is_finite()) {
                    return Err(bad(format!(
                        "dense.{section}.{name} must have {} finite values",
                        t.len()
                    )));
                }
                Ok(Some(col))
            }
        }
    };
    let xs: Vec<Option<Vec<f64>>> = info
        .states
        .iter()
        .map(|v| column("states", &v.name))
        .collect::<Result<_, _>>()?;
    let us: Vec<Option<Vec<f64>>> = info
        .controls
        .iter()
        .map(|v| column("controls", &v.name))
        .collect::<Result<_, _>>()?;
    let base = default_guess(model);
    let mut statics = base.statics.clone();
    for (m, v) in info.statics.iter().enumerate() {
        if let Some(x) = j["statics"].get(&v.name).and_then(|x| x.as_f64()) {
            statics[m] = x.clamp(v.lower, v.upper);
        }
    }
    let (t0, tf) = (t[0], t[t.len() - 1]);
    let shift = shifted_start(model, &t, &xs);
    if let Some(ts) = shift {
        if let TimeEnd::Static(i) = info.time.end {
            let start = time_span(model, &statics).0;
            let v = &info.statics[i];
            statics[i] = (start + tf - ts).clamp(v.lower, v.upper);
        }
    }
    // normalized time on the new horizon to normalized time on the file's
    let from = shift.map_or(0.0, |ts| (ts - t0) / (tf - t0));
    let remap = move |tau: f64| from + tau * (1.0 - from);
    if let Some(traj) = own_trajectory(model, &j) {
        let own = ocp_core::solve::trajectory_guess(traj);
        let guess = match shift {
            None => InitialGuess {
                statics,
                warm: warm_start(model, &j, t0),
                ..own
            },
            Some(ts) => {
                let (f, nodes) = (own.trajectory, node_controls(model, &j));
                let trajectory = move |tau: f64| {
                    let tau = remap(tau);
                    let (x, mut u) = f(tau);
                    if let Some(nodes) = &nodes {
                        nodes.fill(t0 + tau * (tf - t0), &mut u);
                    }
                    (x, u)
                };
                InitialGuess {
                    statics,
                    trajectory: Box::new(trajectory),
                    warm: warm_start(model, &j, ts),
                }
            }
        };
        return Ok((guess, shift));
    }
    let tt = t.clone();
    let at = move |col: &[f64], tau: f64| lerp_at(&tt, col, t0 + tau * (tf - t0));
    let nodes = shift.and_then(|_| node_controls(model, &j));
    let trajectory = move |tau: f64| {
        let (mut x, mut u) = (base.trajectory)(tau);
        let tau = remap(tau);
        for (c, col) in xs.iter().enumerate() {
            if let Some(col) = col {
                x[c] = at(col, tau);
            }
        }
        for (c, col) in us.iter().enumerate() {
            if let Some(col) = col {
                u[c] = at(col, tau);
            }
        }
        if let Some(nodes) = &nodes {
            nodes.fill(t0 + tau * (tf - t0), &mut u);
        }
        (x, u)
    };
    let guess = InitialGuess {
        statics,
        trajectory: Box::new(trajectory),
        warm: None,
    };
    Ok((guess, shift))
}

/// Whether `t` has two samples or more, each above the one before (no NaN).
fn increasing(t: &[f64]) -> bool {
    t.len() >= 2
        && (t.windows(2)).all(|w| w[0].partial_cmp(&w[1]) == Some(std::cmp::Ordering::Less))
}

/// A file's controls at its nodes, by the model's controls.
struct NodeControls {
    t: Vec<f64>,
    /// A column per control of the model, `None` where the file has none.
    columns: Vec<Option<Vec<f64>>>,
}

impl NodeControls {
    /// Writes into `u` each control the file has, linearly interpolated
    /// between its nodes at time `t` (held beyond the first and last).
    fn fill(&self, t: f64, u: &mut [f64]) {
        for (c, col) in self.columns.iter().enumerate() {
            if let Some(col) = col {
                u[c] = lerp_at(&self.t, col, t);
            }
        }
    }
}

/// `col`, sampled at the increasing times `ts` (two or more), linearly
/// interpolated at `t` and held beyond the first and last sample.
fn lerp_at(ts: &[f64], col: &[f64], t: f64) -> f64 {
    let k = ts.partition_point(|&x| x <= t).clamp(1, ts.len() - 1);
    let w = ((t - ts[k - 1]) / (ts[k] - ts[k - 1])).clamp(0.0, 1.0);
    col[k - 1] + w * (col[k] - col[k - 1])
}

/// The file's controls at its nodes, for a guess read between the file's
/// nodes: a bang-bang control's interpolating polynomial swings far past
/// its bounds there, while its node values do not.
fn node_controls(model: &dyn OcpModel, j: &serde_json::Value) -> Option<NodeControls> {
    let nodes = j.get("nodes")?;
    let t: Vec<f64> = serde_json::from_value(nodes.get("t_controls")?.clone()).ok()?;
    let ok = |col: &Vec<f64>| col.len() == t.len() && col.iter().all(|v| v.is_finite());
    if !increasing(&t) {
        return None;
    }
    let columns: Vec<Option<Vec<f64>>> = (model.info().controls.iter())
        .map(|v| {
            let col: Vec<f64> =
                serde_json::from_value(nodes["controls"].get(&v.name)?.clone()).ok()?;
            ok(&col).then_some(col)
        })
        .collect();
    columns
        .iter()
        .any(Option::is_some)
        .then_some(NodeControls { t, columns })
}

/// How near, as a root-mean-square share of each state's range over the
/// path, the model's fixed initial states must lie to the path for the
/// guess to start there: a point the vehicle has reached along its path,
/// not a new start that happens to pass near it.
const ON_PATH: f64 = 0.01;

/// The time `ts` after the path's start at which the path of the dense
/// samples `t`, `xs` (a column per state, `None` where the file has none)
/// passes through the model's fixed initial states, when the path's start
/// does not. `None` for a problem in phases or with a free start, or when
/// the model fixes no initial state the file has.
fn shifted_start(model: &dyn OcpModel, t: &[f64], xs: &[Option<Vec<f64>>]) -> Option<f64> {
    let info = model.info();
    if !info.phases.is_empty() || !matches!(info.time.start, TimeEnd::Fixed(_)) {
        return None;
    }
    // (column, target, scale) of each fixed initial state the file has
    let fixed: Vec<(&[f64], f64, f64)> = (info.initial_fixed.iter().zip(xs))
        .filter_map(|(v, col)| {
            let (v, col) = (v.as_ref()?, col.as_ref()?);
            let (lo, hi) = col
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let range = hi - lo;
            let scale = if range > 1e-9 {
                range
            } else {
                v.abs().max(1.0)
            };
            Some((col.as_slice(), *v, scale))
        })
        .collect();
    if fixed.is_empty() {
        return None;
    }
    // squared distance at sample k plus a share s of the way to k + 1
    let dist2 = |k: usize, s: f64| {
        let sum: f64 = (fixed.iter())
            .map(|(col, v, scale)| ((col[k] + s * (col[k + 1] - col[k]) - v) / scale).powi(2))
            .sum();
        sum / fixed.len() as f64
    };
    if dist2(0, 0.0) <= ON_PATH * ON_PATH {
        return None;
    }
    // the nearest point of each segment between samples, then the best
    let mut best = (f64::INFINITY, 0.0);
    for k in 0..t.len() - 1 {
        let (mut num, mut den) = (0.0, 0.0);
        for (col, v, scale) in &fixed {
            let (a, d) = ((col[k] - v) / scale, (col[k + 1] - col[k]) / scale);
            num -= a * d;
            den += d * d;
        }
        let s = if den > 0.0 {
            (num / den).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d2 = dist2(k, s);
        if d2 < best.0 {
            best = (d2, t[k] + s * (t[k + 1] - t[k]));
        }
    }
    let last = t[t.len() - 1];
    (best.0 <= ON_PATH * ON_PATH && best.1 < last).then_some(best.1)
}

/// The file's `trajectory`, if it is one of this model's: the same counts
/// of states, controls and statics, and each state and control, by name,
/// in the place the model gives it (its first node value is the one the
/// file lists under that name).
fn own_trajectory(model: &dyn OcpModel, j: &serde_json::Value) -> Option<Trajectory> {
    let info = model.info();
    let d = info.dims();
    let mut traj: Trajectory = serde_json::from_value(j.get("trajectory")?.clone()).ok()?;
    traj.validate(d.nx, d.nu, d.ns).ok()?;
    let first = |section: &str, name: &str| j["nodes"][section][name][0].as_f64();
    let iv = &traj.intervals[0];
    let states_match = (info.states.iter().enumerate())
        .all(|(c, v)| first("states", &v.name) == Some(iv.states[0][c]));
    let controls_match = (info.controls.iter().enumerate())
        .all(|(c, v)| first("controls", &v.name) == Some(iv.controls[0][c]));
    if !(states_match && controls_match) {
        return None;
    }
    traj.prepare();
    Some(traj)
}

/// The file's NLP multipliers, the mesh and statics they belong to, if it
/// has them all, for a guess that starts at the file's time `from`.
fn warm_start(model: &dyn OcpModel, j: &serde_json::Value, from: f64) -> Option<WarmStart> {
    let statics = (model.info().statics.iter())
        .map(|v| j["statics"].get(&v.name)?.as_f64())
        .collect::<Option<Vec<f64>>>()?;
    let multipliers: Vec<f64> = serde_json::from_value(j.get("multipliers")?.clone()).ok()?;
    let intervals = (j.get("mesh")?.as_array()?.iter())
        .map(|iv| {
            Some((
                iv["start"].as_f64()?,
                iv["end"].as_f64()?,
                iv["points"].as_u64()? as usize,
            ))
        })
        .collect::<Option<Vec<_>>>()?;
    let finite = multipliers.iter().all(|v| v.is_finite());
    (finite && !multipliers.is_empty()).then_some(WarmStart {
        intervals,
        multipliers,
        statics,
        from,
    })
}
