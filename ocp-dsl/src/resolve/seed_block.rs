//! The `seed pso { }` block (section 1.15): its keys checked and resolved
//! into the plane, the heading and the swarm's settings.

use super::*;

/// The settings of `seed pso { }`, with their kinds.
const SEED_KEYS: &[&str] = &[
    "plane",
    "heading",
    "speed",
    "waypoints",
    "particles",
    "iterations",
    "rng",
    "inertia",
    "c1",
    "c2",
    "penalty",
    "candidates",
];

impl<'a> Resolver<'a> {
    pub(super) fn seed(
        &mut self,
        file: &'a ast::File,
        initial: &[Option<(f64, Span)>],
        fin: &[Option<(f64, Span)>],
    ) -> Option<SeedSpec> {
        let seeds: Vec<&Seed> = file
            .items
            .iter()
            .filter_map(|(i, _)| if let Item::Seed(s) = i { Some(s) } else { None })
            .collect();
        if file.phased {
            return self.phase_seeds(file, &seeds, initial, fin);
        }
        if seeds.len() > 1 {
            self.err("E098", seeds[1].span, "a model has at most one seed block");
        }
        let s = *seeds.first()?;
        let ends: Vec<_> = (0..self.states.len())
            .map(|i| (initial[i].map(|v| v.0), fin[i].map(|v| v.0)))
            .collect();
        let free_time =
            matches!(self.tf, EndVal::Static(_)) || matches!(self.t0, EndVal::Static(_));
        let (plane, heading, pso) = self.seed_block(s, &ends, free_time, None)?;
        Some(SeedSpec {
            plane,
            heading,
            pso,
            legs: Vec::new(),
        })
    }

    /// The seed blocks of a problem in phases, one leg per seeded phase
    /// (the lowering gave each phase its own block or the global one).
    fn phase_seeds(
        &mut self,
        file: &'a ast::File,
        seeds: &[&Seed],
        initial: &[Option<(f64, Span)>],
        fin: &[Option<(f64, Span)>],
    ) -> Option<SeedSpec> {
        let mut legs: Vec<SeedLeg> = Vec::new();
        let mut ok = true;
        for s in seeds {
            let Some(k) = s
                .phase
                .as_ref()
                .and_then(|n| file.phases.iter().position(|l| &l.name == n))
            else {
                continue;
            };
            if legs.iter().any(|l| l.phase == k) {
                self.err(
                    "E098",
                    s.span,
                    format!("phase '{}' has two seed blocks", file.phases[k].name),
                );
                ok = false;
                continue;
            }
            let ends = self.phase_plane_ends(file, k, initial, fin);
            let free_time = [&file.phases[k].start, &file.phases[k].end]
                .iter()
                .any(|e| self.static_named(e).is_some());
            let Some((plane, heading, pso)) =
                self.seed_block(s, &ends, free_time, Some(&file.phases[k].name))
            else {
                ok = false;
                continue;
            };
            // seed_block refused a plane state free at either end
            legs.push(SeedLeg {
                phase: k,
                start: plane.iter().map(|&i| ends[i].0.unwrap_or(0.0)).collect(),
                end: plane.iter().map(|&i| ends[i].1.unwrap_or(0.0)).collect(),
                heading_ends: heading.map_or((None, None), |h| ends[h]),
                plane,
                heading,
                pso,
            });
        }
        legs.sort_by_key(|l| l.phase);
        let first = legs.first()?.clone();
        ok.then_some(SeedSpec {
            plane: first.plane,
            heading: first.heading,
            pso: first.pso,
            legs,
        })
    }

