//! The renaming of the phases' lowering: a phase body's names to its
//! copies and its time to its clock, `phase.x` and shared names at the
//! ends, integrals over every phase; and the small syntax-tree builders
//! the lowering uses.

use crate::ast::*;
use crate::diagnostics::Diagnostic;
use std::collections::{HashMap, HashSet};

/// What one phase's copies are called: `phase.name` for its states,
/// controls and definitions.
pub(super) fn qualified(phase: &str, name: &str) -> String {
    format!("{phase}.{name}")
}

/// Renames a phase body's names to its copies, or, at the ends (`phases`
/// set), `phase.x` to the copy and `x(t0)` / `x(tf)` of a shared state to
/// the first / last phase's copy.
#[derive(Default)]
pub(super) struct Renamer {
    /// Names replaced by an expression: the copies and the time.
    pub(super) names: HashMap<String, Expr>,
    /// The phase's duration, for `der(x)` in a path constraint.
    pub(super) duration: Option<Expr>,
    /// The phase names, for `phase.x` at the ends, with the names each
    /// phase has copies of.
    pub(super) phases: HashSet<String>,
    pub(super) copies: HashMap<String, HashSet<String>>,
    /// What cannot be renamed: `phase.x` of a name the phase lacks.
    pub(super) errors: std::cell::RefCell<Vec<Diagnostic>>,
    pub(super) first: HashMap<String, String>,
    pub(super) last: HashMap<String, String>,
    /// Per phase, its renaming and duration, for `integral(...)` at the ends.
    pub(super) integrals: Vec<(HashMap<String, Expr>, Expr)>,
}

impl Renamer {
    pub(super) fn expr(&self, e: &Expr, shadow: &HashSet<String>) -> Expr {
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

    pub(super) fn call(&self, e: &Expr, f: &Expr, args: &[Expr], shadow: &HashSet<String>) -> Expr {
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

    pub(super) fn cond(&self, c: &Cond, shadow: &HashSet<String>) -> Cond {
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
    pub(super) fn iters(
        &self,
        iters: &[Iter],
        shadow: &HashSet<String>,
    ) -> (Vec<Iter>, HashSet<String>) {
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
    pub(super) fn con_item(
        &self,
        c: &ConItem,
        phase: Option<&str>,
        shadow: &HashSet<String>,
    ) -> ConItem {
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

    pub(super) fn dyn_item(&self, d: &DynItem, shadow: &HashSet<String>) -> DynItem {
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

    pub(super) fn def_item(&self, d: &DefItem, phase: &str, shadow: &HashSet<String>) -> DefItem {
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

    pub(super) fn guess_entry(&self, g: &GuessEntry) -> GuessEntry {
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
pub(super) fn def_names(items: &[DefItem]) -> Vec<String> {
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
pub(super) fn collect_names_con(c: &ConItem, out: &mut HashSet<String>) {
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

pub(super) fn collect_names(e: &Expr, out: &mut HashSet<String>) {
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
pub(super) fn simple_end(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Number(_) | ExprKind::Quantity(..) | ExprKind::Name(_) => true,
        ExprKind::Unary(_, a) => matches!(a.kind, ExprKind::Number(_) | ExprKind::Quantity(..)),
        _ => false,
    }
}

/// The value of a plain number, negated or not (`None` for anything else).
pub(super) fn number_value(e: &Expr) -> Option<f64> {
    match &e.kind {
        ExprKind::Number(v) => Some(*v),
        ExprKind::Unary(UnOp::Neg, a) => number_value(a).map(|v| -v),
        ExprKind::Unary(UnOp::Pos, a) => number_value(a),
        _ => None,
    }
}

/// A number written for a phase's time is in the time's unit: it becomes
/// that quantity, so the clock converts it as the time would have.
pub(super) fn with_unit(e: &Expr, unit: &Option<Unit>) -> Expr {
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

pub(super) fn is_number(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Number(_) | ExprKind::Quantity(..) => true,
        ExprKind::Unary(_, a) => is_number(a),
        _ => false,
    }
}

pub(super) fn is_zero(e: &Expr) -> bool {
    matches!(e.kind, ExprKind::Number(v) | ExprKind::Quantity(v, _) if v == 0.0)
}

/// Two time ends written the same (a number or a name).
pub(super) fn same(a: &Expr, b: &Expr) -> bool {
    match (&a.kind, &b.kind) {
        (ExprKind::Number(x), ExprKind::Number(y)) => x == y,
        (ExprKind::Quantity(x, u), ExprKind::Quantity(y, v)) => x == y && u.expr == v.expr,
        (ExprKind::Name(x), ExprKind::Name(y)) => x.name == y.name,
        _ => false,
    }
}

pub(super) fn number(v: f64, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Number(v),
        span,
    }
}

pub(super) fn name_expr(name: &str, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Name(Ident {
            name: name.to_string(),
            span,
        }),
        span,
    }
}

pub(super) fn bin(op: BinOp, a: Expr, b: Expr, span: Span) -> Expr {
    Expr {
        kind: ExprKind::Binary(op, Box::new(a), Box::new(b)),
        span,
    }
}

pub(super) fn constraint(label: Option<&str>, a: Expr, rel: Rel, b: Expr, span: Span) -> ConItem {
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
