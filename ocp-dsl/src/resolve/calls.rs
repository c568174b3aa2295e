//! Calls: builtins, smooth forms, integrals, time points and inlined functions.

use super::*;

impl<'a> Resolver<'a> {
    pub(super) fn arity_error(
        &mut self,
        name: &str,
        want: usize,
        got: usize,
        span: Span,
        hint: &str,
        def_line: Option<usize>,
    ) {
        let mut msg = format!(
            "{name} takes {want} argument{}{hint} but {got} {} given",
            if want == 1 { "" } else { "s" },
            if got == 1 { "was" } else { "were" }
        );
        if let Some(l) = def_line {
            msg.push_str(&format!(" (definition at line {l})"));
        }
        self.err("E020", span, msg);
    }

    pub(super) fn lower_call(
        &mut self,
        f: &Expr,
        args: &[Expr],
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        // `cx[1](tf)`: a timed member of a definition family; `q[2](tf)`
        // of a vector
        if let ExprKind::Index(base, idx) = &f.kind {
            if let ExprKind::Name(id) = &base.kind {
                if self.vectors.contains_key(&id.name) {
                    let c = self.component(id, idx, f.span, sc)?;
                    let e = Expr {
                        kind: ExprKind::Name(c),
                        span: f.span,
                    };
                    return self.lower_call(&e, args, span, ctx, sc);
                }
                if matches!(self.globals.get(&id.name), Some(d) if d.kind == DeclKind::Definition) {
                    return self.time_point(f, args, span, ctx, sc);
                }
            }
        }
        let ExprKind::Name(id) = &f.kind else {
            self.err(
                "E021",
                f.span,
                format!("'{}' cannot be called", self.snippet(f.span)),
            );
            return None;
        };
        if let Some(b) = sc.get(&id.name) {
            let what = if matches!(b, Bind::Int(_)) {
                "a loop index"
            } else {
                "a local value"
            };
            self.err(
                "E021",
                id.span,
                format!("'{}' is {what} and cannot be called", id.name),
            );
            return None;
        }
        if let Some(d) = self.globals.get(&id.name).copied() {
            return match d.kind {
                DeclKind::Function => self.inline(d.index, args, span, ctx, sc),
                DeclKind::State | DeclKind::Control | DeclKind::Definition => {
                    self.time_point(f, args, span, ctx, sc)
                }
                k => {
                    self.err(
                        "E021",
                        id.span,
                        format!(
                            "'{}' is {} {} and cannot be called",
                            id.name,
                            k.article(),
                            k.noun()
                        ),
                    );
                    None
                }
            };
        }
        let Some(b) = builtins::lookup(&id.name) else {
            let mut names: Vec<&str> = builtins::FUNCTIONS.iter().map(|b| b.name).collect();
            let fnames: Vec<String> = self
                .globals
                .iter()
                .filter(|(_, d)| d.kind == DeclKind::Function)
                .map(|(n, _)| n.clone())
                .collect();
            names.extend(fnames.iter().map(|s| s.as_str()));
            let best = suggestions(&id.name, names, 1);
            let mut msg = format!("unknown function '{}'", id.name);
            if let Some(s) = best.first() {
                msg.push_str(&format!("; did you mean '{s}'?"));
            }
            self.err("E001", id.span, msg);
            return None;
        };
        if b.is_constant() {
            self.err(
                "E021",
                id.span,
                format!("'{}' is a built-in constant and cannot be called", id.name),
            );
            return None;
        }
        if args.len() != b.arity {
            self.arity_error(&id.name, b.arity, args.len(), span, b.signature, None);
            return None;
        }
        self.builtin(b, id, args, span, ctx, sc)
    }

    pub(super) fn builtin(
        &mut self,
        b: &Builtin,
        id: &Ident,
        args: &[Expr],
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        match b.name {
            "der" => return self.lower_der(&args[0], span, ctx, sc),
            "integral" => return self.lower_integral(&args[0], span, ctx, sc),
            "linear" | "interp" if ctx != Ctx::Guess => {
                self.err(
                    "E092",
                    id.span,
                    format!("{}() is only allowed in guess {{ }}", b.name),
                );
                return None;
            }
            "linear" => {
                let a = self.lower(&args[0], Ctx::Const, sc);
                let c = self.lower(&args[1], Ctx::Const, sc);
                let (a, c) = (a?, c?);
                let tau = Ex::input(Input::Tau, Range::new(0.0, 1.0));
                let ex = Ex::add(a.ex.clone(), Ex::mul(Ex::sub(c.ex, a.ex), tau));
                return Some(L { ex, unit: a.unit });
            }
            "interp" => return self.lower_interp(args, span, sc),
            "spline" => return self.lower_spline(args, span, ctx, sc),
            "spline2" => return self.lower_spline2(args, span, ctx, sc),
            _ => {}
        }
        let mut ls = Vec::new();
        for a in args {
            ls.push(self.lower(a, ctx, sc));
        }
        let ls: Vec<L> = ls.into_iter().collect::<Option<Vec<_>>>()?;
        let out = self.elementary(b, id, args, &ls, span)?;
        let inputs: Vec<&Ex> = ls.iter().map(|l| &l.ex).collect();
        let what = match b.name {
            "sqrt" => format!(
                "sqrt of a negative number ({})",
                inputs[0].as_const().map(fmt_num).unwrap_or_default()
            ),
            "log" | "log10" => format!(
                "log of a non-positive number ({})",
                inputs[0].as_const().map(fmt_num).unwrap_or_default()
            ),
            _ => "domain error".to_string(),
        };
        self.check_domain(&out.ex, &inputs, span, &what);
        Some(out)
    }