    /// Per state, its value at phase `k`'s start and end where fixed: by
    /// the phase's own `initial` and `final`, or, for a copy of a state the
    /// neighbouring phase has too, by that phase's `final` (for the start)
    /// or `initial` (for the end).
    fn phase_plane_ends(
        &self,
        file: &ast::File,
        k: usize,
        initial: &[Option<(f64, Span)>],
        fin: &[Option<(f64, Span)>],
    ) -> Vec<(Option<f64>, Option<f64>)> {
        let index = |name: &str| match self.globals.get(name) {
            Some(Decl {
                kind: DeclKind::State,
                index,
                ..
            }) => Some(*index),
            _ => None,
        };
        // phase `j`'s copy of the state the user calls `user`
        let copy_in = |j: usize, user: &str| {
            file.phases
                .get(j)?
                .states
                .iter()
                .find(|(_, u)| u == user)
                .and_then(|(c, _)| index(c))
        };
        let mut ends = vec![(None, None); self.states.len()];
        for (copy, user) in &file.phases[k].states {
            let Some(i) = index(copy) else { continue };
            let start = initial[i].map(|v| v.0).or_else(|| {
                let j = copy_in(k.checked_sub(1)?, user)?;
                fin[j].map(|v| v.0)
            });
            let end = fin[i]
                .map(|v| v.0)
                .or_else(|| initial[copy_in(k + 1, user)?].map(|v| v.0));
            ends[i] = (start, end);
        }
        ends
    }

    /// One seed block's plane, heading and settings; `ends` gives each
    /// state's fixed values at the start and end of what it seeds (the
    /// phase `phase`, or the whole horizon).
    fn seed_block(
        &mut self,
        s: &Seed,
        ends: &[(Option<f64>, Option<f64>)],
        free_time: bool,
        phase: Option<&str>,
    ) -> Option<(Vec<usize>, Option<usize>, PsoSettings)> {
        if s.kind.name != "pso" {
            self.err(
                "E098",
                s.kind.span,
                format!("unknown seeder '{}'; version 1 has 'pso'", s.kind.name),
            );
            return None;
        }
        let mut plane = Vec::new();
        let mut heading = None;
        let mut settings: Vec<(String, f64)> = Vec::new();
        let mut seen = HashSet::new();
        let mut ok = true;
        for e in &s.entries {
            let key = e.key.name.as_str();
            if !SEED_KEYS.contains(&key) {
                let mut msg = format!("unknown seed setting '{key}'");
                if let Some(b) = suggestions(key, SEED_KEYS.iter().copied(), 1).first() {
                    msg.push_str(&format!("; did you mean '{b}'?"));
                }
                self.err("E098", e.key.span, msg)
                    .helps
                    .push(format!("settings are: {}", SEED_KEYS.join(", ")));
                ok = false;
                continue;
            }
            if !seen.insert(key.to_string()) {
                self.err(
                    "E098",
                    e.key.span,
                    format!("seed setting '{key}' is given twice"),
                );
                ok = false;
                continue;
            }
            match key {
                "plane" => match self.seed_plane(e, ends, phase) {
                    Some(p) => plane = p,
                    None => ok = false,
                },
                "heading" => match &e.value {
                    SeedValue::Expr(Expr {
                        kind: ExprKind::Name(n),
                        ..
                    }) => match self.seed_state(n) {
                        Some(i) => heading = Some(i),
                        None => ok = false,
                    },
                    _ => {
                        self.err("E098", e.value_span, "heading takes the name of a state");
                        ok = false;
                    }
                },
                "inertia" => match self.seed_inertia(e) {
                    Some((a, b)) => {
                        settings.push(("inertia_start".into(), a));
                        settings.push(("inertia_end".into(), b));
                    }
                    None => ok = false,
                },
                _ => match self.seed_number(key, e) {
                    Some(v) => settings.push((key.to_string(), v)),
                    None => ok = false,
                },
            }
        }
        if plane.is_empty() && !seen.contains("plane") {
            self.err(
                "E098",
                s.span,
                "seed pso needs 'plane = (x, y);', the position states of the path",
            );
            ok = false;
        }
        if free_time && !settings.iter().any(|(k, _)| k == "speed") {
            let what = match phase {
                Some(p) => format!("the time of phase '{p}' is free"),
                None => "the time horizon is free".to_string(),
            };
            self.err(
                "E098",
                s.span,
                format!(
                    "seed pso needs 'speed = ...;' when {what} (its duration = length / speed)"
                ),
            );
            ok = false;
        }
        let mut pso = PsoSettings::default();
        for (k, v) in &settings {
            let known = pso.set(k, *v);
            debug_assert!(known, "seed key {k} checked above");
        }
        ok.then_some((plane, heading, pso))
    }

