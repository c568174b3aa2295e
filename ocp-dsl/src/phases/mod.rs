//! Phases (docs/ocp-language.md, section 1.17), lowered before resolution
//! to one phase on a normalized clock: every phase runs on `tau` in
//! [0, 1] with its own copy of the states and controls (`climb.h`), its
//! time `t = Ts + tau (Te - Ts)` and its dynamics scaled by its duration
//! `Te - Ts`; the phases' ends become boundary conditions, with the states
//! declared outside the phases continuous from one phase to the next
//! unless a `link` constraint joins them otherwise. The transcription then
//! solves all phases on one mesh, each phase's duration a function of the
//! static variables that bound its time, so a free phase boundary (a
//! waypoint passed at an unknown time, a stage that burns out when its
//! fuel does) is a decision variable. The resolver sees an ordinary file
//! whose names carry the phase, and its diagnostics point at the text the
//! user wrote.

mod rename;

use crate::ast::*;
use crate::diagnostics::{too_large_number, Diagnostic};
use rename::*;
use std::collections::{HashMap, HashSet};

/// Rewrites `file` in place when it has phases (its `phases` then lists
/// them); returns the diagnostics of what cannot be lowered (the file is
/// then left as it is).
pub fn lower(file: &mut File) -> Vec<Diagnostic> {
    let phases: Vec<&Phase> = file
        .items
        .iter()
        .filter_map(|(i, _)| match i {
            Item::Phase(p) => Some(p),
            _ => None,
        })
        .collect();
    let mut errs = Vec::new();
    if phases.is_empty() {
        for (i, span) in &file.items {
            if matches!(i, Item::Link(_)) {
                errs.push(
                    Diagnostic::error("E100", *span, "a `link` block needs phases")
                        .with_label("no phase to link")
                        .with_help("write the constraints at the ends in `boundary { }`"),
                );
            }
        }
        return errs;
    }
    let plan = match Plan::of(file, &phases) {
        Ok(p) => p,
        Err(e) => return e,
    };
    let (items, layout, errs) = plan.lowered(file, &phases);
    if !errs.is_empty() {
        return errs;
    }
    file.items = items;
    file.phased = true;
    file.phases = layout;
    Vec::new()
}

/// The global blocks and the phases' times, checked.
struct Plan {
    /// The time's name, shared by every phase.
    time: Ident,
    /// Per phase: its name, start and end.
    times: Vec<(String, Expr, Expr, Span)>,
    global_states: Vec<VarDecl>,
    global_controls: Vec<VarDecl>,
    global_defines: Vec<DefItem>,
    global_dynamics: Vec<DynItem>,
    global_path: Vec<ConItem>,
    /// Seed blocks outside the phases: each phase without its own has them.
    global_seeds: Vec<Seed>,
}

impl Plan {
    fn of(file: &File, phases: &[&Phase]) -> Result<Plan, Vec<Diagnostic>> {
        let mut errs = Vec::new();
        let mut plan = Plan {
            time: Ident {
                name: String::new(),
                span: Span::default(),
            },
            times: Vec::new(),
            global_states: Vec::new(),
            global_controls: Vec::new(),
            global_defines: Vec::new(),
            global_dynamics: Vec::new(),
            global_path: Vec::new(),
            global_seeds: Vec::new(),
        };
        let mut taken: HashSet<String> = HashSet::new();
        for (item, span) in &file.items {
            match item {
                Item::Time(_) => errs.push(
                    Diagnostic::error(
                        "E100",
                        *span,
                        "with phases, each phase declares its own time",
                    )
                    .with_label("outside every phase")
                    .with_help("move it into the phases: `phase a { time t in [0, t1]; ... }`"),
                ),
                Item::Seed(s) => plan.global_seeds.push(s.clone()),
                Item::States(v) => plan.global_states.extend(v.iter().cloned()),
                Item::Controls(v) => plan.global_controls.extend(v.iter().cloned()),
                Item::Define(v) => plan.global_defines.extend(v.iter().cloned()),
                Item::Dynamics(v) => plan.global_dynamics.extend(v.iter().cloned()),
                Item::Path(v) => plan.global_path.extend(v.iter().cloned()),
                Item::Constants(v) | Item::Parameters(v) => {
                    taken.extend(v.iter().map(|d| d.name.name.clone()))
                }
                Item::Variables(v) => taken.extend(v.iter().map(|d| d.name.name.clone())),
                Item::Table(t) => {
                    taken.insert(t.name.name.clone());
                }
                _ => {}
            }
        }
        taken.extend(plan.global_states.iter().map(|d| d.name.name.clone()));
        taken.extend(plan.global_controls.iter().map(|d| d.name.name.clone()));
        let mut seen: HashMap<&str, Span> = HashMap::new();
        for p in phases {
            if let Some(first) = seen.insert(&p.name.name, p.name.span) {
                errs.push(
                    Diagnostic::error(
                        "E100",
                        p.name.span,
                        format!("phase '{}' is declared twice", p.name.name),
                    )
                    .with_label("second declaration")
                    .with_secondary(first, "first declared here"),
                );
            }
            if taken.contains(&p.name.name) {
                errs.push(Diagnostic::error(
                    "E100",
                    p.name.span,
                    format!(
                        "phase '{}' has the name of a declaration outside the phases",
                        p.name.name
                    ),
                ));
            }
            let times: Vec<&TimeDecl> = p
                .items
                .iter()
                .filter_map(|(i, _)| match i {
                    Item::Time(t) => Some(t),
                    _ => None,
                })
                .collect();
            match times.as_slice() {
                [t] => plan.phase_time(p, t, &mut errs),
                [] => errs.push(
                    Diagnostic::error(
                        "E100",
                        p.name.span,
                        format!("phase '{}' has no time", p.name.name),
                    )
                    .with_help("declare it in the phase: `time t in [t1, t2];`"),
                ),
                [_, second, ..] => errs.push(Diagnostic::error(
                    "E100",
                    second.span,
                    format!("phase '{}' declares its time twice", p.name.name),
                )),
            }
        }
        if errs.is_empty() {
            Ok(plan)
        } else {
            Err(errs)
        }
    }