    /// The functions of the catalogue applied to their lowered arguments,
    /// with the unit rules and the smoothness lints of each.
    pub(super) fn elementary(
        &mut self,
        b: &Builtin,
        id: &Ident,
        args: &[Expr],
        ls: &[L],
        span: Span,
    ) -> Option<L> {
        let dimless = |r: &mut Self, l: &L, s: Span| {
            if let Some(d) = l.unit.known() {
                if !d.is_none() {
                    r.err(
                        "E072",
                        s,
                        format!(
                            "the argument of {}() must be dimensionless, found {d} (in '{}')",
                            b.name,
                            r.snippet(span)
                        ),
                    );
                }
            }
        };
        let nonsmooth = |r: &mut Self, l: &L| {
            if l.ex.depends_on_inputs() {
                let d = Diagnostic::warning(
                    "W080",
                    span,
                    format!(
                        "{}() of a decision-dependent expression is not twice differentiable",
                        b.name
                    ),
                );
                Some(d)
            } else {
                let _ = r;
                None
            }
        };
        let un = |f: UFn, l: &L| Ex::un(f, l.ex.clone());
        let out = match b.name {
            "sqrt" => {
                let unit = match ls[0].unit {
                    U::Known(d) => U::Known(d.pow(Ratio::new(1, 2))),
                    u => u,
                };
                let r = ls[0].ex.range();
                if ls[0].ex.depends_on_inputs() && r.lo <= 0.0 {
                    self.warn(
                        "W083",
                        span,
                        format!("'{}' is not differentiable where its argument is 0; the dual-number evaluator returns NaN there", self.snippet(span)),
                    )
                    .helps
                    .push("use sqrt(z + eps^2) or keep z away from 0".into());
                }
                L {
                    ex: un(UFn::Sqrt, &ls[0]),
                    unit,
                }
            }
            "exp" | "log" | "log10" | "sin" | "cos" | "tan" | "asin" | "acos" | "atan" | "sinh"
            | "cosh" | "tanh" => {
                dimless(self, &ls[0], args[0].span);
                let f = match b.name {
                    "exp" => UFn::Exp,
                    "log" => UFn::Ln,
                    "log10" => UFn::Log10,
                    "sin" => UFn::Sin,
                    "cos" => UFn::Cos,
                    "tan" => UFn::Tan,
                    "asin" => UFn::Asin,
                    "acos" => UFn::Acos,
                    "atan" => UFn::Atan,
                    "sinh" => UFn::Sinh,
                    "cosh" => UFn::Cosh,
                    _ => UFn::Tanh,
                };
                if matches!(f, UFn::Ln | UFn::Log10)
                    && ls[0].ex.depends_on_inputs()
                    && ls[0].ex.range().lo <= 0.0
                {
                    self.warn(
                        "W083",
                        span,
                        format!("'{}' is undefined where its argument is <= 0; the range of the argument over the bounds includes 0", self.snippet(span)),
                    );
                }
                L {
                    ex: un(f, &ls[0]),
                    unit: U::Known(Dim::NONE),
                }
            }
            "abs" => {
                let ex = un(UFn::Abs, &ls[0]);
                if let Some(d) = nonsmooth(self, &ls[0]) {
                    let d = d
                        .with_label("kink at 0")
                        .with_help(format!("use smooth_abs({}, eps) with a small positive eps (e.g. a parameter eps = 1e-3)", self.snippet(args[0].span)));
                    self.pending_abs.push((ex.clone(), d));
                }
                L {
                    ex,
                    unit: ls[0].unit,
                }
            }
            "sign" => {
                if let Some(d) = nonsmooth(self, &ls[0]) {
                    self.lints
                        .push(d.with_help("use smooth_step(x, eps)*2 - 1"));
                }
                L {
                    ex: un(UFn::Sign, &ls[0]),
                    unit: U::Known(Dim::NONE),
                }
            }
            "pow" => {
                return self.power(
                    ls[0].clone(),
                    ls[1].clone(),
                    args[0].span,
                    args[1].span,
                    span,
                )
            }
            "min" | "max" | "hypot" | "atan2" => self.two_argument(b, args, ls, span),
            "smooth_abs" | "smooth_max" | "smooth_min" | "smooth_step" => {
                self.smooth(b, args, ls)?
            }
            other => {
                self.err("E021", id.span, format!("'{other}' cannot be used here"));
                return None;
            }
        };
        Some(out)
    }

