//! Declarations: names, variables with their bounds, scales and units,
//! and the time.

use super::*;

impl<'a> Resolver<'a> {
    pub(super) fn declare(&mut self, id: &Ident, kind: DeclKind, index: usize) {
        if let Some(b) = builtins::lookup(&id.name) {
            let is_time_end = matches!(id.name.as_str(), "t0" | "tf") && kind == DeclKind::Static;
            if !is_time_end {
                let msg = match id.name.as_str() {
                    "tf" => "'tf' is reserved for the final time; use it in 'time t in [0, tf]' and declare it in variables { }".to_string(),
                    "t0" => "'t0' is reserved for the initial time; use it in 'time t in [t0, tf]' and declare it in variables { }".to_string(),
                    n => format!("'{n}' is a built-in {} and cannot be declared", b.noun()),
                };
                self.err("E003", id.span, msg).primary.message = "reserved name".into();
                return;
            }
        }
        if let Some(prev) = self.globals.get(&id.name) {
            let line = self.line(prev.span);
            let (k, span) = (prev.kind, prev.span);
            self.err(
                "E002",
                id.span,
                format!(
                    "'{}' is already declared as {} {} (line {line})",
                    id.name,
                    k.article(),
                    k.noun()
                ),
            )
            .secondary
            .push(crate::diagnostics::Label {
                span,
                message: "first declared here".into(),
            });
            return;
        }
        self.globals.insert(
            id.name.clone(),
            Decl {
                kind,
                index,
                span: id.span,
            },
        );
    }

    pub(super) fn collect(&mut self, file: &'a ast::File) {
        for (item, _) in &file.items {
            match item {
                Item::Constants(v) | Item::Parameters(v) => {
                    let is_param = matches!(item, Item::Parameters(_));
                    for d in v {
                        let kind = if is_param {
                            DeclKind::Parameter
                        } else {
                            DeclKind::Constant
                        };
                        self.declare(&d.name, kind, self.values.len());
                        self.values.push(ValueData {
                            decl: d,
                            is_param,
                            slot: Slot::Pending,
                        });
                    }
                }
                Item::Table(t) => {
                    self.declare(&t.name, DeclKind::Table, self.tables.len());
                    let mut columns = Vec::new();
                    let mut col_si = Vec::new();
                    let mut seen = HashSet::new();
                    for c in &t.columns {
                        if !seen.insert(c.name.name.clone()) {
                            self.err(
                                "E002",
                                c.name.span,
                                format!(
                                    "table '{}' has two columns named '{}'",
                                    t.name.name, c.name.name
                                ),
                            );
                        }
                        let (u, si) = self.unit_scaled(c.unit.as_ref());
                        columns.push((c.name.name.clone(), u));
                        col_si.push(si);
                    }
                    for row in &t.rows {
                        if row.cells.len() != t.columns.len() {
                            self.err(
                                "E022",
                                row.span,
                                format!(
                                    "table '{}' has {} columns but this row has {} cells",
                                    t.name.name,
                                    t.columns.len(),
                                    row.cells.len()
                                ),
                            );
                        }
                    }
                    let cells = t
                        .rows
                        .iter()
                        .map(|r| vec![Slot::Pending; r.cells.len()])
                        .collect();
                    self.tables.push(TableData {
                        ast: t,
                        columns,
                        col_si,
                        cells,
                    });
                }
                Item::Function(f) => {
                    self.declare(&f.name, DeclKind::Function, self.functions.len());
                    self.functions.push(f);
                    let mut seen = HashSet::new();
                    for p in &f.params {
                        if !seen.insert(p.name.clone()) {
                            self.err(
                                "E002",
                                p.span,
                                format!(
                                    "function '{}' has two parameters named '{}'",
                                    f.name.name, p.name
                                ),
                            );
                        }
                    }
                }
                Item::Time(t) => {
                    self.declare(&t.name, DeclKind::TimeVar, 0);
                }
                Item::Variables(v) => {
                    for d in v {
                        self.declare(&d.name, DeclKind::Static, self.statics.len());
                        let v = self.var_stub(d);
                        self.statics.push(v);
                    }
                }
                Item::States(v) => {
                    for d in v {
                        self.declare(&d.name, DeclKind::State, self.states.len());
                        let v = self.var_stub(d);
                        self.states.push(v);
                    }
                }
                Item::Controls(v) => {
                    for d in v {
                        self.declare(&d.name, DeclKind::Control, self.controls.len());
                        let v = self.var_stub(d);
                        self.controls.push(v);
                    }
                }
                Item::Define(items) => self.collect_defs(items),
                _ => {}
            }
        }
    }

