//! The PSO seeder (language reference, section 1.15): particle swarm
//! pre-planning of a path in the model's `plane` states, scored by its
//! length plus a penalty on the model's own path constraints, fitted by a
//! cubic spline in arc length and sampled as the initial guess. It knows
//! nothing of obstacles: whatever the path constraints say is what it avoids.

use super::corridor::{BlockMap, Class};
use super::path::{PathSamples, PathSpline};
use super::{default_guess, InitialGuess};
use crate::observe::PsoReport;
use crate::problem::{OcpModel, ProblemInfo, SeedLeg, SeedSpec, TimeEnd};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

mod phases;
use phases::{chain_phase, phased_seed};

pub use crate::problem::PsoSettings;

impl PsoSettings {
    /// The settings of a model's `seed pso { }` block.
    pub fn from_spec(spec: &SeedSpec) -> PsoSettings {
        spec.pso.clone()
    }

    /// Sets a numeric key of `seed pso { }` (the language reference,
    /// section 1.15); `false` for a key that is not one of them. Values are
    /// the resolver's to check.
    pub fn set(&mut self, key: &str, v: f64) -> bool {
        match key {
            "waypoints" => self.waypoints = v as usize,
            "particles" => self.particles = v as usize,
            "iterations" => self.iterations = v as usize,
            "rng" => self.rng = v as u64,
            "inertia_start" => self.inertia_start = v,
            "inertia_end" => self.inertia_end = v,
            "c1" => self.c1 = v,
            "c2" => self.c2 = v,
            "penalty" => self.penalty = v,
            "speed" => self.speed = Some(v),
            "candidates" => self.candidates = v as usize,
            _ => return false,
        }
        true
    }
}

/// A setup error of the seeder.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PsoError {
    /// The model has no `seed pso { }` block.
    #[error("PSO seed: the model has no seed block")]
    NoSeedBlock,
    /// The plane must be 2 or 3 states.
    #[error("PSO seed: plane needs 2 or 3 states, found {found}")]
    PlaneDimension {
        /// How many the block names.
        found: usize,
    },
    /// A plane state is free at an end, so there is no start or goal.
    #[error("PSO seed: plane state '{state}' must be fixed at both ends")]
    PlaneEndsFree {
        /// Its name.
        state: String,
    },
    /// A plane state is unbounded, so the swarm has no box to search.
    #[error("PSO seed: plane state '{state}' needs finite bounds")]
    PlaneUnbounded {
        /// Its name.
        state: String,
    },
    /// A free horizon and no `speed` to turn a length into a time.
    #[error("PSO seed: a free time horizon needs 'speed'")]
    NoSpeed,
    /// A swarm's thread panicked.
    #[error("PSO seed: a swarm's thread failed")]
    Thread,
    /// No swarm found a path.
    #[error("PSO seed: the swarm produced no path")]
    NoPath,
    /// Corridors are classed in one plane: a problem in phases has one
    /// plane per phase.
    #[error("PSO seed: corridor classes are not made for a problem in phases")]
    Phases,
}

/// splitmix64: small, fast, deterministic.
pub struct Rng(u64);

impl Rng {
    /// The generator started from `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next number, uniform in [0, 1).
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The seeded guess, with what the swarm found.
pub struct PsoSeed<'a> {
    /// The initial guess along the best path.
    pub guess: InitialGuess<'a>,
    /// The best path's waypoints (start, interior, end).
    pub waypoints: Vec<Vec<f64>>,
    /// The same path with the heading left at the model's default guess
    /// instead of along the path (for a seed block with a `heading`): a
    /// vehicle that can move sideways may be faster not facing its way.
    pub heading_held: Option<InitialGuess<'a>>,
    /// Its corridor: the winding number around each blocked region (empty
    /// when only one candidate was asked for).
    pub class: Class,
    /// The best path's length, violation and fitness, and the swarms' time.
    pub report: PsoReport,
}

/// The fitness's working storage, one per swarm.
#[derive(Default)]
struct FitScratch {
    path: PathSamples,
    zs: Vec<f64>,
    out: Vec<f64>,
    statics: Vec<f64>,
}

/// Path samples evaluated together by the fitness before it checks its cutoff.
const FITNESS_CHUNK: usize = 16;

/// A particle's fitness: (fitness, path length, mean violation).
type Fitness = (f64, f64, f64);

