//! The seeded guess along a path, and the seed of a problem in phases:
//! one leg per seeded phase, planned in phase order.

use super::*;

impl<'a> Swarm<'a> {
    /// The initial guess along the path through the waypoints `best`: the
    /// plane's states at uniform speed along it, the heading along its
    /// tangent, the other variables at the default guess, and a free end
    /// time at length / speed. Also the path's points and length.
    /// With `along` false the heading is left at its default guess.
    pub(super) fn guess(
        &self,
        best: &[f64],
        along: bool,
    ) -> (InitialGuess<'a>, Vec<Vec<f64>>, f64) {
        let info = self.model.info();
        let (path, pts) = self.path_guess(best, along);
        let length = path.length;
        let mut statics = self.base.statics.clone();
        let (ta, tb) = self.horizon(length);
        match (self.settings.speed, info.time.start, info.time.end) {
            (Some(_), TimeEnd::Fixed(_), TimeEnd::Static(m)) => statics[m] = tb,
            (Some(_), TimeEnd::Static(m), TimeEnd::Fixed(_)) => statics[m] = ta,
            _ => {}
        }
        let base = default_guess(self.model);
        let states_info = info.states.clone();
        let trajectory = move |tau: f64| {
            let (mut x, u) = (base.trajectory)(tau);
            path.apply(tau, &mut x, &states_info);
            (x, u)
        };
        let guess = InitialGuess {
            statics,
            trajectory: Box::new(trajectory),
            warm: None,
        };
        (guess, pts, length)
    }