    pub(super) fn var_stub(&mut self, d: &VarDecl) -> VarData {
        let (unit, si) = self.unit_scaled(d.unit.as_ref());
        VarData {
            name: d.name.name.clone(),
            unit,
            si,
            written_unit: d
                .unit
                .as_ref()
                .map(|u| self.src.snippet(u.span).trim().to_string()),
            unit_text: self.unit_text(d.unit.as_ref(), unit, si),
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            scale: None,
            description: d.description.clone(),
            span: d.name.span,
        }
    }

    pub(super) fn collect_defs(&mut self, items: &'a [DefItem]) {
        for it in items {
            match it {
                DefItem::For(iters, inner, _) => {
                    for i in iters {
                        self.for_indices.push((i.var.name.clone(), i.var.span));
                    }
                    self.collect_defs(inner);
                }
                DefItem::Entry(e) => {
                    if let Some(&Decl {
                        kind: DeclKind::Definition,
                        index,
                        ..
                    }) = self.globals.get(&e.name.name)
                    {
                        // another member of a family: arity must agree
                        if self.defs[index].arity != e.indices.len() || e.indices.is_empty() {
                            self.declare(&e.name, DeclKind::Definition, 0);
                        }
                        continue;
                    }
                    self.declare(&e.name, DeclKind::Definition, self.defs.len());
                    self.def_names.push(e.name.name.clone());
                    self.defs.push(DefFamily {
                        arity: e.indices.len(),
                        span: e.name.span,
                        instances: HashMap::new(),
                    });
                }
            }
        }
    }

    /// The dimension of an annotation and the SI value of one of its unit.
    pub(super) fn unit_scaled(&mut self, u: Option<&Unit>) -> (U, f64) {
        match u {
            None => (U::Unknown, 1.0),
            Some(u) => match eval_unit_scaled(u, &mut self.diags) {
                Some((d, si)) => (U::Known(d), si),
                None => (U::Unknown, 1.0),
            },
        }
    }

    /// The unit shown with a value in the outputs: as written when it is
    /// SI, else the SI unit the value was converted to.
    pub(super) fn unit_text(&self, u: Option<&Unit>, unit: U, si: f64) -> Option<String> {
        let u = u?;
        match unit.known() {
            // deg is the one dimensionless unit converted: to rad
            Some(d) if si != 1.0 && d.is_none() => Some("rad".into()),
            Some(d) if si != 1.0 => Some(d.si_text()),
            _ => Some(self.src.snippet(u.span).trim().to_string()),
        }
    }