/// Where a swarm ended: its best path and each particle's best.
struct SwarmEnd {
    best: (Vec<f64>, Fitness),
    personal: Vec<(Vec<f64>, Fitness)>,
}

/// What one search plans: a path in `plane` from `start` to `end`, for
/// the whole horizon or for one phase of a problem written in phases.
struct Leg {
    plane: Vec<usize>,
    heading: Option<usize>,
    start: Vec<f64>,
    end: Vec<f64>,
    /// The heading at the start and the end, where fixed.
    heading_ends: (Option<f64>, Option<f64>),
    /// The phase whose duration the path's length sets (`None`: the
    /// problem's horizon).
    phase: Option<usize>,
}

impl Leg {
    /// The seed block of a problem in one phase.
    fn whole(info: &ProblemInfo, spec: &SeedSpec) -> Result<Leg, PsoError> {
        let (mut start, mut end) = (vec![], vec![]);
        for &i in &spec.plane {
            let (Some(a), Some(b)) = (info.initial_fixed[i], info.final_fixed[i]) else {
                return Err(PsoError::PlaneEndsFree {
                    state: info.states[i].name.clone(),
                });
            };
            start.push(a);
            end.push(b);
        }
        let heading_ends = match spec.heading {
            Some(h) => (info.initial_fixed[h], info.final_fixed[h]),
            None => (None, None),
        };
        Ok(Leg {
            plane: spec.plane.clone(),
            heading: spec.heading,
            start,
            end,
            heading_ends,
            phase: None,
        })
    }

    /// One phase's leg.
    fn of_phase(leg: &SeedLeg) -> Leg {
        Leg {
            plane: leg.plane.clone(),
            heading: leg.heading,
            start: leg.start.clone(),
            end: leg.end.clone(),
            heading_ends: leg.heading_ends,
            phase: Some(leg.phase),
        }
    }
}

/// What the swarms search over, set up once from the model and the seed
/// block: the plane, its box, the fixed ends and the other variables'
/// default guess at the fitness samples.
struct Swarm<'a> {
    model: &'a dyn OcpModel,
    settings: PsoSettings,
    /// The model's default guess, for the other states and controls, with
    /// the static variables the earlier phases' paths set.
    base: InitialGuess<'a>,
    /// The default guess's static variables, whose phase durations a phase
    /// without a path keeps.
    defaults_statics: Vec<f64>,
    plane: Vec<usize>,
    heading: Option<usize>,
    heading_ends: (Option<f64>, Option<f64>),
    phase: Option<usize>,
    /// Per path constraint, whether the fitness counts it: in a phase, the
    /// constraints that depend on the phase's plane or heading (the other
    /// phases' sit at their default guess, the same for every particle).
    counted: Vec<bool>,
    start: Vec<f64>,
    end: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    range: Vec<f64>,
    /// The largest side of the box, which scales the violation.
    scale: f64,
    /// Fixed end directions of a 2-D path with a heading fixed at both ends.
    end_dirs: Option<(Vec<f64>, Vec<f64>)>,
    /// Free interior waypoints.
    w: usize,
    samples: usize,
    /// The default guess at the fitness samples.
    defaults: Vec<(Vec<f64>, Vec<f64>)>,
    /// The default guess's horizon.
    t0: f64,
    tf0: f64,
}

impl<'a> Swarm<'a> {
    fn try_new(model: &'a dyn OcpModel, settings: &PsoSettings) -> Result<Self, PsoError> {
        let info = model.info();
        let spec = info.seed.as_ref().ok_or(PsoError::NoSeedBlock)?;
        let leg = Leg::whole(info, spec)?;
        let base = default_guess(model);
        let defaults_statics = base.statics.clone();
        Self::for_leg(model, settings, leg, base, defaults_statics)
    }

