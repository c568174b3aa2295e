//! The equations of `dynamics { }` and `der(x)` elsewhere.

use super::*;

impl<'a> Resolver<'a> {
    /// The state that `der(id)` differentiates, or the diagnostic why not.
    pub(super) fn der_target(&mut self, id: &Ident, sc: &Scope) -> Option<usize> {
        match self.globals.get(&id.name).copied() {
            Some(Decl {
                kind: DeclKind::State,
                index,
                ..
            }) => Some(index),
            Some(Decl {
                kind: DeclKind::Control,
                span,
                ..
            }) => {
                let d = Diagnostic::error("E012", id.span, "der() applied to a control")
                    .with_label("only states have derivatives")
                    .with_secondary(span, format!("'{}' is declared here as a control", id.name))
                    .with_help(format!(
                        "to model actuator dynamics, move '{}' to states {{ }} and add a control for its command",
                        id.name
                    ));
                self.diags.push(d);
                None
            }
            Some(d) => {
                let extra = if d.kind == DeclKind::Static {
                    "; its derivative is zero by definition"
                } else {
                    ""
                };
                self.err(
                    "E013",
                    id.span,
                    format!(
                        "der() applied to '{}', {} {}{extra}",
                        id.name,
                        d.kind.article(),
                        d.kind.noun()
                    ),
                );
                None
            }
            None => {
                self.unknown_name(id, sc);
                None
            }
        }
    }

    pub(super) fn lower_der(&mut self, arg: &Expr, span: Span, ctx: Ctx, sc: &Scope) -> Option<L> {
        let comp;
        let id = match &arg.kind {
            ExprKind::Name(id) => id,
            ExprKind::Index(base, idx) if matches!(&base.kind, ExprKind::Name(v) if self.vectors.contains_key(&v.name)) =>
            {
                let ExprKind::Name(v) = &base.kind else {
                    return None;
                };
                comp = self.component(v, idx, arg.span, sc)?;
                &comp
            }
            _ => {
                self.err("E013", arg.span, "der() takes the name of a state");
                return None;
            }
        };
        let state = self.der_target(id, sc)?;
        if let Some(cur) = self.in_dynamics {
            let cur_name = self.states[cur].name.clone();
            self.err(
                "E014",
                span,
                format!("der({}) may not appear on the right-hand side of der({cur_name}); implicit ODEs are not supported in v1", id.name),
            );
            return None;
        }
        if ctx != Ctx::Path {
            self.err(
                "E028",
                span,
                "der() is only available in time-varying contexts (path, define, integral)",
            );
            return None;
        }
        self.dyn_rhs.get(state).cloned().flatten()
    }

    /// The right-hand side of every state's equation.
    pub(super) fn dynamics(&mut self, file: &'a ast::File) {
        let nx = self.states.len();
        self.dyn_rhs = vec![None; nx];
        let mut dyn_eqs: Vec<Option<&'a DynEq>> = vec![None; nx];
        for (item, _) in &file.items {
            if let Item::Dynamics(items) = item {
                self.dynamics_items(items, &Scope::default(), &mut dyn_eqs);
            }
        }
        for i in 0..nx {
            if dyn_eqs[i].is_none() {
                let n = self.states[i].name.clone();
                let span = self.states[i].span;
                self.err(
                    "E010",
                    span,
                    format!("state '{n}' has no equation in dynamics {{ }}"),
                )
                .helps
                .push(format!("every state needs exactly one 'der({n}) = ...;'"));
            }
        }
    }

