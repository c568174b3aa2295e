//! Names: states, controls, statics, definitions, indexing and fields.

use super::*;

impl<'a> Resolver<'a> {
    pub(super) fn unknown_name(&mut self, id: &Ident, sc: &Scope) {
        if let Some((lo, hi)) = self.vectors.get(&id.name).copied() {
            self.err(
                "E022",
                id.span,
                format!(
                    "'{}' is a vector ({lo}..{hi}); use one component, as {}[{lo}], or sum(k in {lo}..{hi}, {}[k])",
                    id.name, id.name, id.name
                ),
            );
            return;
        }
        if let Some((_, span)) = self
            .for_indices
            .iter()
            .find(|(n, _)| *n == id.name)
            .cloned()
        {
            let line = self.line(span);
            self.err(
                "E004",
                id.span,
                format!(
                    "'{}' is not defined here: it is only bound inside the for at line {line}",
                    id.name
                ),
            );
            return;
        }
        let mut cands: Vec<(String, String)> = self
            .globals
            .iter()
            .map(|(n, d)| (n.clone(), d.kind.noun().to_string()))
            .collect();
        for (n, _) in &sc.vars {
            cands.push((n.clone(), "local".into()));
        }
        cands.sort();
        let names: Vec<&str> = cands.iter().map(|(n, _)| n.as_str()).collect();
        let best = suggestions(&id.name, names.iter().copied(), 2);
        let mut msg = format!("unknown name '{}'", id.name);
        if !best.is_empty() {
            let parts: Vec<String> = best
                .iter()
                .map(|b| {
                    let kind = cands
                        .iter()
                        .find(|(n, _)| n == b)
                        .map(|(_, k)| k.clone())
                        .unwrap_or_default();
                    format!("'{b}' ({kind})")
                })
                .collect();
            msg.push_str(&format!("; did you mean {}?", parts.join(" or ")));
        }
        self.err("E001", id.span, msg).primary.message = "not declared".into();
    }

    pub(super) fn impure(&mut self, id: &Ident, kind: DeclKind, sc: &Scope) -> bool {
        if let Some(f) = &sc.func {
            if matches!(
                kind,
                DeclKind::State
                    | DeclKind::Control
                    | DeclKind::Static
                    | DeclKind::Definition
                    | DeclKind::TimeVar
            ) {
                self.err(
                    "E029",
                    id.span,
                    format!(
                        "function '{f}' uses {} '{}'; pass it as an argument",
                        kind.noun(),
                        id.name
                    ),
                );
                return true;
            }
        }
        false
    }

    pub(super) fn too_variable(&mut self, span: Span, what: &str) {
        let msg = if self.const_what.is_empty() {
            format!("{what} is not allowed in a constant expression")
        } else {
            format!("{} depends on {what}; it must be constant", self.const_what)
        };
        let code = self.const_code;
        let d = self.err(code, span, msg);
        if code == "E028" && what.starts_with("state") {
            d.helps
                .push("bounds must be constant — use a path constraint".into());
        }
    }

    pub(super) fn end_ex(&mut self, end: End, ctx: Ctx) -> Ex {
        let v = if end == End::T0 { self.t0 } else { self.tf };
        match v {
            EndVal::Fixed(x) => Ex::constant(x),
            EndVal::Static(i) if ctx == Ctx::Guess => {
                Ex::constant(self.static_guess_values.get(i).copied().unwrap_or(0.0))
            }
            EndVal::Static(i) => Ex::input(Input::Static(i), self.statics[i].range()),
        }
    }

    pub(super) fn time_range(&self) -> Range {
        let lo = match self.t0 {
            EndVal::Fixed(v) => v,
            EndVal::Static(i) => self.statics[i].lo,
        };
        let hi = match self.tf {
            EndVal::Fixed(v) => v,
            EndVal::Static(i) => self.statics[i].hi,
        };
        Range::new(lo, hi)
    }