    /// The swarms of `leg`, the other variables at `base`; `defaults_statics`
    /// are the default guess's static variables.
    fn for_leg(
        model: &'a dyn OcpModel,
        settings: &PsoSettings,
        leg: Leg,
        base: InitialGuess<'a>,
        defaults_statics: Vec<f64>,
    ) -> Result<Self, PsoError> {
        let info = model.info();
        let dim = leg.plane.len();
        if !(2..=3).contains(&dim) {
            return Err(PsoError::PlaneDimension { found: dim });
        }
        let (mut lo, mut hi) = (vec![], vec![]);
        for &i in &leg.plane {
            let v = &info.states[i];
            if !(v.lower.is_finite() && v.upper.is_finite()) {
                return Err(PsoError::PlaneUnbounded {
                    state: v.name.clone(),
                });
            }
            lo.push(v.lower);
            hi.push(v.upper);
        }
        let free_time = match leg.phase.and_then(|k| info.phases.get(k)) {
            Some(p) => matches!(p.end, TimeEnd::Static(_)) || matches!(p.start, TimeEnd::Static(_)),
            None => {
                matches!(info.time.end, TimeEnd::Static(_))
                    || matches!(info.time.start, TimeEnd::Static(_))
            }
        };
        if free_time && settings.speed.is_none() {
            return Err(PsoError::NoSpeed);
        }
        // a heading fixed at both ends (2-D plane) sets the path's end directions
        let end_dirs = match (leg.heading, leg.heading_ends) {
            (Some(_), (Some(a), Some(b))) if dim == 2 => {
                Some((vec![a.cos(), a.sin()], vec![b.cos(), b.sin()]))
            }
            _ => None,
        };
        let counted = match leg.phase {
            None => vec![true; info.path.len()],
            Some(_) => {
                let nx = info.states.len();
                let mut c = vec![false; info.path.len()];
                for &(r, col) in &model.point_jacobian_pattern().entries {
                    let on_leg = leg.plane.contains(&col) || leg.heading == Some(col);
                    if on_leg && (nx..nx + c.len()).contains(&r) {
                        c[r - nx] = true;
                    }
                }
                c
            }
        };
        let (t0, tf0) = base.times(model);
        let range: Vec<f64> = (0..dim).map(|k| hi[k] - lo[k]).collect();
        let scale = range.iter().cloned().fold(0.0, f64::max).max(1e-9);
        let samples = settings.samples.max(8);
        // other states and controls at their default guess, sampled once
        let defaults = (0..=samples)
            .map(|k| (base.trajectory)(k as f64 / samples as f64))
            .collect();
        Ok(Swarm {
            model,
            settings: settings.clone(),
            base,
            defaults_statics,
            plane: leg.plane,
            heading: leg.heading,
            heading_ends: leg.heading_ends,
            phase: leg.phase,
            counted,
            start: leg.start,
            end: leg.end,
            lo,
            hi,
            range,
            scale,
            end_dirs,
            w: settings.waypoints.max(1),
            samples,
            defaults,
            t0,
            tf0,
        })
    }