    /// `min`, `max`, `hypot` and `atan2`: two arguments of one unit.
    pub(super) fn two_argument(&mut self, b: &Builtin, args: &[Expr], ls: &[L], span: Span) -> L {
        if matches!(b.name, "min" | "max") {
            self.same_unit(
                "E070",
                &ls[0],
                &ls[1],
                args[0].span,
                args[1].span,
                "min/max arguments",
            );
            let dep = ls[0].ex.depends_on_inputs() || ls[1].ex.depends_on_inputs();
            if dep {
                let d = Diagnostic::warning(
                    "W080",
                    span,
                    format!(
                        "{}() of a decision-dependent expression is not twice differentiable",
                        b.name
                    ),
                )
                .with_help(format!("use smooth_{}(a, b, eps)", b.name));
                self.lints.push(d);
            }
            let f = if b.name == "min" { BFn::Min } else { BFn::Max };
            L {
                ex: Ex::bin(f, ls[0].ex.clone(), ls[1].ex.clone()),
                unit: join_units(ls[0].unit, ls[1].unit),
            }
        } else {
            self.same_unit(
                "E070",
                &ls[0],
                &ls[1],
                args[0].span,
                args[1].span,
                &format!("{}() arguments", b.name),
            );
            let f = if b.name == "hypot" {
                BFn::Hypot
            } else {
                BFn::Atan2
            };
            let unit = if b.name == "hypot" {
                join_units(ls[0].unit, ls[1].unit)
            } else {
                U::Known(Dim::NONE)
            };
            L {
                ex: Ex::bin(f, ls[0].ex.clone(), ls[1].ex.clone()),
                unit,
            }
        }
    }

    /// `smooth_abs`, `smooth_max`, `smooth_min` and `smooth_step`, whose
    /// last argument is a positive constant width.
    pub(super) fn smooth(&mut self, b: &Builtin, args: &[Expr], ls: &[L]) -> Option<L> {
        let k = ls.len() - 1;
        let eps = &ls[k];
        match eps.ex.as_const() {
            Some(v) if v > 0.0 => {}
            Some(v) => {
                self.err(
                    "E084",
                    args[k].span,
                    format!(
                        "{} needs eps > 0; '{}' = {}",
                        b.name,
                        self.snippet(args[k].span),
                        fmt_num(v)
                    ),
                );
                return None;
            }
            None => {
                self.err(
                    "E084",
                    args[k].span,
                    format!("the eps of {} must be a positive constant", b.name),
                );
                return None;
            }
        }
        let sabs = |x: Ex, eps: Ex| Ex::un(UFn::Sqrt, Ex::add(Ex::powi(x, 2), Ex::powi(eps, 2)));
        let out = match b.name {
            "smooth_abs" => {
                self.same_unit(
                    "E070",
                    &ls[0],
                    eps,
                    args[0].span,
                    args[1].span,
                    "smooth_abs arguments",
                );
                L {
                    ex: sabs(ls[0].ex.clone(), eps.ex.clone()),
                    unit: ls[0].unit,
                }
            }
            "smooth_step" => {
                self.same_unit(
                    "E070",
                    &ls[0],
                    eps,
                    args[0].span,
                    args[1].span,
                    "smooth_step arguments",
                );
                let x = Ex::div(ls[0].ex.clone(), eps.ex.clone());
                L {
                    ex: Ex::mul(
                        Ex::constant(0.5),
                        Ex::add(Ex::constant(1.0), Ex::un(UFn::Tanh, x)),
                    ),
                    unit: U::Known(Dim::NONE),
                }
            }
            _ => {
                self.same_unit(
                    "E070",
                    &ls[0],
                    &ls[1],
                    args[0].span,
                    args[1].span,
                    &format!("{} arguments", b.name),
                );
                let (a, c) = (ls[0].ex.clone(), ls[1].ex.clone());
                let s = sabs(Ex::sub(a.clone(), c.clone()), eps.ex.clone());
                let sum = Ex::add(a, c);
                let core = if b.name == "smooth_max" {
                    Ex::add(sum, s)
                } else {
                    Ex::sub(sum, s)
                };
                L {
                    ex: Ex::mul(Ex::constant(0.5), core),
                    unit: join_units(ls[0].unit, ls[1].unit),
                }
            }
        };
        Some(out)
    }