    /// Phase `p`'s time `t`, checked: the time's name shared by every
    /// phase, ends that are numbers or names, and a phase that runs forwards.
    fn phase_time(&mut self, p: &Phase, t: &TimeDecl, errs: &mut Vec<Diagnostic>) {
        if self.time.name.is_empty() {
            self.time = t.name.clone();
        } else if t.name.name != self.time.name {
            errs.push(
                Diagnostic::error(
                    "E100",
                    t.name.span,
                    format!(
                        "phase '{}' calls its time '{}'; the first phase calls it '{}'",
                        p.name.name, t.name.name, self.time.name
                    ),
                )
                .with_help("every phase names its time the same"),
            );
        }
        for e in [&t.start, &t.end] {
            // the first phase's start is the problem's t0, which the
            // lowered file holds as a number, not as this expression
            if number_value(e).is_some_and(|v| !v.is_finite()) {
                errs.push(too_large_number(e.span, None));
            } else if !simple_end(e) {
                errs.push(
                    Diagnostic::error(
                        "E100",
                        e.span,
                        "a phase's start and end are numbers or names",
                    )
                    .with_label("an expression")
                    .with_help(
                        "declare a static variable for it (variables { t1 in [..]; }) \
                             and join it with a boundary condition",
                    ),
                );
            }
        }
        if let (Some(a), Some(b)) = (number_value(&t.start), number_value(&t.end)) {
            if a.partial_cmp(&b) != Some(std::cmp::Ordering::Less) {
                errs.push(Diagnostic::error(
                    "E100",
                    t.span,
                    format!(
                        "phase '{}' does not run forwards: it starts at {a} and ends at {b}",
                        p.name.name
                    ),
                ));
            }
        }
        self.times.push((
            p.name.name.clone(),
            with_unit(&t.start, &t.unit),
            with_unit(&t.end, &t.unit),
            t.span,
        ));
    }

    /// The lowered file's items, the phases' layout and what could not be
    /// renamed.
    fn lowered(
        &self,
        file: &File,
        phases: &[&Phase],
    ) -> (Vec<(Item, Span)>, Vec<PhaseLayout>, Vec<Diagnostic>) {
        let mut out = Blocks::default();
        let renamers: Vec<Renamer> = phases
            .iter()
            .enumerate()
            .map(|(k, p)| self.copy_phase(k, p, &mut out))
            .collect();
        let ends = self.ends_renamer(phases, &out.layout, &renamers);
        let links = self.end_blocks(file, &renamers, &ends, &mut out);
        self.joins(&links, &mut out);
        out.blocks.boundary.extend(links);
        let items = self.assemble(file, &ends, out.blocks);
        (items, out.layout, ends.errors.take())
    }

