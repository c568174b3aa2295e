//! Lowering of expressions: operators, powers, conditions and their unit checks.

use super::*;
use crate::diagnostics::too_large_number;

impl<'a> Resolver<'a> {
    pub(super) fn lower(&mut self, e: &Expr, ctx: Ctx, sc: &Scope) -> Option<L> {
        if self.depth == 0 {
            self.top = e.span;
        }
        self.lowered += 1;
        if self.lowered > MAX_LOWERED || self.depth >= MAX_DEPTH {
            if !self.too_big {
                self.too_big = true;
                let (msg, help) = if self.depth >= MAX_DEPTH {
                    (
                        format!("expression nested more than {MAX_DEPTH} deep once function calls are inlined"),
                        "functions calling functions nest their bodies one inside the other; shorten the chain",
                    )
                } else {
                    (
                        format!("the model expands to more than {MAX_LOWERED} operations (for loops, definitions and function calls expanded)"),
                        "a function calling another several times multiplies its size at each level; name shared parts in define { }",
                    )
                };
                self.diags
                    .push(Diagnostic::error("E032", self.top, msg).with_help(help));
            }
            return None;
        }
        self.depth += 1;
        let out = self.lower_kind(e, ctx, sc);
        self.depth -= 1;
        out
    }

    pub(super) fn lower_kind(&mut self, e: &Expr, ctx: Ctx, sc: &Scope) -> Option<L> {
        match &e.kind {
            // a literal beyond the largest double parses as infinity; said
            // here, where it is written, and not as a guess or bound that
            // is not finite later on
            ExprKind::Number(v) if !v.is_finite() => {
                let written = self.snippet(e.span);
                self.diags.push(too_large_number(e.span, Some(&written)));
                None
            }
            ExprKind::Number(v) => Some(L::lit(*v)),
            ExprKind::Name(id) => self.lower_name(id, ctx, sc),
            ExprKind::Unary(op, a) => {
                let a = self.lower(a, ctx, sc)?;
                Some(match op {
                    UnOp::Neg => L {
                        ex: Ex::un(UFn::Neg, a.ex),
                        unit: a.unit,
                    },
                    UnOp::Pos => a,
                })
            }
            ExprKind::Binary(op, a, b) => {
                let la = self.lower(a, ctx, sc);
                let lb = self.lower(b, ctx, sc);
                let (la, lb) = (la?, lb?);
                self.binary(*op, la, lb, a.span, b.span, e.span, ctx)
            }
            ExprKind::Call(f, args) => self.lower_call(f, args, e.span, ctx, sc),
            ExprKind::Index(base, idx) => self.lower_index(base, idx, e.span, ctx, sc),
            ExprKind::Field(base, col) => self.lower_field(base, col, e.span, ctx, sc),
            ExprKind::Array(_) => {
                self.err(
                    "E092",
                    e.span,
                    "an array '[...]' is only allowed as the data of spline(...), spline2(...) or interp(...)",
                );
                None
            }
            ExprKind::Sum(iters, body) => self.lower_sum(iters, body, ctx, sc),
            ExprKind::Quantity(v, u) => {
                let (unit, si) = self.unit_scaled(Some(u));
                Some(L {
                    ex: Ex::constant(v * si),
                    unit: if unit == U::Unknown { U::Literal } else { unit },
                })
            }
            ExprKind::If(c, a, b) => {
                let lc = self.lower_cond(c, ctx, sc);
                let la = self.lower(a, ctx, sc);
                let lb = self.lower(b, ctx, sc);
                let (lc, la, lb) = (lc?, la?, lb?);
                self.same_unit("E070", &la, &lb, a.span, b.span, "if() branches");
                if lc.var() > Variability::Constant {
                    let d = Diagnostic::warning(
                        "W081",
                        e.span,
                        format!(
                            "branch on '{}' makes the model discontinuous",
                            self.snippet(cond_span(c))
                        ),
                    )
                    .with_help("consider a blend a*w + b*(1 - w) with w = smooth_step(x, eps)");
                    self.lints.push(d);
                }
                let unit = join_units(la.unit, lb.unit);
                Some(L {
                    ex: Ex::select(lc, la.ex, lb.ex),
                    unit,
                })
            }
        }
    }