    pub(super) fn lower_integral(
        &mut self,
        arg: &Expr,
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        if ctx != Ctx::Endpoint || self.in_integral {
            let msg = if self.in_integral {
                "integral() may not be nested"
            } else {
                "integral() is only allowed in the objective and in boundary { }"
            };
            self.err("E025", span, msg);
            return None;
        }
        self.in_integral = true;
        let l = self.lower(arg, Ctx::Path, sc);
        self.in_integral = false;
        let l = l?;
        let j = self.integrands.len();
        self.integrands.push(l.ex);
        self.integral_names.push(self.snippet(span));
        let unit = match (l.unit, self.time_unit) {
            (U::Known(a), U::Known(t)) => U::Known(a.times(t)),
            (U::Literal, U::Known(t)) => U::Known(t),
            _ => U::Unknown,
        };
        Some(L {
            ex: Ex::input(Input::Integral(j), Range::ALL),
            unit,
        })
    }

    pub(super) fn time_point(
        &mut self,
        f: &Expr,
        args: &[Expr],
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        if args.len() != 1 {
            self.err(
                "E026",
                span,
                format!(
                    "'{}': a time point takes one argument, t0 or tf",
                    self.snippet(span)
                ),
            );
            return None;
        }
        let end = match &args[0].kind {
            ExprKind::Name(n) if n.name == "t0" => Some(End::T0),
            ExprKind::Name(n) if n.name == "tf" => Some(End::Tf),
            ExprKind::Name(n) => match self.globals.get(&n.name) {
                Some(Decl {
                    kind: DeclKind::Static,
                    index,
                    ..
                }) => {
                    let i = *index;
                    if matches!(self.t0, EndVal::Static(s) if s == i) {
                        Some(End::T0)
                    } else if matches!(self.tf, EndVal::Static(s) if s == i) {
                        Some(End::Tf)
                    } else {
                        None
                    }
                }
                _ => None,
            },
            _ => None,
        };
        let Some(end) = end else {
            self.err(
                "E026",
                args[0].span,
                format!(
                    "'{}': the time argument must be t0 or tf",
                    self.snippet(span)
                ),
            );
            return None;
        };
        match ctx {
            Ctx::Endpoint | Ctx::At(_) => {}
            Ctx::Const => {
                self.too_variable(span, &format!("'{}'", self.snippet(span)));
                return None;
            }
            _ => {
                self.err(
                    "E026",
                    span,
                    format!("'{}': time points are only allowed in the objective, initial, final and boundary", self.snippet(span)),
                );
                return None;
            }
        }
        self.lower(f, Ctx::At(end), sc)
    }

    pub(super) fn inline(
        &mut self,
        fi: usize,
        args: &[Expr],
        span: Span,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        let f = self.functions[fi];
        if args.len() != f.params.len() {
            let line = self.line(f.span);
            self.arity_error(
                &f.name.name,
                f.params.len(),
                args.len(),
                span,
                "",
                Some(line),
            );
            return None;
        }
        if self.fn_stack.contains(&f.name.name) {
            let via: Vec<String> = self
                .fn_stack
                .iter()
                .skip_while(|n| **n != f.name.name)
                .skip(1)
                .map(|n| format!("'{n}'"))
                .collect();
            let via = if via.is_empty() {
                String::new()
            } else {
                format!(" (via {})", via.join(", "))
            };
            self.err(
                "E030",
                span,
                format!(
                    "function '{}' calls itself{via}; functions are inlined and may not recurse",
                    f.name.name
                ),
            );
            return None;
        }
        let mut vals = Vec::new();
        for a in args {
            vals.push(self.lower(a, ctx, sc));
        }
        let vals: Vec<L> = vals.into_iter().collect::<Option<Vec<_>>>()?;
        let mut inner = Scope {
            vars: Vec::new(),
            func: Some(f.name.name.clone()),
        };
        for (p, v) in f.params.iter().zip(vals) {
            inner.vars.push((p.name.clone(), Bind::Val(v)));
        }
        self.fn_stack.push(f.name.name.clone());
        let mut ok = true;
        for l in &f.lets {
            match self.lower(&l.value, ctx, &inner) {
                Some(v) => inner.vars.push((l.name.name.clone(), Bind::Val(v))),
                None => {
                    ok = false;
                    break;
                }
            }
        }
        let out = if ok {
            self.lower(&f.body, ctx, &inner)
        } else {
            None
        };
        self.fn_stack.pop();
        out
    }

    // ------------------------------------------------------------ for loops
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn calls_check_the_function_and_its_arguments() {
        assert!(codes_of("u * cos(x / 1 [m])", "").is_empty());
        assert_eq!(codes_of("sin(u, u)", ""), vec!["E020"]);
        assert_eq!(codes_of("frob(u)", ""), vec!["E001"]);
    }
}