    /// A state named in the context `ctx`: its value along the trajectory
    /// or at an end, or the diagnostic why it has none there.
    pub(super) fn state_value(&mut self, id: &Ident, index: usize, ctx: Ctx) -> Option<L> {
        let v = &self.states[index];
        let (range, unit) = (v.range(), v.unit);
        match ctx {
            Ctx::Path => Some(L {
                ex: Ex::input(Input::State(index), range),
                unit,
            }),
            Ctx::At(End::T0) => Some(L {
                ex: Ex::input(Input::State0(index), range),
                unit,
            }),
            Ctx::At(End::Tf) => Some(L {
                ex: Ex::input(Input::StateF(index), range),
                unit,
            }),
            Ctx::Endpoint => {
                let w = self.endpoint_what;
                let n = &id.name;
                self.err(
                            "E027",
                            id.span,
                            format!("state '{n}' used in {w} without a time point; write {n}(tf), {n}(t0) or integral(...)"),
                        );
                None
            }
            Ctx::Const => {
                self.too_variable(id.span, &format!("state '{}'", id.name));
                None
            }
            Ctx::Guess => {
                self.err(
                    "E090",
                    id.span,
                    format!(
                        "a guess may use t, constants and static variables, not state '{}'",
                        id.name
                    ),
                );
                None
            }
        }
    }

    /// A control named in the context `ctx`: only time-varying contexts
    /// have one.
    pub(super) fn control_value(&mut self, id: &Ident, index: usize, ctx: Ctx) -> Option<L> {
        let v = &self.controls[index];
        let (range, unit) = (v.range(), v.unit);
        match ctx {
            Ctx::Path => Some(L {
                ex: Ex::input(Input::Control(index), range),
                unit,
            }),
            Ctx::At(end) => {
                self.err(
                            "E027",
                            id.span,
                            format!(
                                "control '{}' has no value at {} in the Gauss transcription; add a state if you need it at the boundary",
                                id.name,
                                end.name()
                            ),
                        );
                None
            }
            Ctx::Endpoint => {
                let w = self.endpoint_what;
                self.err(
                            "E027",
                            id.span,
                            format!("control '{}' used in {w}; controls have no value at t0 or tf in the Gauss transcription — use integral(...)", id.name),
                        );
                None
            }
            Ctx::Const => {
                self.too_variable(id.span, &format!("control '{}'", id.name));
                None
            }
            Ctx::Guess => {
                self.err(
                    "E090",
                    id.span,
                    format!(
                        "a guess may use t, constants and static variables, not control '{}'",
                        id.name
                    ),
                );
                None
            }
        }
    }

    pub(super) fn lower_name(&mut self, id: &Ident, ctx: Ctx, sc: &Scope) -> Option<L> {
        if let Some(b) = sc.get(&id.name) {
            return Some(match b {
                Bind::Int(i) => L::lit(*i as f64),
                Bind::Val(l) => l.clone(),
            });
        }
        let Some(decl) = self.globals.get(&id.name).copied() else {
            return match id.name.as_str() {
                "pi" => Some(L::lit(std::f64::consts::PI)),
                "e" => Some(L::lit(std::f64::consts::E)),
                "inf" => Some(L::lit(f64::INFINITY)),
                "t0" | "tf" => {
                    let end = if id.name == "t0" { End::T0 } else { End::Tf };
                    if ctx == Ctx::Const
                        && matches!(
                            if end == End::T0 { self.t0 } else { self.tf },
                            EndVal::Static(_)
                        )
                    {
                        self.too_variable(id.span, &format!("the free time '{}'", id.name));
                        return None;
                    }
                    Some(L {
                        ex: self.end_ex(end, ctx),
                        unit: self.time_unit,
                    })
                }
                _ => {
                    if builtins::lookup(&id.name).is_some() {
                        self.err(
                            "E020",
                            id.span,
                            format!(
                                "'{}' is a built-in function; call it with arguments",
                                id.name
                            ),
                        );
                    } else {
                        self.unknown_name(id, sc);
                    }
                    None
                }
            };
        };
        if self.impure(id, decl.kind, sc) {
            return None;
        }
        match decl.kind {
            DeclKind::Constant | DeclKind::Parameter => self.value_of(decl.index, id.span),
            DeclKind::Table => {
                self.err(
                    "E022",
                    id.span,
                    format!(
                        "'{}' is a table; select a cell with {}[row].column",
                        id.name, id.name
                    ),
                );
                None
            }
            DeclKind::Function => {
                self.err(
                    "E020",
                    id.span,
                    format!("'{}' is a function; call it with arguments", id.name),
                );
                None
            }
            DeclKind::State => self.state_value(id, decl.index, ctx),
            DeclKind::Control => self.control_value(id, decl.index, ctx),
            DeclKind::Static => {
                let v = &self.statics[decl.index];
                let (range, unit) = (v.range(), v.unit);
                match ctx {
                    Ctx::Const => {
                        self.too_variable(id.span, &format!("static variable '{}'", id.name));
                        None
                    }
                    Ctx::Guess => Some(L {
                        ex: Ex::constant(
                            self.static_guess_values
                                .get(decl.index)
                                .copied()
                                .unwrap_or(0.0),
                        ),
                        unit,
                    }),
                    _ => Some(L {
                        ex: Ex::input(Input::Static(decl.index), range),
                        unit,
                    }),
                }
            }
            DeclKind::TimeVar => match ctx {
                Ctx::Path | Ctx::Guess => Some(L {
                    ex: Ex::input(Input::Time, self.time_range()),
                    unit: self.time_unit,
                }),
                Ctx::At(end) => Some(L {
                    ex: self.end_ex(end, ctx),
                    unit: self.time_unit,
                }),
                Ctx::Endpoint => {
                    let w = self.endpoint_what;
                    self.err(
                        "E027",
                        id.span,
                        format!(
                            "time '{}' used in {w} without a time point; write t0 or tf",
                            id.name
                        ),
                    );
                    None
                }
                Ctx::Const => {
                    self.too_variable(id.span, &format!("the time '{}'", id.name));
                    None
                }
            },
            DeclKind::Definition => {
                let fam = decl.index;
                if self.defs[fam].arity > 0 {
                    let a = self.defs[fam].arity;
                    self.err(
                        "E022",
                        id.span,
                        format!(
                            "'{}' takes {a} index{}, 0 given",
                            id.name,
                            if a == 1 { "" } else { "es" }
                        ),
                    );
                    return None;
                }
                self.lower_def(fam, vec![], id.span, ctx)
            }
        }
    }