    /// Phase `k`'s copies of its states, controls and definitions, its
    /// dynamics scaled by its duration and its own constraints and guesses,
    /// into `out`; the renaming of its names.
    fn copy_phase(&self, k: usize, p: &Phase, out: &mut Blocks) -> Renamer {
        let (pname, ts, te, tspan) = &self.times[k];
        let ps = gathered(&self.global_states, &p.items, |i| match i {
            Item::States(v) => Some(v),
            _ => None,
        });
        let pc = gathered(&self.global_controls, &p.items, |i| match i {
            Item::Controls(v) => Some(v),
            _ => None,
        });
        let pd = gathered(&self.global_defines, &p.items, |i| match i {
            Item::Define(v) => Some(v),
            _ => None,
        });
        let r = self.phase_renamer(pname, ts, te, *tspan, &ps, &pc, &pd);
        let b = &mut out.blocks;
        let copy = |d: &VarDecl| VarDecl {
            name: Ident {
                name: qualified(pname, &d.name.name),
                span: d.name.span,
            },
            ..d.clone()
        };
        let none = HashSet::new();
        b.states.extend(ps.iter().map(copy));
        b.controls.extend(pc.iter().map(copy));
        b.defines
            .extend(pd.iter().map(|d| r.def_item(d, pname, &none)));
        let own_dynamics = gathered(&[], &p.items, |i| match i {
            Item::Dynamics(v) => Some(v),
            _ => None,
        });
        let dyns = if own_dynamics.is_empty() {
            &self.global_dynamics
        } else {
            &own_dynamics
        };
        b.dynamics.extend(dyns.iter().map(|d| r.dyn_item(d, &none)));
        let prefix = Some(pname.as_str());
        let path = gathered(&[], &p.items, |i| match i {
            Item::Path(v) => Some(v),
            _ => None,
        });
        b.path.extend(
            self.global_path
                .iter()
                .chain(&path)
                .map(|c| r.con_item(c, prefix, &none)),
        );
        let initial = gathered(&[], &p.items, |i| match i {
            Item::Initial(v) => Some(v),
            _ => None,
        });
        b.initial
            .extend(initial.iter().map(|c| r.con_item(c, prefix, &none)));
        let fin = gathered(&[], &p.items, |i| match i {
            Item::Final(v) => Some(v),
            _ => None,
        });
        b.fin
            .extend(fin.iter().map(|c| r.con_item(c, prefix, &none)));
        for (i, _) in &p.items {
            if let Item::Guess(g) = i {
                b.guess.extend(g.iter().map(|e| r.guess_entry(e)));
            }
        }
        let own_seeds: Vec<&Seed> = p
            .items
            .iter()
            .filter_map(|(i, _)| match i {
                Item::Seed(s) => Some(s),
                _ => None,
            })
            .collect();
        let seeds = if own_seeds.is_empty() {
            self.global_seeds.iter().collect()
        } else {
            own_seeds
        };
        let own: HashSet<&str> = ps.iter().map(|d| d.name.name.as_str()).collect();
        b.seeds
            .extend(seeds.into_iter().map(|s| phase_seed(s, pname, &own)));
        // a phase runs forwards
        if !(is_number(ts) && is_number(te)) {
            let d = r.duration.clone().unwrap_or_else(|| number(1.0, *tspan));
            out.blocks.boundary.push(constraint(
                Some(&format!("{pname}.duration")),
                d,
                Rel::Ge,
                number(0.0, *tspan),
                *tspan,
            ));
        }
        let pairs = |v: &[VarDecl]| {
            v.iter()
                .map(|d| (qualified(pname, &d.name.name), d.name.name.clone()))
                .collect()
        };
        out.layout.push(PhaseLayout {
            name: pname.clone(),
            start: ts.clone(),
            end: te.clone(),
            states: pairs(&ps),
            controls: pairs(&pc),
        });
        r
    }

    /// A phase's renaming: its states, controls and definitions to their
    /// copies, its time to `ts + tau (te - ts)`, and its duration.
    #[allow(clippy::too_many_arguments)]
    fn phase_renamer(
        &self,
        pname: &str,
        ts: &Expr,
        te: &Expr,
        tspan: Span,
        ps: &[VarDecl],
        pc: &[VarDecl],
        pd: &[DefItem],
    ) -> Renamer {
        let duration = if is_zero(ts) {
            te.clone()
        } else {
            bin(BinOp::Sub, te.clone(), ts.clone(), tspan)
        };
        let tau = Expr {
            kind: ExprKind::Name(self.time.clone()),
            span: tspan,
        };
        let scaled = bin(BinOp::Mul, tau, duration.clone(), tspan);
        let clock = if is_zero(ts) {
            scaled
        } else {
            bin(BinOp::Add, ts.clone(), scaled, tspan)
        };
        let mut names: HashMap<String, Expr> = ps
            .iter()
            .chain(pc)
            .map(|d| d.name.name.clone())
            .chain(def_names(pd))
            .map(|n| {
                let copy = name_expr(&qualified(pname, &n), tspan);
                (n, copy)
            })
            .collect();
        names.insert(self.time.name.clone(), clock);
        Renamer {
            names,
            duration: Some(duration),
            ..Renamer::default()
        }
    }