    /// A state named in the seed block.
    fn seed_state(&mut self, id: &Ident) -> Option<usize> {
        match self.globals.get(&id.name).copied() {
            Some(Decl {
                kind: DeclKind::State,
                index,
                ..
            }) => Some(index),
            _ => {
                self.err("E098", id.span, format!("'{}' is not a state", id.name));
                None
            }
        }
    }

    /// `plane = (x, y)`: 2 or 3 states, fixed at both ends, with finite bounds.
    fn seed_plane(
        &mut self,
        e: &SeedEntry,
        ends: &[(Option<f64>, Option<f64>)],
        phase: Option<&str>,
    ) -> Option<Vec<usize>> {
        let mut plane = Vec::new();
        let mut ok = true;
        let names: Vec<Ident> = match &e.value {
            SeedValue::Names(n) => n.clone(),
            SeedValue::Expr(Expr {
                kind: ExprKind::Name(n),
                ..
            }) => vec![n.clone()],
            _ => {
                self.err(
                    "E098",
                    e.value_span,
                    "plane takes the position states, e.g. (px, py)",
                );
                return None;
            }
        };
        if !(2..=3).contains(&names.len()) {
            self.err(
                "E098",
                e.value_span,
                format!("plane takes 2 or 3 states, found {}", names.len()),
            );
            return None;
        }
        for n in &names {
            match self.seed_state(n) {
                Some(i) => {
                    if ends[i].0.is_none() || ends[i].1.is_none() {
                        let msg = match phase {
                            Some(p) => {
                                let user = n.name.strip_prefix(&format!("{p}.")).unwrap_or(&n.name);
                                format!("the seed's plane state '{user}' must be fixed at both ends of phase '{p}'")
                            }
                            None => format!("the seed's plane state '{}' must be fixed in both initial {{ }} and final {{ }}", n.name),
                        };
                        let d = self.err("E098", n.span, msg);
                        if phase.is_some() {
                            d.helps.push("by the phase's initial { } and final { }, or by the previous phase's final { } and the next phase's initial { }".into());
                        }
                        ok = false;
                    }
                    let v = &self.states[i];
                    if !(v.lo.is_finite() && v.hi.is_finite()) {
                        self.err(
                                        "E098",
                                        n.span,
                                        format!("the seed's plane state '{}' needs finite bounds: the swarm searches inside them", n.name),
                                    );
                        ok = false;
                    }
                    plane.push(i);
                }
                None => ok = false,
            }
        }
        ok.then_some(plane)
    }

    /// `inertia = w` or `(start, end)`, each in [0, 1.5].
    fn seed_inertia(&mut self, e: &SeedEntry) -> Option<(f64, f64)> {
        let mut ok = true;
        let exprs: Vec<&Expr> = match &e.value {
            SeedValue::Tuple(v) => v.iter().collect(),
            SeedValue::Expr(x) => vec![x],
            _ => vec![],
        };
        if exprs.is_empty() || exprs.len() > 2 {
            self.err(
                "E098",
                e.value_span,
                "inertia takes a number or (start, end)",
            );
            return None;
        }
        let mut vals = Vec::new();
        for x in &exprs {
            match self.lower_const(x, "the inertia") {
                Some((v, _)) if (0.0..=1.5).contains(&v) => vals.push(v),
                Some((v, _)) => {
                    self.err(
                        "E098",
                        x.span,
                        format!("inertia must be in [0, 1.5], found {}", fmt_num(v)),
                    );
                    ok = false;
                }
                None => ok = false,
            }
        }
        (ok && vals.len() == exprs.len()).then(|| (vals[0], *vals.last().unwrap()))
    }