    /// The equations of `dynamics { }`, each `for` expanded in its scope.
    pub(super) fn dynamics_items(
        &mut self,
        items: &'a [DynItem],
        sc: &Scope,
        seen: &mut [Option<&'a DynEq>],
    ) {
        for it in items {
            match it {
                DynItem::Eq(eq) => self.dynamics_eq(eq, sc, seen),
                DynItem::For(iters, inner, _) => {
                    let Some(combos) = self.expand_iters(iters, sc) else {
                        continue;
                    };
                    for combo in combos {
                        let mut s = sc.clone();
                        for (n, v) in combo {
                            s.vars.push((n, Bind::Int(v)));
                        }
                        self.dynamics_items(inner, &s, seen);
                    }
                }
            }
        }
    }

    pub(super) fn dynamics_eq(
        &mut self,
        eq: &'a DynEq,
        sc: &Scope,
        seen: &mut [Option<&'a DynEq>],
    ) {
        let comp;
        let id = match &eq.index {
            Some(k) => {
                let Some(c) = self.component(&eq.state, std::slice::from_ref(k), eq.lhs_span, sc)
                else {
                    return;
                };
                comp = c;
                &comp
            }
            None => &eq.state,
        };
        let Some(state) = self.der_target(id, sc) else {
            return;
        };
        if let Some(prev) = seen[state] {
            let line = self.line(prev.span);
            self.err(
                "E011",
                eq.lhs_span,
                format!(
                    "second equation for der({}) (first at line {line})",
                    id.name
                ),
            );
            return;
        }
        seen[state] = Some(eq);
        let mut mass = 1.0;
        let mut mass_unit = U::Literal;
        if let Some(m) = &eq.mass {
            self.const_code = "E015";
            let what = format!("the coefficient of der({})", id.name);
            let r = self.lower_const_in(m, &what, sc);
            self.const_code = "E028";
            match r {
                Some((v, u)) if v != 0.0 && v.is_finite() => {
                    mass = v;
                    mass_unit = u;
                }
                Some((v, _)) => {
                    self.err(
                        "E015",
                        m.span,
                        format!(
                            "{what} must be a nonzero constant expression; '{}' evaluates to {}",
                            self.snippet(m.span),
                            fmt_num(v)
                        ),
                    );
                    return;
                }
                None => return,
            }
        }
        self.in_dynamics = Some(state);
        let terms = sum_terms(&eq.rhs);
        let mut acc: Option<Ex> = None;
        let mut unit = U::Literal;
        let mut ok = true;
        let lhs_unit = match (mass_unit, self.states[state].unit, self.time_unit) {
            (m, U::Known(x), U::Known(t)) if m != U::Unknown => {
                let m = m.known().unwrap_or(Dim::NONE);
                Some(m.times(x).over(t))
            }
            _ => None,
        };
        let mut reported = false;
        for (neg, term) in terms {
            let Some(l) = self.lower(term, Ctx::Path, sc) else {
                ok = false;
                continue;
            };
            if let (Some(want), Some(got)) = (lhs_unit, l.unit.known()) {
                if want != got && !reported {
                    reported = true;
                    let lhs = if eq.mass.is_some() {
                        self.snippet(eq.lhs_span)
                    } else {
                        format!("der({})", id.name)
                    };
                    let d = Diagnostic::error(
                        "E071",
                        term.span,
                        format!("unit mismatch in the dynamics of '{}': {lhs} has unit {want} but this term has unit {got}", id.name),
                    )
                    .with_label(got.to_string())
                    .with_secondary(eq.lhs_span, want.to_string())
                    .with_note(format!("every term must have the unit of the left side, {want}"));
                    self.diags.push(d);
                }
            } else if !reported {
                if let (Some(a), Some(b)) = (unit.known(), l.unit.known()) {
                    if a != b {
                        reported = true;
                        self.err(
                            "E071",
                            term.span,
                            format!("unit mismatch in the dynamics of '{}': terms have units {a} and {b}", id.name),
                        );
                    }
                }
            }
            unit = join_units(unit, l.unit);
            let ex = if neg { Ex::un(UFn::Neg, l.ex) } else { l.ex };
            acc = Some(match acc {
                None => ex,
                Some(a) => Ex::add(a, ex),
            });
        }
        self.in_dynamics = None;
        if !ok {
            return;
        }
        let rhs = acc.unwrap_or_else(|| Ex::constant(0.0));
        let rhs = if mass != 1.0 {
            Ex::div(rhs, Ex::constant(mass))
        } else {
            rhs
        };
        let unit = match (unit, mass_unit) {
            (U::Known(a), U::Known(m)) => U::Known(a.over(m)),
            (u, U::Literal) => u,
            _ => U::Unknown,
        };
        self.dyn_rhs[state] = Some(L { ex: rhs, unit });
    }
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn each_term_has_the_unit_of_its_derivative() {
        assert!(codes_of("u - v / 1 [s]", "").is_empty());
        assert!(codes_of("u + x", "").contains(&"E071"));
    }
}