    /// The renaming at the ends: `phase.x`, shared names at `t0` / `tf`,
    /// and integrals over every phase.
    fn ends_renamer(
        &self,
        phases: &[&Phase],
        layout: &[PhaseLayout],
        renamers: &[Renamer],
    ) -> Renamer {
        let n = phases.len();
        Renamer {
            phases: phases.iter().map(|p| p.name.name.clone()).collect(),
            copies: layout
                .iter()
                .map(|l| {
                    let names = l.states.iter().chain(&l.controls).map(|(_, u)| u.clone());
                    (l.name.clone(), names.collect())
                })
                .collect(),
            first: global_names(self, &phases[0].name.name),
            last: global_names(self, &phases[n - 1].name.name),
            integrals: renamers
                .iter()
                .map(|r| {
                    let d = r
                        .duration
                        .clone()
                        .unwrap_or_else(|| number(1.0, Span::default()));
                    (r.names.clone(), d)
                })
                .collect(),
            ..Renamer::default()
        }
    }

    /// The blocks outside the phases: the global initial and final blocks
    /// are the first phase's start and the last phase's end, `boundary` and
    /// the links are at the ends, a state's or control's guess is every
    /// phase's. Returns the links.
    fn end_blocks(
        &self,
        file: &File,
        renamers: &[Renamer],
        ends: &Renamer,
        out: &mut Blocks,
    ) -> Vec<ConItem> {
        let (first, last) = (&renamers[0], &renamers[renamers.len() - 1]);
        let none = HashSet::new();
        let mut links = Vec::new();
        let b = &mut out.blocks;
        for (item, _) in &file.items {
            match item {
                Item::Initial(v) => b
                    .initial
                    .extend(v.iter().map(|c| first.con_item(c, None, &none))),
                Item::Final(v) => b
                    .fin
                    .extend(v.iter().map(|c| last.con_item(c, None, &none))),
                Item::Boundary(v) => b
                    .boundary
                    .extend(v.iter().map(|c| ends.con_item(c, None, &none))),
                Item::Link(v) => links.extend(v.iter().map(|c| ends.con_item(c, None, &none))),
                Item::Guess(g) => {
                    for e in g {
                        if first.names.contains_key(&e.name.name) {
                            b.guess.extend(renamers.iter().map(|r| r.guess_entry(e)));
                        } else {
                            b.guess.push(e.clone());
                        }
                    }
                }
                _ => {}
            }
        }
        links
    }

    /// Continuity of the shared states and of time from each phase to the
    /// next, where no link names both copies.
    fn joins(&self, links: &[ConItem], out: &mut Blocks) {
        let mut linked: HashSet<String> = HashSet::new();
        for c in links {
            collect_names_con(c, &mut linked);
        }
        for k in 0..self.times.len().saturating_sub(1) {
            let (a, b) = (&self.times[k], &self.times[k + 1]);
            for d in &self.global_states {
                let (xa, xb) = (qualified(&a.0, &d.name.name), qualified(&b.0, &d.name.name));
                if !(linked.contains(&xa) && linked.contains(&xb)) {
                    let label = format!("{}->{}.{}", a.0, b.0, d.name.name);
                    out.blocks.boundary.push(joined(d, &label, &xa, &xb));
                }
            }
            if !same(&a.2, &b.1) {
                out.blocks.boundary.push(constraint(
                    Some(&format!("{}->{}.time", a.0, b.0)),
                    b.1.clone(),
                    Rel::Eq,
                    a.2.clone(),
                    b.3,
                ));
            }
        }
    }

    /// The lowered file: the blocks kept as they are, the objective at the
    /// ends, the normalized clock and the lowered blocks.
    fn assemble(&self, file: &File, ends: &Renamer, b: Lowered) -> Vec<(Item, Span)> {
        let mut out: Vec<(Item, Span)> = Vec::new();
        for (item, span) in &file.items {
            match item {
                Item::Objective(o) => out.push((
                    Item::Objective(Objective {
                        expr: ends.expr(&o.expr, &HashSet::new()),
                        ..o.clone()
                    }),
                    *span,
                )),
                Item::Constants(_)
                | Item::Parameters(_)
                | Item::Table(_)
                | Item::Function(_)
                | Item::Variables(_)
                | Item::Solver(_)
                | Item::Allow(_) => out.push((item.clone(), *span)),
                _ => {}
            }
        }
        let tspan = self.times[0].3;
        out.push((
            Item::Time(TimeDecl {
                name: self.time.clone(),
                unit: None,
                start: number(0.0, tspan),
                end: number(1.0, tspan),
                span: tspan,
            }),
            tspan,
        ));
        for item in [
            Item::States(b.states),
            Item::Controls(b.controls),
            Item::Define(b.defines),
            Item::Dynamics(b.dynamics),
            Item::Path(b.path),
            Item::Initial(b.initial),
            Item::Final(b.fin),
            Item::Boundary(b.boundary),
            Item::Guess(b.guess),
        ] {
            out.push((item, tspan));
        }
        out.extend(b.seeds.into_iter().map(|s| {
            let span = s.span;
            (Item::Seed(s), span)
        }));
        out
    }
}