    /// The static variables a path of this length gives the fitness: in a
    /// phase, its duration length / speed; on the whole horizon the default
    /// guess's (the samples' times carry the horizon).
    fn statics_for(&self, length: f64, out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&self.base.statics);
        if let Some(k) = self.phase {
            let duration = self.settings.speed.map(|v| length / v);
            chain_phase(self.model.info(), k, out, &self.defaults_statics, duration);
        }
    }

    fn dim(&self) -> usize {
        self.plane.len()
    }

    /// The path through the start, the waypoints `p` and the end.
    fn spline_of(&self, p: &[f64]) -> (Vec<Vec<f64>>, PathSpline) {
        let dim = self.dim();
        let mut pts = Vec::with_capacity(self.w + 2);
        pts.push(self.start.clone());
        for j in 0..self.w {
            pts.push(p[j * dim..(j + 1) * dim].to_vec());
        }
        pts.push(self.end.clone());
        let spline = match &self.end_dirs {
            Some((a, b)) => PathSpline::clamped(&pts, Some((a, b))),
            None => PathSpline::through(&pts),
        };
        (pts, spline)
    }

    /// The horizon the seed sets for a path of this length: a free end
    /// moves to length / speed from the fixed one.
    fn horizon(&self, length: f64) -> (f64, f64) {
        let info = self.model.info();
        match (self.settings.speed, info.time.start, info.time.end) {
            (Some(v), TimeEnd::Fixed(a), TimeEnd::Static(m)) => {
                let (lo, hi) = (info.statics[m].lower, info.statics[m].upper);
                (a, (a + length / v).clamp(lo, hi))
            }
            (Some(v), TimeEnd::Static(m), TimeEnd::Fixed(b)) => {
                let (lo, hi) = (info.statics[m].lower, info.statics[m].upper);
                ((b - length / v).clamp(lo, hi), b)
            }
            _ => (self.t0, self.tf0),
        }
    }

    /// The plane's blocked regions: grid points where some path constraint
    /// is violated with the other variables at their default guess halfway
    /// along, at every one of four headings when the model has one (a
    /// vehicle's hull blocks more at some headings than at others, and a
    /// gap it can pass at one of them is open).
    fn block_map(&self) -> BlockMap {
        let info = self.model.info();
        let d = info.dims();
        let (ni, np, dim) = (d.point_inputs(), d.n_path, self.dim());
        let (x, u) = &self.defaults[self.samples / 2];
        let t = 0.5 * (self.t0 + self.tf0);
        let headings: Vec<Option<f64>> = match self.heading {
            Some(_) => (0..4).map(|k| Some(k as f64 * PI / 4.0)).collect(),
            None => vec![None],
        };
        let lo = [self.lo[0], self.lo[1]];
        let hi = [self.hi[0], self.hi[1]];
        BlockMap::from_grid(lo, hi, |centres| {
            let n = centres.len();
            let mut blocked = vec![true; n];
            let mut zs = vec![0.0; ni * n];
            let mut out = vec![0.0; np * n];
            for h in &headings {
                for (k, c) in centres.iter().enumerate() {
                    let z = &mut zs[k * ni..(k + 1) * ni];
                    z[..d.nx].copy_from_slice(x);
                    z[self.plane[0]] = c[0];
                    z[self.plane[1]] = c[1];
                    if dim == 3 {
                        z[self.plane[2]] = 0.5 * (self.start[2] + self.end[2]);
                    }
                    if let (Some(i), Some(v)) = (self.heading, h) {
                        z[i] = *v;
                    }
                    z[d.nx..d.nx + d.nu].copy_from_slice(u);
                    z[d.nx + d.nu..d.nx + d.nu + d.ns].copy_from_slice(&self.base.statics);
                    z[d.nx + d.nu + d.ns] = t;
                }
                self.model.path_batch(&zs, &mut out);
                for (k, b) in blocked.iter_mut().enumerate() {
                    let g = &out[k * np..(k + 1) * np];
                    *b &= g.iter().zip(&info.path).any(|(&g, c)| {
                        let tol = 1e-9 * (1.0 + g.abs());
                        !g.is_finite() || g < c.lower - tol || g > c.upper + tol
                    });
                }
            }
            blocked
        })
    }

    /// The fitness of a particle, or `None` once it is certain to be no
    /// better than `cutoff`: every violation term is >= 0 and is added in
    /// sample order, so the partial sum after each chunk of samples is a
    /// lower bound of the whole (floating-point addition of nonnegative
    /// terms never decreases). A particle is only compared with its own
    /// best, so cutting it short changes no decision of the swarm.
    fn fitness(&self, p: &[f64], cutoff: f64, scratch: &mut FitScratch) -> Option<Fitness> {
        let (model, settings) = (self.model, &self.settings);
        let info = model.info();
        let d = info.dims();
        let (dim, samples, np) = (self.dim(), self.samples, d.n_path);
        let (_, spline) = self.spline_of(p);
        let FitScratch {
            path,
            zs,
            out,
            statics,
        } = scratch;
        spline.sample_into(samples, path);
        let len = &path.len;
        let length = *len.last().unwrap();
        let bound = |viol: f64| length + settings.penalty * self.scale * (viol / samples as f64);
        // not below the cutoff (NaN included)
        let beaten = |viol: f64| bound(viol).partial_cmp(&cutoff) != Some(std::cmp::Ordering::Less);
        if beaten(0.0) {
            return None;
        }
        // the samples' times are those the guess will give them: uniform
        // speed along the path over the horizon the seed sets (a moving
        // obstacle is met where it is then)
        let (ta, tb) = self.horizon(length);
        self.statics_for(length, statics);
        let ni = d.point_inputs();
        let nsmp = len.len();
        zs.resize(ni * nsmp, 0.0);
        let mut viol = 0.0;
        for k in 0..nsmp {
            let (pos, tan) = (
                &path.pos[k * dim..(k + 1) * dim],
                &path.tan[k * dim..(k + 1) * dim],
            );
            let (x, u) = &self.defaults[k];
            let z = &mut zs[k * ni..(k + 1) * ni];
            z[..d.nx].copy_from_slice(x);
            for (c, &i) in self.plane.iter().enumerate() {
                z[i] = pos[c];
                // out of the box counts as violation too
                viol += (self.lo[c] - pos[c]).max(0.0) + (pos[c] - self.hi[c]).max(0.0);
            }
            if let Some(h) = self.heading {
                z[h] = tan[1].atan2(tan[0]);
            }
            z[d.nx..d.nx + d.nu].copy_from_slice(u);
            z[d.nx + d.nu..d.nx + d.nu + d.ns].copy_from_slice(statics);
            let frac = if length > 0.0 {
                len[k] / length
            } else {
                k as f64 / samples as f64
            };
            z[d.nx + d.nu + d.ns] = ta + (tb - ta) * frac;
        }
        if beaten(viol) {
            return None;
        }
        // the samples a chunk at a time, each chunk at once: the tape's
        // dispatch is paid once per instruction and chunk (see
        // `OcpModel::path_batch`)
        out.resize(np * FITNESS_CHUNK, 0.0);
        for (c0, zc) in zs.chunks((ni * FITNESS_CHUNK).max(1)).enumerate() {
            let npts = zc.len() / ni.max(1);
            let out = &mut out[..np * npts];
            model.path_batch(zc, out);
            for k in 0..npts {
                for p in (0..np).filter(|&p| self.counted[p]) {
                    let g = out[k * np + p];
                    let c = &info.path[p];
                    let v = if g.is_finite() {
                        (c.lower - g).max(0.0) + (g - c.upper).max(0.0)
                    } else {
                        1e3
                    };
                    viol += v;
                }
            }
            let last = (c0 + 1) * FITNESS_CHUNK >= nsmp;
            if !last && beaten(viol) {
                return None;
            }
        }
        let viol = viol / samples as f64;
        Some((length + settings.penalty * self.scale * viol, length, viol))
    }

    /// Swarm `sw` (its random seed derived from `rng`): the best waypoints
    /// it found and their fitness. It stops at its iteration limit, after
    /// `stall` iterations without improvement, or at the time limit
    /// (counted from `started`; `timed_out` is then set).
    fn run(&self, sw: usize, started: Instant, timed_out: &AtomicBool) -> SwarmEnd {
        let settings = &self.settings;
        let (dim, w, range) = (self.dim(), self.w, &self.range);
        let (n, nvar) = (settings.particles.max(2), w * dim);
        let seed = settings
            .rng
            .wrapping_add((sw as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            .wrapping_mul(0x2545_F491_4F6C_DD1D)
            ^ 0x5EED;
        let mut rng = Rng(seed);
        let mut scratch = FitScratch::default();
        let mut xs: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut vs: Vec<Vec<f64>> = Vec::with_capacity(n);
        for pi in 0..n {
            // the first particle of the first swarm is the straight line; the rest are random
            let x: Vec<f64> = (0..nvar)
                .map(|k| {
                    let c = k % dim;
                    if pi == 0 && sw == 0 {
                        let f = (k / dim + 1) as f64 / (w + 1) as f64;
                        self.start[c] + f * (self.end[c] - self.start[c])
                    } else {
                        self.lo[c] + rng.next() * range[c]
                    }
                })
                .collect();
            let v: Vec<f64> = (0..nvar)
                .map(|k| (rng.next() - 0.5) * 0.2 * range[k % dim])
                .collect();
            xs.push(x);
            vs.push(v);
        }
        let mut pbest = xs.clone();
        let mut pfit: Vec<Fitness> = xs
            .iter()
            .map(|x| {
                self.fitness(x, f64::INFINITY, &mut scratch)
                    .unwrap_or((f64::INFINITY, 0.0, 0.0))
            })
            .collect();
        let gi = (0..n)
            .min_by(|&a, &b| pfit[a].0.total_cmp(&pfit[b].0))
            .unwrap_or(0);
        let mut gbest = pbest[gi].clone();
        let mut gfit = pfit[gi];
        let mut stall = 0;
        // the best fitness when the stall count was last reset
        let mut reference = gfit.0;
        for it in 0..settings.iterations {
            if settings
                .time_limit
                .is_some_and(|l| started.elapsed().as_secs_f64() > l)
            {
                timed_out.store(true, Ordering::Relaxed);
                break;
            }
            let frac = it as f64 / settings.iterations.max(1) as f64;
            let inertia =
                settings.inertia_start + (settings.inertia_end - settings.inertia_start) * frac;
            for i in 0..n {
                for k in 0..nvar {
                    let c = k % dim;
                    let (r1, r2) = (rng.next(), rng.next());
                    let v = inertia * vs[i][k]
                        + settings.c1 * r1 * (pbest[i][k] - xs[i][k])
                        + settings.c2 * r2 * (gbest[k] - xs[i][k]);
                    let vmax = 0.2 * range[c];
                    vs[i][k] = v.clamp(-vmax, vmax);
                    xs[i][k] = (xs[i][k] + vs[i][k]).clamp(self.lo[c], self.hi[c]);
                }
                let Some(f) = self.fitness(&xs[i], pfit[i].0, &mut scratch) else {
                    continue;
                };
                if f.0 < pfit[i].0 {
                    pfit[i] = f;
                    pbest[i] = xs[i].clone();
                    if f.0 < gfit.0 {
                        gfit = f;
                        gbest = xs[i].clone();
                    }
                }
            }
            // a swarm that has stopped improving is done
            stall = if gfit.0 < reference - settings.stall_tol * reference.abs().max(1.0) {
                reference = gfit.0;
                0
            } else {
                stall + 1
            };
            if stall >= settings.stall {
                break;
            }
        }
        SwarmEnd {
            best: (gbest, gfit),
            personal: pbest.into_iter().zip(pfit).collect(),
        }
    }

    /// Every swarm, side by side on the machine's cores, in swarm order.
    /// One swarm alone often settles on the first corridor it finds; a
    /// handful of them is far less sensitive to the seed for the same wall
    /// time on two cores.
    fn run_all(&self, started: Instant, timed_out: &AtomicBool) -> Result<Vec<SwarmEnd>, PsoError> {
        let swarms = self.settings.swarms.max(1);
        let threads = self
            .settings
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .clamp(1, swarms);
        if threads <= 1 {
            return Ok((0..swarms)
                .map(|sw| self.run(sw, started, timed_out))
                .collect());
        }
        let ids: Vec<usize> = (0..swarms).collect();
        let chunk = swarms.div_ceil(threads);
        // a swarm whose thread failed is an error, not a swarm less
        let joined: Option<Vec<Vec<_>>> = std::thread::scope(|sc| {
            let handles: Vec<_> = ids
                .chunks(chunk)
                .map(|c| {
                    sc.spawn(|| {
                        c.iter()
                            .map(|&sw| self.run(sw, started, timed_out))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().ok()).collect()
        });
        Ok(joined
            .ok_or(PsoError::Thread)?
            .into_iter()
            .flatten()
            .collect())
    }
}

/// Runs the swarms for `model`'s seed block; the best path of all wins.
pub fn pso_seed<'a>(
    model: &'a dyn OcpModel,
    settings: &PsoSettings,
) -> Result<PsoSeed<'a>, PsoError> {
    let settings = PsoSettings {
        candidates: 1,
        ..settings.clone()
    };
    pso_candidates(model, &settings)?
        .into_iter()
        .next()
        .ok_or(PsoError::NoPath)
}

/// The blocked regions of `model`'s plane as the seeder sees them (see
/// [`corridor`](super::corridor)), to class paths and solutions by corridor.
pub fn block_map(model: &dyn OcpModel, settings: &PsoSettings) -> Result<BlockMap, PsoError> {
    if model
        .info()
        .seed
        .as_ref()
        .is_some_and(|s| !s.legs.is_empty())
    {
        return Err(PsoError::Phases);
    }
    Ok(Swarm::try_new(model, settings)?.block_map())
}

/// The class of a trajectory: its plane states at `samples` instants, from
/// `at(tau)` with `tau` from 0 to 1, classed by `map`.
pub fn class_of_trajectory(
    model: &dyn OcpModel,
    map: &BlockMap,
    samples: usize,
    at: impl Fn(f64) -> Vec<f64>,
) -> Option<Class> {
    let plane = &model.info().seed.as_ref()?.plane;
    let mut pts = Vec::with_capacity((samples + 1) * plane.len());
    for k in 0..=samples {
        let x = at(k as f64 / samples.max(1) as f64);
        pts.extend(plane.iter().map(|&i| x[i]));
    }
    Some(map.class_of(&pts, plane.len()))
}

/// A candidate corridor's path no more than this fraction longer (in
/// fitness) than the best path is worth a local solve: the SQP shortens a
/// seed's path by a few percent, not by half.
const CANDIDATE_SLACK: f64 = 0.5;

/// Runs the swarms for `model`'s seed block and returns up to
/// `settings.candidates` paths, best first: the best path of all (the one
/// [`pso_seed`] returns), the best path of each further corridor
/// (distinct classes of [`BlockMap`], from every swarm's best and its
/// particles' bests in order of fitness), then the other swarms' best
/// paths in order of fitness.
pub fn pso_candidates<'a>(
    model: &'a dyn OcpModel,
    settings: &PsoSettings,
) -> Result<Vec<PsoSeed<'a>>, PsoError> {
    if let Some(spec) = model.info().seed.as_ref().filter(|s| !s.legs.is_empty()) {
        return Ok(vec![phased_seed(model, settings, &spec.legs)?]);
    }
    let swarm = Swarm::try_new(model, settings)?;
    let started = Instant::now();
    let timed_out = AtomicBool::new(false);
    let ends = swarm.run_all(started, &timed_out)?;
    let best = ends
        .iter()
        .map(|e| &e.best)
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .ok_or(PsoError::NoPath)?;
    let mut chosen: Vec<(&(Vec<f64>, Fitness), Class)> = vec![(best, Vec::new())];
    if settings.candidates > 1 {
        let map = swarm.block_map();
        let class_of = |p: &[f64]| {
            let (_, spline) = swarm.spline_of(p);
            let mut path = PathSamples::default();
            spline.sample_into(256, &mut path);
            map.class_of(&path.pos, swarm.dim())
        };
        chosen[0].1 = class_of(&best.0);
        let mut pool: Vec<&(Vec<f64>, Fitness)> = ends
            .iter()
            .flat_map(|e| std::iter::once(&e.best).chain(&e.personal))
            .collect();
        pool.sort_by(|a, b| a.1 .0.total_cmp(&b.1 .0));
        let worst = best.1 .0 * (1.0 + CANDIDATE_SLACK);
        for c in pool {
            let near = matches!(
                c.1 .0.partial_cmp(&worst),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            );
            if chosen.len() >= settings.candidates || !near {
                break;
            }
            let class = class_of(&c.0);
            if chosen.iter().all(|(_, k)| *k != class) {
                chosen.push((c, class));
            }
        }
        // then the other swarms' best paths, whatever their corridor: within
        // one corridor the answers still differ by how the vehicle turns,
        // and each swarm's best leads the SQP to its own local optimum
        let mut bests: Vec<&(Vec<f64>, Fitness)> = ends.iter().map(|e| &e.best).collect();
        bests.sort_by(|a, b| a.1 .0.total_cmp(&b.1 .0));
        for c in bests {
            if chosen.len() >= settings.candidates {
                break;
            }
            if chosen.iter().all(|(k, _)| !std::ptr::eq(*k, c)) {
                let class = class_of(&c.0);
                chosen.push((c, class));
            }
        }
    }
    let timed_out = timed_out.load(Ordering::Relaxed);
    let seconds = started.elapsed().as_secs_f64();
    Ok(chosen
        .into_iter()
        .map(|((waypoints, fit), class)| {
            let (guess, pts, length) = swarm.guess(waypoints, true);
            let heading_held = (settings.candidates > 1 && swarm.heading.is_some())
                .then(|| swarm.guess(waypoints, false).0);
            PsoSeed {
                guess,
                waypoints: pts,
                heading_held,
                class,
                report: PsoReport {
                    length,
                    violation: fit.2,
                    fitness: fit.0,
                    swarms: settings.swarms.max(1),
                    seconds,
                    timed_out,
                },
            }
        })
        .collect())
}

/// The angle `raw + 2 pi k` nearest to `near` (`raw` itself without one).
fn nearest_branch(raw: f64, near: Option<f64>) -> f64 {
    match near {
        Some(p) => raw + (2.0 * PI) * ((p - raw) / (2.0 * PI)).round(),
        None => raw,
    }
}