    /// The path through the waypoints `best` as a guess of the plane's
    /// states (and of the heading, with `along`), and its points.
    pub(super) fn path_guess(&self, best: &[f64], along: bool) -> (PathGuess, Vec<Vec<f64>>) {
        let (pts, spline) = self.spline_of(best);
        let mut path = PathSamples::default();
        spline.sample_into(512, &mut path);
        let len = path.len;
        let length = *len.last().unwrap();
        // arc length -> spline parameter, tabulated for the guess
        let table: Vec<(f64, f64)> = {
            let n = 512;
            (0..=n)
                .map(|k| (len[k], spline.span() * k as f64 / n as f64))
                .collect()
        };
        // the heading along the path, continuous: atan2's branch cut at
        // +-pi would otherwise make the guess turn a full circle where the
        // path heads west. It starts on the branch of a fixed initial
        // heading and follows the path, one value per table entry.
        let heading = self.heading.filter(|_| along);
        let unwrapped: Vec<f64> = match heading {
            Some(_) => {
                let mut prev = self.heading_ends.0;
                table
                    .iter()
                    .map(|&(_, par)| {
                        let (_, tan) = spline.eval(par);
                        let v = nearest_branch(tan[1].atan2(tan[0]), prev);
                        prev = Some(v);
                        v
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        let guess = PathGuess {
            spline,
            table,
            unwrapped,
            length,
            plane: self.plane.clone(),
            heading,
        };
        (guess, pts)
    }
}

/// A path as the guess of the states along it: uniform speed in arc
/// length over the normalized time.
#[derive(Clone)]
pub(super) struct PathGuess {
    spline: PathSpline,
    /// (arc length, spline parameter)
    table: Vec<(f64, f64)>,
    /// The heading at the table's entries, on continuous branches.
    unwrapped: Vec<f64>,
    length: f64,
    plane: Vec<usize>,
    heading: Option<usize>,
}

impl PathGuess {
    /// Sets the plane's states (and the heading) of `x` to the path's at
    /// the normalized time `tau`, inside the states' bounds.
    fn apply(&self, tau: f64, x: &mut [f64], states: &[crate::problem::VariableInfo]) {
        let table = &self.table;
        let target = tau.clamp(0.0, 1.0) * self.length;
        let k = table
            .partition_point(|&(l, _)| l < target)
            .clamp(1, table.len() - 1);
        let (l0, u0) = table[k - 1];
        let (l1, u1) = table[k];
        let par = if l1 > l0 {
            u0 + (target - l0) / (l1 - l0) * (u1 - u0)
        } else {
            u1
        };
        let (p, tan) = self.spline.eval(par);
        for (c, &i) in self.plane.iter().enumerate() {
            x[i] = p[c].clamp(states[i].lower, states[i].upper);
        }
        if let Some(h) = self.heading {
            // the branch of the table's value next to this point
            let v = nearest_branch(tan[1].atan2(tan[0]), self.unwrapped.get(k).copied());
            x[h] = v.clamp(states[h].lower, states[h].upper);
        }
    }
}

/// Sets phase `k`'s time in `statics`: a free start to the previous
/// phase's end (consecutive phases are joined in time), a free end to the
/// start plus `duration`, or plus the default guess's duration of the
/// phase (`defaults`) when there is none; within the variables' bounds.
pub(super) fn chain_phase(
    info: &ProblemInfo,
    k: usize,
    statics: &mut [f64],
    defaults: &[f64],
    duration: Option<f64>,
) {
    let Some(p) = info.phases.get(k) else {
        return;
    };
    let clamp = |m: usize, v: f64| v.clamp(info.statics[m].lower, info.statics[m].upper);
    if let (TimeEnd::Static(m), Some(prev)) = (p.start, k.checked_sub(1)) {
        let end = info.phases[prev].time_at(statics, 1.0);
        statics[m] = clamp(m, end);
    }
    if let TimeEnd::Static(m) = p.end {
        let start = p.time_at(statics, 0.0);
        let d = duration
            .unwrap_or_else(|| p.time_at(defaults, 1.0) - p.time_at(defaults, 0.0))
            .max(0.0);
        statics[m] = clamp(m, start + d);
    }
}

/// The seed of a problem in phases: each seeded phase's path between its
/// fixed ends, planned in phase order (a phase's start time is where the
/// earlier phases' paths end it), the phases' guesses put together. Each
/// leg has its own block's settings but for `rng`, `candidates`, `threads`
/// and `time_limit`, which are the problem's (`settings`); leg `i` runs
/// on `rng + i`, so that two legs alike do not draw the same particles.
pub(super) fn phased_seed<'a>(
    model: &'a dyn OcpModel,
    settings: &PsoSettings,
    legs: &[SeedLeg],
) -> Result<PsoSeed<'a>, PsoError> {
    let info = model.info();
    let started = Instant::now();
    let timed_out = AtomicBool::new(false);
    let defaults = default_guess(model).statics;
    let mut statics = defaults.clone();
    let mut chained = 0;
    let (mut along, mut held, mut waypoints) = (vec![], vec![], Vec::<Vec<f64>>::new());
    let (mut length, mut violation, mut fitness) = (0.0, 0.0, 0.0);
    for (i, leg) in legs.iter().enumerate() {
        for k in chained..leg.phase {
            chain_phase(info, k, &mut statics, &defaults, None);
        }
        let ps = PsoSettings {
            rng: settings.rng.wrapping_add(i as u64),
            candidates: 1,
            threads: settings.threads,
            time_limit: settings.time_limit,
            ..leg.pso.clone()
        };
        let base = InitialGuess {
            statics: statics.clone(),
            ..default_guess(model)
        };
        let swarm = Swarm::for_leg(model, &ps, Leg::of_phase(leg), base, defaults.clone())?;
        let ends = swarm.run_all(started, &timed_out)?;
        let (best, fit) = ends
            .iter()
            .map(|e| &e.best)
            .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
            .ok_or(PsoError::NoPath)?;
        let (path, pts) = swarm.path_guess(best, true);
        swarm.statics_for(path.length, &mut statics);
        if swarm.heading.is_some() {
            held.push(swarm.path_guess(best, false).0);
        }
        along.push(path);
        for p in pts {
            if waypoints.last() != Some(&p) {
                waypoints.push(p);
            }
        }
        length += fit.1;
        violation += fit.2 / legs.len() as f64;
        fitness += fit.0;
        chained = leg.phase + 1;
    }
    for k in chained..info.phases.len() {
        chain_phase(info, k, &mut statics, &defaults, None);
    }
    let compose = |paths: Vec<PathGuess>| {
        let base = default_guess(model);
        let states = info.states.clone();
        let trajectory = move |tau: f64| {
            let (mut x, u) = (base.trajectory)(tau);
            for p in &paths {
                p.apply(tau, &mut x, &states);
            }
            (x, u)
        };
        InitialGuess {
            statics: statics.clone(),
            trajectory: Box::new(trajectory),
            warm: None,
        }
    };
    let heading_held = (settings.candidates > 1 && !held.is_empty()).then(|| {
        // a leg without a heading keeps its path in the held guess too
        let mut paths = held;
        paths.extend(along.iter().filter(|p| p.heading.is_none()).cloned());
        compose(paths)
    });
    Ok(PsoSeed {
        guess: compose(along),
        waypoints,
        heading_held,
        class: Vec::new(),
        report: PsoReport {
            length,
            violation,
            fitness,
            swarms: settings.swarms.max(1),
            seconds: started.elapsed().as_secs_f64(),
            timed_out: timed_out.load(Ordering::Relaxed),
        },
    })
}