    pub(super) fn lower_cond(&mut self, c: &Cond, ctx: Ctx, sc: &Scope) -> Option<Ex> {
        match c {
            Cond::Or(v) | Cond::And(v) => {
                let f = if matches!(c, Cond::Or(_)) {
                    BFn::Or
                } else {
                    BFn::And
                };
                let mut acc: Option<Ex> = None;
                let mut ok = true;
                for x in v {
                    match self.lower_cond(x, ctx, sc) {
                        Some(e) => {
                            acc = Some(match acc {
                                None => e,
                                Some(a) => Ex::bin(f, a, e),
                            })
                        }
                        None => ok = false,
                    }
                }
                if ok {
                    acc
                } else {
                    None
                }
            }
            Cond::Not(x) => {
                let e = self.lower_cond(x, ctx, sc)?;
                Some(Ex::bin(BFn::Eq, e, Ex::constant(0.0)))
            }
            Cond::Cmp(op, a, b, _) => {
                let la = self.lower(a, ctx, sc);
                let lb = self.lower(b, ctx, sc);
                let (la, lb) = (la?, lb?);
                self.same_unit("E070", &la, &lb, a.span, b.span, "compare");
                let f = match op {
                    CmpOp::Lt => BFn::Lt,
                    CmpOp::Le => BFn::Le,
                    CmpOp::Gt => BFn::Gt,
                    CmpOp::Ge => BFn::Ge,
                    CmpOp::Eq => BFn::Eq,
                    CmpOp::Ne => BFn::Ne,
                };
                Some(Ex::bin(f, la.ex, lb.ex))
            }
            Cond::Bare(e) => {
                self.err(
                    "E024",
                    e.span,
                    format!("'{}' is a number, not a condition", self.snippet(e.span)),
                )
                .helps
                .push("write a comparison such as 'x > 0'".into());
                None
            }
        }
    }

    /// A plain number added to or compared with a quantity declared in a
    /// converted unit (`h >= 1000` with `h: ft`) is ambiguous: numbers in
    /// expressions are SI, but the author likely meant the declared unit.
    /// E075 asks for the unit to be written; false if it was reported.
    pub(super) fn literal_beside_converted(
        &mut self,
        lit: &L,
        other: &L,
        sl: Span,
        so: Span,
    ) -> bool {
        let Some(v) = lit.ex.as_const() else {
            return true;
        };
        if lit.unit != U::Literal || v == 0.0 {
            return true;
        }
        let Kind::Input(i) = other.ex.kind() else {
            return true;
        };
        let var = match *i {
            Input::State(k) | Input::State0(k) | Input::StateF(k) => &self.states[k],
            Input::Control(k) => &self.controls[k],
            Input::Static(k) => &self.statics[k],
            _ => return true,
        };
        if var.si == 1.0 {
            return true;
        }
        let (name, unit) = (var.name.clone(), var.unit_text.clone().unwrap_or_default());
        let declared = var.written_unit.clone().unwrap_or_default();
        let written = self.snippet(sl);
        let d = Diagnostic::error(
            "E075",
            sl,
            format!(
                "the number {written} beside '{name}' is taken in SI units ({unit}), but '{name}' is declared in {declared}"
            ),
        )
        .with_secondary(so, format!("in {declared}"))
        .with_help(format!(
            "write the unit, as {written} [{declared}], or the value in {unit}"
        ));
        self.diags.push(d);
        false
    }

    pub(super) fn same_unit(
        &mut self,
        code: &'static str,
        a: &L,
        b: &L,
        sa: Span,
        sb: Span,
        verb: &str,
    ) -> bool {
        if !self.literal_beside_converted(a, b, sa, sb)
            || !self.literal_beside_converted(b, a, sb, sa)
        {
            return false;
        }
        if let (Some(x), Some(y)) = (a.unit.known(), b.unit.known()) {
            if x != y {
                let msg = match verb {
                    "add" | "subtract" | "compare" => format!(
                        "cannot {verb} '{}' [{x}] and '{}' [{y}]",
                        self.snippet(sa),
                        self.snippet(sb)
                    ),
                    _ => format!(
                        "{verb} need equal units: '{}' [{x}] and '{}' [{y}]",
                        self.snippet(sa),
                        self.snippet(sb)
                    ),
                };
                let d = Diagnostic::error(code, sb, msg)
                    .with_label(y.to_string())
                    .with_secondary(sa, x.to_string());
                self.diags.push(d);
                return false;
            }
        }
        true
    }

    pub(super) fn check_domain(&mut self, result: &Ex, inputs: &[&Ex], span: Span, what: &str) {
        if let Some(v) = result.as_const() {
            if !v.is_finite()
                && inputs
                    .iter()
                    .all(|i| i.as_const().is_some_and(f64::is_finite))
            {
                let shown = self.snippet(self.const_expr.unwrap_or(span));
                let msg = if self.const_what.is_empty() {
                    format!("{}: {what}", self.snippet(span))
                } else {
                    format!("{} = {shown}: {what}", self.const_what)
                };
                self.err("E031", span, msg);
            }
        }
    }

