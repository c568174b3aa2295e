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

use crate::ast::*;
use crate::diagnostics::Diagnostic;
use std::collections::{HashMap, HashSet};

/// What one phase's copies are called: `phase.name` for its states,
/// controls and definitions.
fn qualified(phase: &str, name: &str) -> String {
    format!("{phase}.{name}")
}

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
                Item::Seed(s) => errs.push(
                    Diagnostic::error(
                        "E100",
                        s.span,
                        "seed blocks are not supported with phases yet",
                    )
                    .with_label("a later version of the language")
                    .with_help("the phases start from the default guess and the `guess` blocks"),
                ),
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
                [t] => {
                    if plan.time.name.is_empty() {
                        plan.time = t.name.clone();
                    } else if t.name.name != plan.time.name {
                        errs.push(
                            Diagnostic::error(
                                "E100",
                                t.name.span,
                                format!(
                                    "phase '{}' calls its time '{}'; the first phase calls it '{}'",
                                    p.name.name, t.name.name, plan.time.name
                                ),
                            )
                            .with_help("every phase names its time the same"),
                        );
                    }
                    for e in [&t.start, &t.end] {
                        if !simple_end(e) {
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
                    plan.times.push((
                        p.name.name.clone(),
                        with_unit(&t.start, &t.unit),
                        with_unit(&t.end, &t.unit),
                        t.span,
                    ));
                }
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

    /// The lowered file's items and the phases' layout.
    fn lowered(
        &self,
        file: &File,
        phases: &[&Phase],
    ) -> (Vec<(Item, Span)>, Vec<PhaseLayout>, Vec<Diagnostic>) {
        let n = phases.len();
        let mut out: Vec<(Item, Span)> = Vec::new();
        let (mut states, mut controls, mut defines) = (Vec::new(), Vec::new(), Vec::new());
        let (mut dynamics, mut path, mut initial, mut fin, mut guess) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut boundary = Vec::new();
        let mut layout = Vec::new();
        let names: HashSet<String> = phases.iter().map(|p| p.name.name.clone()).collect();
        let mut renamers = Vec::with_capacity(n);
        for (k, p) in phases.iter().enumerate() {
            let (pname, ts, te, tspan) = &self.times[k];
            let local = |f: fn(&Item) -> Option<&Vec<VarDecl>>| -> Vec<VarDecl> {
                p.items
                    .iter()
                    .filter_map(|(i, _)| f(i))
                    .flatten()
                    .cloned()
                    .collect()
            };
            let ps: Vec<VarDecl> = self
                .global_states
                .iter()
                .cloned()
                .chain(local(|i| match i {
                    Item::States(v) => Some(v),
                    _ => None,
                }))
                .collect();
            let pc: Vec<VarDecl> = self
                .global_controls
                .iter()
                .cloned()
                .chain(local(|i| match i {
                    Item::Controls(v) => Some(v),
                    _ => None,
                }))
                .collect();
            let pd: Vec<DefItem> = self
                .global_defines
                .iter()
                .cloned()
                .chain(p.items.iter().flat_map(|(i, _)| match i {
                    Item::Define(v) => v.clone(),
                    _ => Vec::new(),
                }))
                .collect();
            let duration = if is_zero(ts) {
                te.clone()
            } else {
                bin(BinOp::Sub, te.clone(), ts.clone(), *tspan)
            };
            let tau = Expr {
                kind: ExprKind::Name(self.time.clone()),
                span: *tspan,
            };
            let clock = if is_zero(ts) {
                bin(BinOp::Mul, tau, duration.clone(), *tspan)
            } else {
                bin(
                    BinOp::Add,
                    ts.clone(),
                    bin(BinOp::Mul, tau, duration.clone(), *tspan),
                    *tspan,
                )
            };
            let mut map: HashMap<String, Expr> = HashMap::new();
            let mut copy_names = |decls: &[String]| {
                for d in decls {
                    map.insert(
                        d.clone(),
                        Expr {
                            kind: ExprKind::Name(Ident {
                                name: qualified(pname, d),
                                span: *tspan,
                            }),
                            span: *tspan,
                        },
                    );
                }
            };
            copy_names(&ps.iter().map(|d| d.name.name.clone()).collect::<Vec<_>>());
            copy_names(&pc.iter().map(|d| d.name.name.clone()).collect::<Vec<_>>());
            copy_names(&def_names(&pd));
            map.insert(self.time.name.clone(), clock);
            let r = Renamer {
                names: map,
                duration: Some(duration.clone()),
                ..Renamer::default()
            };
            let rename_decl = |d: &VarDecl| VarDecl {
                name: Ident {
                    name: qualified(pname, &d.name.name),
                    span: d.name.span,
                },
                ..d.clone()
            };
            states.extend(ps.iter().map(rename_decl));
            controls.extend(pc.iter().map(rename_decl));
            defines.extend(pd.iter().map(|d| r.def_item(d, pname, &HashSet::new())));
            let own_dynamics: Vec<DynItem> = p
                .items
                .iter()
                .flat_map(|(i, _)| match i {
                    Item::Dynamics(v) => v.clone(),
                    _ => Vec::new(),
                })
                .collect();
            let dyns = if own_dynamics.is_empty() {
                &self.global_dynamics
            } else {
                &own_dynamics
            };
            dynamics.extend(dyns.iter().map(|d| r.dyn_item(d, &HashSet::new())));
            let own = |want: fn(&Item) -> Option<&Vec<ConItem>>| -> Vec<ConItem> {
                p.items
                    .iter()
                    .filter_map(|(i, _)| want(i))
                    .flatten()
                    .cloned()
                    .collect()
            };
            let prefix = Some(pname.as_str());
            path.extend(
                self.global_path
                    .iter()
                    .chain(&own(|i| match i {
                        Item::Path(v) => Some(v),
                        _ => None,
                    }))
                    .map(|c| r.con_item(c, prefix, &HashSet::new())),
            );
            initial.extend(
                own(|i| match i {
                    Item::Initial(v) => Some(v),
                    _ => None,
                })
                .iter()
                .map(|c| r.con_item(c, prefix, &HashSet::new())),
            );
            fin.extend(
                own(|i| match i {
                    Item::Final(v) => Some(v),
                    _ => None,
                })
                .iter()
                .map(|c| r.con_item(c, prefix, &HashSet::new())),
            );
            for (i, _) in &p.items {
                if let Item::Guess(g) = i {
                    guess.extend(g.iter().map(|e| r.guess_entry(e)));
                }
            }
            // a phase runs forwards
            if !(is_number(ts) && is_number(te)) {
                boundary.push(constraint(
                    Some(&format!("{pname}.duration")),
                    duration.clone(),
                    Rel::Ge,
                    number(0.0, *tspan),
                    *tspan,
                ));
            }
            layout.push(PhaseLayout {
                name: pname.clone(),
                start: ts.clone(),
                end: te.clone(),
                states: ps
                    .iter()
                    .map(|d| (qualified(pname, &d.name.name), d.name.name.clone()))
                    .collect(),
                controls: pc
                    .iter()
                    .map(|d| (qualified(pname, &d.name.name), d.name.name.clone()))
                    .collect(),
            });
            renamers.push((r, duration));
        }
        // the ends: the global initial and final blocks are the first
        // phase's start and the last phase's end
        let (first, last) = (&renamers[0].0, &renamers[n - 1].0);
        let ends = Renamer {
            phases: names.clone(),
            copies: layout
                .iter()
                .map(|l: &PhaseLayout| {
                    let names = l.states.iter().chain(&l.controls).map(|(_, u)| u.clone());
                    (l.name.clone(), names.collect())
                })
                .collect(),
            first: global_names(self, &phases[0].name.name),
            last: global_names(self, &phases[n - 1].name.name),
            integrals: renamers
                .iter()
                .map(|(r, d)| (r.names.clone(), d.clone()))
                .collect(),
            ..Renamer::default()
        };
        let mut links = Vec::new();
        for (item, _) in &file.items {
            match item {
                Item::Initial(v) => {
                    initial.extend(v.iter().map(|c| first.con_item(c, None, &HashSet::new())))
                }
                Item::Final(v) => {
                    fin.extend(v.iter().map(|c| last.con_item(c, None, &HashSet::new())))
                }
                Item::Boundary(v) => {
                    boundary.extend(v.iter().map(|c| ends.con_item(c, None, &HashSet::new())))
                }
                Item::Link(v) => {
                    links.extend(v.iter().map(|c| ends.con_item(c, None, &HashSet::new())))
                }
                Item::Guess(g) => {
                    // a state's or control's guess is every phase's; a
                    // static's is the static's
                    for e in g {
                        if first.names.contains_key(&e.name.name) {
                            guess.extend(renamers.iter().map(|(r, _)| r.guess_entry(e)));
                        } else {
                            guess.push(e.clone());
                        }
                    }
                }
                _ => {}
            }
        }
        // continuity of the shared states and of time, where no link says otherwise
        let mut linked: HashSet<String> = HashSet::new();
        for c in &links {
            collect_names_con(c, &mut linked);
        }
        for k in 0..n.saturating_sub(1) {
            let (a, b) = (&self.times[k], &self.times[k + 1]);
            for d in &self.global_states {
                let (xa, xb) = (qualified(&a.0, &d.name.name), qualified(&b.0, &d.name.name));
                if linked.contains(&xa) && linked.contains(&xb) {
                    continue;
                }
                // a vector's components are joined in a loop over its range
                let index = d.range.as_ref().map(|_| name_expr("#k", d.name.span));
                let at = |name: &str, end: &str| {
                    let mut head = name_expr(name, d.name.span);
                    if let Some(k) = &index {
                        head = Expr {
                            kind: ExprKind::Index(Box::new(head), vec![k.clone()]),
                            span: d.name.span,
                        };
                    }
                    Expr {
                        kind: ExprKind::Call(Box::new(head), vec![name_expr(end, d.name.span)]),
                        span: d.name.span,
                    }
                };
                let mut joined = constraint(
                    Some(&format!("{}->{}.{}", a.0, b.0, d.name.name)),
                    at(&xb, "t0"),
                    Rel::Eq,
                    at(&xa, "tf"),
                    d.name.span,
                );
                if let (ConItem::Constraint(c), Some(k)) = (&mut joined, &index) {
                    if let Some(l) = c.label.as_mut() {
                        l.indices.push(k.clone());
                    }
                }
                boundary.push(match &d.range {
                    Some((lo, hi)) => ConItem::For(
                        vec![Iter {
                            var: Ident {
                                name: "#k".into(),
                                span: d.name.span,
                            },
                            domain: IterDomain::Range(lo.clone(), hi.clone()),
                            span: d.name.span,
                        }],
                        vec![joined],
                        d.name.span,
                    ),
                    None => joined,
                });
            }
            if !same(&a.2, &b.1) {
                boundary.push(constraint(
                    Some(&format!("{}->{}.time", a.0, b.0)),
                    b.1.clone(),
                    Rel::Eq,
                    a.2.clone(),
                    b.3,
                ));
            }
        }
        boundary.extend(links);
        let tspan = self.times[0].3;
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
            Item::States(states),
            Item::Controls(controls),
            Item::Define(defines),
            Item::Dynamics(dynamics),
            Item::Path(path),
            Item::Initial(initial),
            Item::Final(fin),
            Item::Boundary(boundary),
            Item::Guess(guess),
        ] {
            out.push((item, tspan));
        }
        let errors = ends.errors.take();
        (out, layout, errors)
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

/// Renames a phase body's names to its copies, or, at the ends (`phases`
/// set), `phase.x` to the copy and `x(t0)` / `x(tf)` of a shared state to
/// the first / last phase's copy.
#[derive(Default)]
struct Renamer {
    /// Names replaced by an expression: the copies and the time.
    names: HashMap<String, Expr>,
    /// The phase's duration, for `der(x)` in a path constraint.
    duration: Option<Expr>,
    /// The phase names, for `phase.x` at the ends, with the names each
    /// phase has copies of.
    phases: HashSet<String>,
    copies: HashMap<String, HashSet<String>>,
    /// What cannot be renamed: `phase.x` of a name the phase lacks.
    errors: std::cell::RefCell<Vec<Diagnostic>>,
    first: HashMap<String, String>,
    last: HashMap<String, String>,
    /// Per phase, its renaming and duration, for `integral(...)` at the ends.
    integrals: Vec<(HashMap<String, Expr>, Expr)>,
}

impl Renamer {
    fn expr(&self, e: &Expr, shadow: &HashSet<String>) -> Expr {
        let kind = match &e.kind {
            ExprKind::Name(n) if !shadow.contains(&n.name) => {
                if let Some(rep) = self.names.get(&n.name) {
                    return Expr {
                        kind: rep.kind.clone(),
                        span: e.span,
                    };
                }
                e.kind.clone()
            }
            ExprKind::Number(_) | ExprKind::Quantity(..) | ExprKind::Name(_) => e.kind.clone(),
            ExprKind::Unary(op, a) => ExprKind::Unary(*op, Box::new(self.expr(a, shadow))),
            ExprKind::Binary(op, a, b) => ExprKind::Binary(
                *op,
                Box::new(self.expr(a, shadow)),
                Box::new(self.expr(b, shadow)),
            ),
            ExprKind::Call(f, args) => return self.call(e, f, args, shadow),
            ExprKind::Index(b, idx) => ExprKind::Index(
                Box::new(self.expr(b, shadow)),
                idx.iter().map(|x| self.expr(x, shadow)).collect(),
            ),
            ExprKind::Field(b, m) => match &b.kind {
                ExprKind::Name(q) if self.phases.contains(&q.name) && !shadow.contains(&q.name) => {
                    let known = self
                        .copies
                        .get(&q.name)
                        .is_some_and(|c| c.contains(&m.name));
                    if !known {
                        let mut have: Vec<&String> =
                            self.copies.get(&q.name).into_iter().flatten().collect();
                        have.sort();
                        let list: Vec<&str> = have.iter().map(|s| s.as_str()).collect();
                        self.errors.borrow_mut().push(
                            Diagnostic::error(
                                "E100",
                                m.span,
                                format!("phase '{}' has no state or control '{}'", q.name, m.name),
                            )
                            .with_help(format!("it has: {}", list.join(", "))),
                        );
                    }
                    ExprKind::Name(Ident {
                        name: qualified(&q.name, &m.name),
                        span: e.span,
                    })
                }
                _ => ExprKind::Field(Box::new(self.expr(b, shadow)), m.clone()),
            },
            ExprKind::Array(xs) => {
                ExprKind::Array(xs.iter().map(|x| self.expr(x, shadow)).collect())
            }
            ExprKind::If(c, a, b) => ExprKind::If(
                Box::new(self.cond(c, shadow)),
                Box::new(self.expr(a, shadow)),
                Box::new(self.expr(b, shadow)),
            ),
            ExprKind::Sum(iters, body) => {
                let (iters, inner) = self.iters(iters, shadow);
                ExprKind::Sum(iters, Box::new(self.expr(body, &inner)))
            }
        };
        Expr { kind, span: e.span }
    }

    fn call(&self, e: &Expr, f: &Expr, args: &[Expr], shadow: &HashSet<String>) -> Expr {
        let head = match &f.kind {
            ExprKind::Name(n) if !shadow.contains(&n.name) => Some(n.name.as_str()),
            _ => None,
        };
        let args_r: Vec<Expr> = args.iter().map(|x| self.expr(x, shadow)).collect();
        match (head, args) {
            (Some("der"), [_]) if self.duration.is_some() => {
                // d/dt = (d/dtau) / duration
                let d = self.duration.clone().unwrap_or_else(|| number(1.0, e.span));
                let inner = Expr {
                    kind: ExprKind::Call(Box::new(f.clone()), args_r),
                    span: e.span,
                };
                bin(BinOp::Div, inner, d, e.span)
            }
            (Some("integral"), [body]) if !self.integrals.is_empty() => {
                // over every phase: the sum of duration x integrand, in tau
                let mut total: Option<Expr> = None;
                for (names, d) in &self.integrals {
                    let r = Renamer {
                        names: names.clone(),
                        ..Renamer::default()
                    };
                    let term = bin(BinOp::Mul, d.clone(), r.expr(body, shadow), e.span);
                    total = Some(match total {
                        None => term,
                        Some(t) => bin(BinOp::Add, t, term, e.span),
                    });
                }
                Expr {
                    kind: ExprKind::Call(Box::new(f.clone()), total.into_iter().collect()),
                    span: e.span,
                }
            }
            (
                Some(n),
                [Expr {
                    kind: ExprKind::Name(end),
                    ..
                }],
            ) if self.first.contains_key(n) && (end.name == "t0" || end.name == "tf") => {
                let copy = if end.name == "t0" {
                    &self.first[n]
                } else {
                    &self.last[n]
                };
                Expr {
                    kind: ExprKind::Call(Box::new(name_expr(copy, f.span)), args.to_vec()),
                    span: e.span,
                }
            }
            _ => {
                // `q[k](t0)` of a shared vector: the first or last phase's copy
                if let (ExprKind::Index(b, idx), [end]) = (&f.kind, args) {
                    if let (ExprKind::Name(n), ExprKind::Name(end)) = (&b.kind, &end.kind) {
                        let which = match end.name.as_str() {
                            "t0" => self.first.get(&n.name),
                            "tf" => self.last.get(&n.name),
                            _ => None,
                        };
                        if let Some(copy) = which.filter(|_| !shadow.contains(&n.name)) {
                            let head = Expr {
                                kind: ExprKind::Index(
                                    Box::new(name_expr(copy, b.span)),
                                    idx.iter().map(|x| self.expr(x, shadow)).collect(),
                                ),
                                span: f.span,
                            };
                            return Expr {
                                kind: ExprKind::Call(Box::new(head), args.to_vec()),
                                span: e.span,
                            };
                        }
                    }
                }
                Expr {
                    kind: ExprKind::Call(Box::new(self.expr(f, shadow)), args_r),
                    span: e.span,
                }
            }
        }
    }

    fn cond(&self, c: &Cond, shadow: &HashSet<String>) -> Cond {
        match c {
            Cond::Or(v) => Cond::Or(v.iter().map(|x| self.cond(x, shadow)).collect()),
            Cond::And(v) => Cond::And(v.iter().map(|x| self.cond(x, shadow)).collect()),
            Cond::Not(x) => Cond::Not(Box::new(self.cond(x, shadow))),
            Cond::Cmp(op, a, b, s) => {
                Cond::Cmp(*op, self.expr(a, shadow), self.expr(b, shadow), *s)
            }
            Cond::Bare(x) => Cond::Bare(self.expr(x, shadow)),
        }
    }

    /// The loop's domains renamed, and the names its variables hide.
    fn iters(&self, iters: &[Iter], shadow: &HashSet<String>) -> (Vec<Iter>, HashSet<String>) {
        let mut inner = shadow.clone();
        let out = iters
            .iter()
            .map(|it| {
                let domain = match &it.domain {
                    IterDomain::Range(a, b) => {
                        IterDomain::Range(self.expr(a, &inner), self.expr(b, &inner))
                    }
                    d => d.clone(),
                };
                inner.insert(it.var.name.clone());
                Iter {
                    domain,
                    ..it.clone()
                }
            })
            .collect();
        (out, inner)
    }

    /// A constraint with its label prefixed by `phase` (for a phase's path,
    /// initial and final blocks).
    fn con_item(&self, c: &ConItem, phase: Option<&str>, shadow: &HashSet<String>) -> ConItem {
        match c {
            ConItem::For(iters, items, span) => {
                let (iters, inner) = self.iters(iters, shadow);
                ConItem::For(
                    iters,
                    items
                        .iter()
                        .map(|x| self.con_item(x, phase, &inner))
                        .collect(),
                    *span,
                )
            }
            ConItem::Constraint(k) => {
                let label = k.label.as_ref().map(|l| Label {
                    name: Ident {
                        name: match phase {
                            Some(p) => qualified(p, &l.name.name),
                            None => l.name.name.clone(),
                        },
                        span: l.name.span,
                    },
                    indices: l.indices.iter().map(|x| self.expr(x, shadow)).collect(),
                    span: l.span,
                });
                ConItem::Constraint(Box::new(Constraint {
                    label,
                    first: self.expr(&k.first, shadow),
                    second: self.expr(&k.second, shadow),
                    rest: k.rest.as_ref().map(|(r, x)| (*r, self.expr(x, shadow))),
                    ..(**k).clone()
                }))
            }
        }
    }

    fn dyn_item(&self, d: &DynItem, shadow: &HashSet<String>) -> DynItem {
        match d {
            DynItem::For(iters, items, span) => {
                let (iters, inner) = self.iters(iters, shadow);
                DynItem::For(
                    iters,
                    items.iter().map(|x| self.dyn_item(x, &inner)).collect(),
                    *span,
                )
            }
            DynItem::Eq(q) => {
                let state = match self.names.get(&q.state.name).map(|e| &e.kind) {
                    Some(ExprKind::Name(n)) => Ident {
                        name: n.name.clone(),
                        span: q.state.span,
                    },
                    _ => q.state.clone(),
                };
                // dx/dtau = duration x dx/dt
                let d = self.duration.clone().unwrap_or_else(|| number(1.0, q.span));
                let rhs = bin(BinOp::Mul, d, self.expr(&q.rhs, shadow), q.rhs.span);
                DynItem::Eq(Box::new(DynEq {
                    mass: q.mass.as_ref().map(|m| self.expr(m, shadow)),
                    state,
                    index: q.index.as_ref().map(|x| self.expr(x, shadow)),
                    rhs,
                    ..(**q).clone()
                }))
            }
        }
    }

    fn def_item(&self, d: &DefItem, phase: &str, shadow: &HashSet<String>) -> DefItem {
        match d {
            DefItem::For(iters, items, span) => {
                let (iters, inner) = self.iters(iters, shadow);
                DefItem::For(
                    iters,
                    items
                        .iter()
                        .map(|x| self.def_item(x, phase, &inner))
                        .collect(),
                    *span,
                )
            }
            DefItem::Entry(e) => {
                let mut inner = shadow.clone();
                inner.extend(e.indices.iter().map(|i| i.name.clone()));
                DefItem::Entry(DefEntry {
                    name: Ident {
                        name: qualified(phase, &e.name.name),
                        span: e.name.span,
                    },
                    value: self.expr(&e.value, &inner),
                    ..e.clone()
                })
            }
        }
    }

    fn guess_entry(&self, g: &GuessEntry) -> GuessEntry {
        let name = match self.names.get(&g.name.name).map(|e| &e.kind) {
            Some(ExprKind::Name(n)) => Ident {
                name: n.name.clone(),
                span: g.name.span,
            },
            _ => g.name.clone(),
        };
        GuessEntry {
            name,
            value: self.expr(&g.value, &HashSet::new()),
            ..g.clone()
        }
    }
}

/// The names the definitions declare.
fn def_names(items: &[DefItem]) -> Vec<String> {
    let mut out = Vec::new();
    for d in items {
        match d {
            DefItem::For(_, inner, _) => out.extend(def_names(inner)),
            DefItem::Entry(e) => out.push(e.name.name.clone()),
        }
    }
    out
}

/// Every name in a constraint (to see which copies a link joins).
fn collect_names_con(c: &ConItem, out: &mut HashSet<String>) {
    match c {
        ConItem::For(_, items, _) => items.iter().for_each(|x| collect_names_con(x, out)),
        ConItem::Constraint(k) => {
            collect_names(&k.first, out);
            collect_names(&k.second, out);
            if let Some((_, x)) = &k.rest {
                collect_names(x, out);
            }
        }
    }
}

fn collect_names(e: &Expr, out: &mut HashSet<String>) {
    match &e.kind {
        ExprKind::Name(n) => {
            out.insert(n.name.clone());
        }
        ExprKind::Number(_) | ExprKind::Quantity(..) => {}
        ExprKind::Unary(_, a) => collect_names(a, out),
        ExprKind::Binary(_, a, b) => {
            collect_names(a, out);
            collect_names(b, out);
        }
        ExprKind::Call(f, args) | ExprKind::Index(f, args) => {
            collect_names(f, out);
            args.iter().for_each(|x| collect_names(x, out));
        }
        ExprKind::Field(b, _) => collect_names(b, out),
        ExprKind::Array(xs) => xs.iter().for_each(|x| collect_names(x, out)),
        ExprKind::If(_, a, b) => {
            collect_names(a, out);
            collect_names(b, out);
        }
        ExprKind::Sum(_, body) => collect_names(body, out),
    }
}

/// A phase's end as the language allows it: a number (with a unit or
/// not, negated or not) or a name.
fn simple_end(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Number(_) | ExprKind::Quantity(..) | ExprKind::Name(_) => true,
        ExprKind::Unary(_, a) => matches!(a.kind, ExprKind::Number(_) | ExprKind::Quantity(..)),
        _ => false,
    }
}

/// The value of a plain number, negated or not (`None` for anything else).
fn number_value(e: &Expr) -> Option<f64> {
    match &e.kind {
        ExprKind::Number(v) => Some(*v),
        ExprKind::Unary(UnOp::Neg, a) => number_value(a).map(|v| -v),
        ExprKind::Unary(UnOp::Pos, a) => number_value(a),
        _ => None,
    }
}

/// A number written for a phase's time is in the time's unit: it becomes
/// that quantity, so the clock converts it as the time would have.
fn with_unit(e: &Expr, unit: &Option<Unit>) -> Expr {
    let Some(u) = unit else { return e.clone() };
    match &e.kind {
        ExprKind::Number(v) => Expr {
            kind: ExprKind::Quantity(*v, u.clone()),
            span: e.span,
        },
        ExprKind::Unary(op, a) => Expr {
            kind: ExprKind::Unary(*op, Box::new(with_unit(a, unit))),
            span: e.span,
        },
        _ => e.clone(),
    }
}

fn is_number(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Number(_) | ExprKind::Quantity(..) => true,
        ExprKind::Unary(_, a) => is_number(a),
        _ => false,
    }
}