    /// A numeric seed setting, in its range.
    fn seed_number(&mut self, key: &str, e: &SeedEntry) -> Option<f64> {
        let SeedValue::Expr(x) = &e.value else {
            self.err("E098", e.value_span, format!("'{key}' takes a number"));
            return None;
        };
        let (v, _) = self.lower_const(x, &format!("seed setting '{key}'"))?;
        let (valid, want) = match key {
            "speed" | "c1" | "c2" | "penalty" => (v > 0.0 && v.is_finite(), "a positive number"),
            "waypoints" => (
                v.fract() == 0.0 && (1.0..=50.0).contains(&v),
                "an integer from 1 to 50",
            ),
            "particles" => (
                v.fract() == 0.0 && (2.0..=10000.0).contains(&v),
                "an integer from 2 to 10000",
            ),
            "candidates" => (
                v.fract() == 0.0 && (1.0..=64.0).contains(&v),
                "an integer from 1 to 64",
            ),
            "iterations" => (
                v.fract() == 0.0 && (1.0..=100000.0).contains(&v),
                "an integer from 1 to 100000",
            ),
            _ => (
                v.fract() == 0.0 && (0.0..=4294967295.0).contains(&v),
                "a non-negative integer",
            ),
        };
        if !valid {
            self.err(
                "E098",
                x.span,
                format!("'{key}' must be {want}, found {}", fmt_num(v)),
            );
            return None;
        }
        Some(v)
    }
}

#[cfg(test)]
mod tests {
    const BASE: &str = "time t in [0, tf];\nvariables { tf in [1, 50]; }\nstates { x in [0, 10]; y in [0, 10]; th; }\ncontrols { u in [-1, 1]; }\ndynamics { der(x) = cos(th); der(y) = sin(th); der(th) = u; }\ninitial { x = 0; y = 0; th = 0; }\nfinal { x = 10; y = 10; }\nminimize tf;\n";

    #[test]
    fn a_seed_block_resolves_to_its_plane_heading_and_settings() {
        let text = format!(
            "{BASE}seed pso {{ plane = (x, y); heading = th; speed = 2; waypoints = 3; inertia = (0.8, 0.3); rng = 7; }}\n"
        );
        let c = crate::compile_str("seed.ocp", &text, &[]).unwrap();
        let seed = ocp_core::OcpModel::info(&c.model).seed.clone().unwrap();
        assert_eq!(seed.plane, vec![0, 1]);
        assert_eq!(seed.heading, Some(2));
        let p = &seed.pso;
        assert_eq!((p.waypoints, p.rng, p.speed), (3, 7, Some(2.0)));
        assert_eq!((p.inertia_start, p.inertia_end), (0.8, 0.3));
        assert_eq!(p.candidates, 12, "the default");
    }

    #[test]
    fn candidates_take_an_integer_from_1_to_64() {
        let with = |k: &str| {
            format!("{BASE}seed pso {{ plane = (x, y); speed = 2; candidates = {k}; }}\n")
        };
        let c = crate::compile_str("seed.ocp", &with("5"), &[]).unwrap();
        let seed = ocp_core::OcpModel::info(&c.model).seed.clone().unwrap();
        assert_eq!(seed.pso.candidates, 5);
        for bad in ["0", "65", "2.5"] {
            let e = crate::compile_str("seed.ocp", &with(bad), &[]).unwrap_err();
            assert!(
                e.to_string()
                    .contains("'candidates' must be an integer from 1 to 64"),
                "{e}"
            );
        }
    }

    #[test]
    fn an_unknown_seed_key_and_a_free_time_without_speed_are_errors() {
        let bad = format!("{BASE}seed pso {{ plane = (x, y); particle = 10; }}\n");
        let e = crate::compile_str("seed.ocp", &bad, &[]).unwrap_err();
        let codes: Vec<&str> = e.diagnostics().iter().map(|d| d.code).collect();
        assert!(codes.contains(&"E098"), "{e}");
        assert!(e.to_string().contains("particle"), "{e}");
    }
}