    /// Bounds and scales of the variables and the time declaration; the
    /// header and the objectives, for later.
    pub(super) fn declarations(
        &mut self,
        file: &'a ast::File,
    ) -> (Option<&'a ast::Header>, Vec<&'a ast::Objective>) {
        let mut header = None;
        let mut time_decls = Vec::new();
        let mut objectives = Vec::new();
        let mut var_decls: Vec<(&'a VarDecl, DeclKind)> = Vec::new();
        if let Some(h) = &file.header {
            header = Some(h);
        }
        for (item, span) in &file.items {
            match item {
                Item::Time(t) => time_decls.push((t, *span)),
                Item::Objective(o) => objectives.push(o),
                Item::Variables(v) => var_decls.extend(v.iter().map(|d| (d, DeclKind::Static))),
                Item::States(v) => var_decls.extend(v.iter().map(|d| (d, DeclKind::State))),
                Item::Controls(v) => var_decls.extend(v.iter().map(|d| (d, DeclKind::Control))),
                _ => {}
            }
        }
        for (d, kind) in &var_decls {
            self.var_bounds(d, *kind);
        }

        // time
        if time_decls.is_empty() {
            self.err(
                "E005",
                Span::new(0, 0),
                "no time declaration: add e.g. 'time t in [0, tf];'",
            );
        }
        if time_decls.len() > 1 {
            let lines: Vec<String> = time_decls
                .iter()
                .map(|(_, s)| self.line(*s).to_string())
                .collect();
            let span = time_decls[1].1;
            self.err(
                "E005",
                span,
                format!(
                    "two time declarations (lines {}); a problem has exactly one",
                    lines.join(", ")
                ),
            );
        }
        if let Some((t, _)) = time_decls.first() {
            self.time_decl(t);
        }

        (header, objectives)
    }

    pub(super) fn var_bounds(&mut self, d: &'a VarDecl, kind: DeclKind) {
        let Some(Decl { index, kind: k, .. }) = self.globals.get(&d.name.name).copied() else {
            return;
        };
        if k != kind {
            return;
        }
        let what = format!("bound of '{}'", d.name.name);
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let unit = self.var(kind, index).unit;
        if let Some((a, b)) = &d.bounds {
            let la = self.lower_const(a, &what);
            let lb = self.lower_const(b, &what);
            for (l, e) in [(&la, a), (&lb, b)] {
                if let (Some((_, u)), Some(du)) = (l, unit.known()) {
                    if let Some(x) = u.known() {
                        if x != du {
                            self.err(
                                "E070",
                                e.span,
                                format!("'{}' is in {du} but this bound has unit {x}", d.name.name),
                            );
                        }
                    }
                }
            }
            if let (Some((x, ux)), Some((y, uy))) = (la, lb) {
                let si = self.var(kind, index).si;
                lo = in_declared(x, ux, si);
                hi = in_declared(y, uy, si);
                if lo > hi {
                    self.err(
                        "E040",
                        a.span.to(b.span),
                        format!(
                            "{} '{}': lower bound {} is greater than upper bound {}",
                            kind.noun(),
                            d.name.name,
                            fmt_num(lo),
                            fmt_num(hi)
                        ),
                    );
                } else if lo == hi && matches!(kind, DeclKind::State | DeclKind::Control) {
                    let n = &d.name.name;
                    let msg = format!(
                        "{} '{n}' has equal bounds [{}, {}]: it is fixed; remove it or use a parameter",
                        kind.noun(),
                        fmt_num(lo),
                        fmt_num(hi)
                    );
                    self.warn("W041", a.span.to(b.span), msg);
                }
            }
        }
        let mut scale = None;
        if let Some(s) = &d.scale {
            if let Some((v, u)) = self.lower_const(s, &format!("scale of '{}'", d.name.name)) {
                let v = in_declared(v, u, self.var(kind, index).si);
                if !(v > 0.0 && v.is_finite()) {
                    self.err(
                        "E096",
                        s.span,
                        format!(
                            "the scale of '{}' must be a positive number, found {}",
                            d.name.name,
                            fmt_num(v)
                        ),
                    );
                } else {
                    scale = Some(v);
                }
            }
        }
        let v = self.var_mut(kind, index);
        v.lo = lo;
        v.hi = hi;
        v.scale = scale;
    }

    pub(super) fn var(&self, kind: DeclKind, i: usize) -> &VarData {
        match kind {
            DeclKind::State => &self.states[i],
            DeclKind::Control => &self.controls[i],
            _ => &self.statics[i],
        }
    }

    pub(super) fn var_mut(&mut self, kind: DeclKind, i: usize) -> &mut VarData {
        match kind {
            DeclKind::State => &mut self.states[i],
            DeclKind::Control => &mut self.controls[i],
            _ => &mut self.statics[i],
        }
    }

    pub(super) fn time_decl(&mut self, t: &'a TimeDecl) {
        self.time_name = t.name.name.clone();
        let (unit, tsi) = self.unit_scaled(t.unit.as_ref());
        self.time_unit = unit;
        self.time_unit_text = self.unit_text(t.unit.as_ref(), unit, tsi);
        let end_of = |r: &mut Self, e: &Expr, which: &str| -> Option<EndVal> {
            if let ExprKind::Name(id) = &e.kind {
                if let Some(Decl {
                    kind: DeclKind::Static,
                    index,
                    ..
                }) = r.globals.get(&id.name).copied()
                {
                    let v = r.statics[index].clone();
                    if !(v.lo.is_finite() && v.hi.is_finite()) {
                        r.err(
                            "E050",
                            id.span,
                            format!(
                                "'{}' must have finite bounds when used as the {which} time",
                                id.name
                            ),
                        )
                        .helps
                        .push(format!(
                            "declare e.g. 'variables {{ {}: s in [0.1, 100]; }}'",
                            id.name
                        ));
                    }
                    if let (Some(a), Some(b)) = (v.unit.known(), r.time_unit.known()) {
                        if a != b {
                            r.err(
                                "E070",
                                id.span,
                                format!("'{}' is in {a} but the time is in {b}", id.name),
                            );
                        }
                    }
                    return Some(EndVal::Static(index));
                }
                if matches!(id.name.as_str(), "t0" | "tf") && !r.globals.contains_key(&id.name) {
                    r.err(
                        "E001",
                        id.span,
                        format!("'{}' is not declared: a free {which} time is a static variable, declare it in variables {{ }}", id.name),
                    )
                    .helps
                    .push(format!("add 'variables {{ {}: s in [0.1, 100]; }}'", id.name));
                    return None;
                }
            }
            r.lower_const(e, &format!("the {which} time"))
                .map(|(v, u)| EndVal::Fixed(in_declared(v, u, tsi)))
        };
        let s = end_of(self, &t.start, "initial");
        let f = end_of(self, &t.end, "final");
        if let Some(s) = s {
            self.t0 = s;
        }
        if let Some(f) = f {
            self.tf = f;
        }
        // a declared `tf` / `t0` must be the end it names (with phases, the
        // normalized clock's ends are 0 and 1 and the phases' ends are statics)
        let ends = if self.phased {
            vec![]
        } else {
            vec![("t0", self.t0), ("tf", self.tf)]
        };
        for (name, end) in ends {
            if let Some(Decl {
                kind: DeclKind::Static,
                index,
                span,
            }) = self.globals.get(name).copied()
            {
                if !matches!(end, EndVal::Static(i) if i == index) {
                    self.err(
                        "E003",
                        span,
                        format!(
                            "'{name}' is reserved for the {} time; use it in 'time t in [t0, tf]'",
                            if name == "t0" { "initial" } else { "final" }
                        ),
                    );
                }
            }
        }
        match (self.t0, self.tf) {
            (EndVal::Fixed(a), EndVal::Fixed(b)) if a >= b => {
                self.err(
                    "E052",
                    t.span,
                    format!(
                        "empty time horizon: t0 = {} is not less than tf = {}",
                        fmt_num(a),
                        fmt_num(b)
                    ),
                );
            }
            (EndVal::Fixed(a), EndVal::Static(i)) if self.statics[i].lo <= a => {
                let n = self.statics[i].name.clone();
                let span = t.end.span;
                self.warn(
                    "W051",
                    span,
                    format!("'{n}' may reach {} (= t0); the transcription degenerates — use a small positive lower bound such as {}", fmt_num(a), fmt_num(a + 0.1)),
                );
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn a_name_is_declared_once() {
        assert!(codes_of("u", "x = 2 * u;").contains(&"E002"));
    }
}