    pub(super) fn binary(
        &mut self,
        op: BinOp,
        a: L,
        b: L,
        sa: Span,
        sb: Span,
        span: Span,
        ctx: Ctx,
    ) -> Option<L> {
        let _ = ctx;
        match op {
            BinOp::Add | BinOp::Sub => {
                let verb = if op == BinOp::Add { "add" } else { "subtract" };
                self.same_unit("E070", &a, &b, sa, sb, verb);
                let f = if op == BinOp::Add { BFn::Add } else { BFn::Sub };
                let ex = Ex::bin(f, a.ex.clone(), b.ex.clone());
                self.check_domain(&ex, &[&a.ex, &b.ex], span, "the result is not a number");
                Some(L {
                    ex,
                    unit: join_units(a.unit, b.unit),
                })
            }
            BinOp::Mul | BinOp::Div => {
                let unit = match (a.unit, b.unit) {
                    (U::Known(x), U::Known(y)) => U::Known(if op == BinOp::Mul {
                        x.times(y)
                    } else {
                        x.over(y)
                    }),
                    (U::Known(x), U::Literal) => U::Known(x),
                    (U::Literal, U::Known(y)) => U::Known(if op == BinOp::Mul {
                        y
                    } else {
                        Dim::NONE.over(y)
                    }),
                    (U::Literal, U::Literal) => U::Literal,
                    _ => U::Unknown,
                };
                let ex = if op == BinOp::Mul {
                    Ex::mul(a.ex.clone(), b.ex.clone())
                } else {
                    Ex::div(a.ex.clone(), b.ex.clone())
                };
                let what = if op == BinOp::Div && b.ex.as_const() == Some(0.0) {
                    "division by zero"
                } else {
                    "the result is not a finite number"
                };
                self.check_domain(&ex, &[&a.ex, &b.ex], span, what);
                Some(L { ex, unit })
            }
            BinOp::Pow => self.power(a, b, sa, sb, span),
        }
    }

    pub(super) fn power(&mut self, a: L, b: L, _sa: Span, sb: Span, span: Span) -> Option<L> {
        if let Some(d) = b.unit.known() {
            if !d.is_none() {
                self.err(
                    "E073",
                    sb,
                    format!("the exponent must be dimensionless, found {d}"),
                );
                return None;
            }
        }
        let Some(q) = b.ex.as_const() else {
            if let Some(d) = a.unit.known() {
                if !d.is_none() {
                    self.err(
                        "E073",
                        span,
                        format!(
                            "'{}': the exponent must be a constant when the base has a unit ({d})",
                            self.snippet(span)
                        ),
                    );
                    return None;
                }
            }
            let unit = if a.unit == U::Literal {
                U::Literal
            } else {
                a.unit
            };
            return Some(L {
                ex: Ex::bin(BFn::Pow, a.ex, b.ex),
                unit,
            });
        };
        let unit = match a.unit {
            U::Known(d) if !d.is_none() => match Ratio::approx(q) {
                Some(r) => U::Known(d.pow(r)),
                None => {
                    self.err(
                        "E073",
                        sb,
                        format!(
                            "the exponent {q} of a base with unit {d} is not a simple fraction"
                        ),
                    );
                    return None;
                }
            },
            u => u,
        };
        let is_int = q.fract() == 0.0 && q.abs() <= 1e6;
        let ex = if is_int {
            let n = q as i32;
            // abs(z)^p with even p is z^p: exact, and removes the kink
            let base = match a.ex.kind() {
                Kind::Un(UFn::Abs, z) if n % 2 == 0 => {
                    let z = z.clone();
                    self.pending_abs.retain(|(e, _)| !e.ptr_eq(&a.ex));
                    z
                }
                _ => a.ex.clone(),
            };
            Ex::powi(base, n)
        } else {
            let r = a.ex.range();
            if a.ex.depends_on_inputs() && r.lo <= 0.0 {
                if q < 1.0 && q > 0.0 {
                    self.warn(
                        "W083",
                        span,
                        format!(
                            "'{}' is not differentiable where its base is 0; the dual-number evaluator returns NaN there",
                            self.snippet(span)
                        ),
                    )
                    .helps
                    .push("keep the guess and the solution away from that point, or use an equivalent smooth form (e.g. S - 1 >= 0 instead of S^(1/p) - 1 >= 0)".into());
                } else {
                    self.warn(
                        "W082",
                        span,
                        format!(
                            "'{}' with exponent {q} is not twice differentiable where its base is 0",
                            self.snippet(span)
                        ),
                    )
                    .helps
                    .push("prefer an even integer exponent, or (z^2 + eps^2)^(p/2)".into());
                }
            }
            Ex::powf(a.ex.clone(), q)
        };
        self.check_domain(
            &ex,
            &[&a.ex, &b.ex],
            span,
            "the result is not a finite number",
        );
        Some(L { ex, unit })
    }
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn operators_check_their_units() {
        assert!(codes_of("u", "").is_empty());
        // branches of another unit, an exponent with a unit, a comparison
        // outside a condition
        assert!(codes_of("if(x > 0, u, v)", "").contains(&"E070"));
        assert!(codes_of("u * 2^x", "").contains(&"E073"));
        assert!(codes_of("u * (x > 1)", "").contains(&"E024"));
    }
}