fn is_zero(e: &Expr) -> bool {
    matches!(e.kind, ExprKind::Number(v) | ExprKind::Quantity(v, _) if v == 0.0)
}

/// Two time ends written the same (a number or a name).
fn same(a: &Expr, b: &Expr) -> bool {
    match (&a.kind, &b.kind) {
        (ExprKind::Number(x), ExprKind::Number(y)) => x == y,
        (ExprKind::Quantity(x, u), ExprKind::Quantity(y, v)) => x == y && u.expr == v.expr,
        (ExprKind::Name(x), ExprKind::Name(y)) => x.name == y.name,
        _ => false,
    }
}

fn number(v: f64, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Number(v),
        span,
    }
}

fn name_expr(name: &str, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Name(Ident {
            name: name.to_string(),
            span,
        }),
        span,
    }
}

fn bin(op: BinOp, a: Expr, b: Expr, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Binary(op, Box::new(a), Box::new(b)),
        span,
    }
}

fn constraint(label: Option<&str>, a: Expr, rel: Rel, b: Expr, span: Span) -> ConItem {
    ConItem::Constraint(Box::new(Constraint {
        label: label.map(|l| Label {
            name: Ident {
                name: l.to_string(),
                span,
            },
            indices: Vec::new(),
            span,
        }),
        first: a,
        rel1: (rel, span),
        second: b,
        rest: None,
        span,
    }))
}