    pub(super) fn lower_def(
        &mut self,
        fam: usize,
        key: Vec<i64>,
        span: Span,
        ctx: Ctx,
    ) -> Option<L> {
        let ctx = match ctx {
            Ctx::Const => {
                let name = self.def_names[fam].clone();
                self.too_variable(span, &format!("definition '{name}'"));
                return None;
            }
            Ctx::Endpoint => {
                let name = self.def_names[fam].clone();
                let w = self.endpoint_what;
                self.err(
                    "E027",
                    span,
                    format!("definition '{name}' used in {w} without a time point; write {name}(tf) or {name}(t0)"),
                );
                return None;
            }
            Ctx::Guess => {
                let name = self.def_names[fam].clone();
                self.err(
                    "E090",
                    span,
                    format!("a guess may not use definition '{name}'"),
                );
                return None;
            }
            c => c,
        };
        if let Some(l) = self.def_cache.get(&(fam, key.clone(), ctx)) {
            return Some(l.clone());
        }
        let name = self.def_names[fam].clone();
        let Some(inst) = self.defs[fam].instances.get(&key).cloned() else {
            let keys: Vec<String> = key.iter().map(|k| k.to_string()).collect();
            self.err(
                "E022",
                span,
                format!(
                    "'{name}[{}]' is not defined (index out of range)",
                    keys.join(", ")
                ),
            );
            return None;
        };
        if self.def_visiting.contains(&(fam, key.clone())) {
            let chain: Vec<String> = self
                .def_visiting
                .iter()
                .map(|(f, _)| self.def_names[*f].clone())
                .chain(std::iter::once(name.clone()))
                .collect();
            self.err(
                "E006",
                span,
                format!("definitions depend on each other: {}", chain.join(" -> ")),
            );
            return None;
        }
        self.def_visiting.push((fam, key.clone()));
        let mut sc = Scope::default();
        for (n, v) in &inst.env {
            sc.vars.push((n.clone(), Bind::Int(*v)));
        }
        let l = self.lower(&inst.entry.value, ctx, &sc);
        self.def_visiting.pop();
        let mut l = l?;
        let (declared, si) = self.unit_scaled(inst.entry.unit.as_ref());
        if si != 1.0 {
            if let (Some(u), Some(d)) = (inst.entry.unit.as_ref(), declared.known()) {
                let text = self.snippet(u.span);
                self.err(
                    "E074",
                    u.span,
                    format!(
                        "a definition is computed in SI units; annotate it with {} instead of {}",
                        d.si_text(),
                        text.trim().trim_start_matches(':').trim()
                    ),
                );
            }
        }
        if let (Some(a), Some(b)) = (declared.known(), l.unit.known()) {
            if a != b {
                self.err(
                    "E070",
                    inst.entry.value.span,
                    format!("definition '{name}' is declared in {a} but its value has unit {b}"),
                );
            }
        }
        if declared != U::Unknown {
            l.unit = declared;
        }
        self.def_cache.insert((fam, key, ctx), l.clone());
        Some(l)
    }