/// Seed block `s` for phase `pname`: its plane and heading renamed to the
/// phase's copies of the states it names (`own`).
fn phase_seed(s: &Seed, pname: &str, own: &HashSet<&str>) -> Seed {
    let rename = |id: &Ident| Ident {
        name: if own.contains(id.name.as_str()) {
            qualified(pname, &id.name)
        } else {
            id.name.clone()
        },
        span: id.span,
    };
    let entries = s
        .entries
        .iter()
        .map(|e| {
            let value = match (&e.value, e.key.name.as_str()) {
                (SeedValue::Names(n), "plane") => SeedValue::Names(n.iter().map(rename).collect()),
                (
                    SeedValue::Expr(Expr {
                        kind: ExprKind::Name(n),
                        span,
                    }),
                    "plane" | "heading",
                ) => SeedValue::Expr(Expr {
                    kind: ExprKind::Name(rename(n)),
                    span: *span,
                }),
                (v, _) => v.clone(),
            };
            SeedEntry { value, ..e.clone() }
        })
        .collect();
    Seed {
        entries,
        phase: Some(pname.to_string()),
        ..s.clone()
    }
}

/// The entries of the blocks outside the phases (`global`), then those of
/// the phase's own blocks that `want` picks.
fn gathered<T: Clone>(
    global: &[T],
    items: &[(Item, Span)],
    want: fn(&Item) -> Option<&Vec<T>>,
) -> Vec<T> {
    global
        .iter()
        .chain(items.iter().filter_map(|(i, _)| want(i)).flatten())
        .cloned()
        .collect()
}

/// The lowered file's blocks as they are gathered.
#[derive(Default)]
struct Lowered {
    states: Vec<VarDecl>,
    controls: Vec<VarDecl>,
    defines: Vec<DefItem>,
    dynamics: Vec<DynItem>,
    path: Vec<ConItem>,
    initial: Vec<ConItem>,
    fin: Vec<ConItem>,
    boundary: Vec<ConItem>,
    guess: Vec<GuessEntry>,
    seeds: Vec<Seed>,
}

/// What the lowering gathers: the blocks and the phases' layout.
#[derive(Default)]
struct Blocks {
    blocks: Lowered,
    layout: Vec<PhaseLayout>,
}

/// `b.x(t0) = a.x(tf)` for a shared state `d`, component by component in
/// a loop over a vector's range.
fn joined(d: &VarDecl, label: &str, xa: &str, xb: &str) -> ConItem {
    let span = d.name.span;
    let index = d.range.as_ref().map(|_| name_expr("#k", span));
    let at = |name: &str, end: &str| {
        let mut head = name_expr(name, span);
        if let Some(k) = &index {
            head = Expr {
                kind: ExprKind::Index(Box::new(head), vec![k.clone()]),
                span,
            };
        }
        Expr {
            kind: ExprKind::Call(Box::new(head), vec![name_expr(end, span)]),
            span,
        }
    };
    let mut c = constraint(Some(label), at(xb, "t0"), Rel::Eq, at(xa, "tf"), span);
    if let (ConItem::Constraint(k), Some(i)) = (&mut c, &index) {
        if let Some(l) = k.label.as_mut() {
            l.indices.push(i.clone());
        }
    }
    match &d.range {
        Some((lo, hi)) => ConItem::For(
            vec![Iter {
                var: Ident {
                    name: "#k".into(),
                    span,
                },
                domain: IterDomain::Range(lo.clone(), hi.clone()),
                span,
            }],
            vec![c],
            span,
        ),
        None => c,
    }
}

/// The copies of the global states and controls in one phase, by the
/// names the user wrote.
fn global_names(plan: &Plan, phase: &str) -> HashMap<String, String> {
    plan.global_states
        .iter()
        .chain(&plan.global_controls)
        .map(|d| (d.name.name.clone(), qualified(phase, &d.name.name)))
        .collect()
}