    pub(super) fn lower_index(
        &mut self,
        base: &Expr,
        idx: &[Expr],
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        let ExprKind::Name(id) = &base.kind else {
            self.err(
                "E022",
                base.span,
                "only a table or an indexed definition can be indexed",
            );
            return None;
        };
        if self.vectors.contains_key(&id.name) {
            let c = self.component(id, idx, span, sc)?;
            let e = Expr {
                kind: ExprKind::Name(c),
                span,
            };
            return self.lower(&e, ctx, sc);
        }
        match self.globals.get(&id.name).copied() {
            Some(Decl {
                kind: DeclKind::Definition,
                index,
                ..
            }) => {
                if self.impure(id, DeclKind::Definition, sc) {
                    return None;
                }
                let arity = self.defs[index].arity;
                if arity != idx.len() {
                    self.err(
                        "E022",
                        span,
                        format!(
                            "'{}' takes {arity} index{}, {} given",
                            id.name,
                            if arity == 1 { "" } else { "es" },
                            idx.len()
                        ),
                    );
                    return None;
                }
                let mut key = Vec::new();
                for i in idx {
                    key.push(self.const_int(i, "an index", sc)?);
                }
                self.lower_def(index, key, span, ctx)
            }
            Some(Decl {
                kind: DeclKind::Table,
                ..
            }) => {
                self.err(
                    "E022",
                    span,
                    format!(
                        "'{}' is a row of a table; select a column with .name",
                        self.snippet(span)
                    ),
                );
                None
            }
            Some(d) => {
                self.err(
                    "E022",
                    base.span,
                    format!(
                        "'{}' is {} {} and cannot be indexed",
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

    pub(super) fn lower_field(
        &mut self,
        base: &Expr,
        col: &Ident,
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        let _ = ctx;
        if let ExprKind::Name(tid) = &base.kind {
            if let Some(Decl {
                kind: DeclKind::Table,
                ..
            }) = self.globals.get(&tid.name).copied()
            {
                self.column_table(tid, col, sc)?;
                self.err(
                    "E023",
                    span,
                    format!(
                        "'{}.{}' is a whole column of table '{}'",
                        tid.name, col.name, tid.name
                    ),
                )
                .helps
                .push(format!(
                    "pass it as the data of spline(...) or interp(...), or pick one row with {}[k].{}",
                    tid.name, col.name
                ));
                return None;
            }
        }
        let ExprKind::Index(tb, idx) = &base.kind else {
            self.err(
                "E023",
                span,
                format!(
                    "'.{}' selects a column of a table row, as in obs[k].{}",
                    col.name, col.name
                ),
            );
            return None;
        };
        let ExprKind::Name(tid) = &tb.kind else {
            self.err("E022", tb.span, "only a table can be indexed here");
            return None;
        };
        let t = self.table_named(tid, sc)?;
        if idx.len() != 1 {
            self.err(
                "E022",
                base.span,
                format!(
                    "table '{}' takes 1 row index, {} given",
                    tid.name,
                    idx.len()
                ),
            );
            return None;
        }
        let row = self.const_int(&idx[0], "a row index", sc)?;
        let nrows = self.tables[t].cells.len();
        if row < 1 || row as usize > nrows {
            self.err(
                "E022",
                idx[0].span,
                format!(
                    "table '{}' has {nrows} rows; index {row} is out of range",
                    tid.name
                ),
            );
            return None;
        }
        let c = self.column_index(t, tid, col)?;
        if c >= self.tables[t].cells[row as usize - 1].len() {
            return None;
        }
        self.cell_of(t, row as usize - 1, c, span)
    }
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn unknown_names_are_named() {
        assert_eq!(codes_of("u + w", ""), vec!["E001"]);
        // a definition is a name too, with its unit
        assert!(codes_of("a", "a = 2 * u;").is_empty());
    }
}
