//! Names, tables, `for` expansion, function inlining and definitions; unit
//! and variability checks; all the semantic diagnostics of section 3.3. The
//! result is a set of expression graphs over the decision inputs.

mod constants;
mod constraints;
mod data;
mod declarations;
mod dynamics;
mod guess;
mod seed_block;
mod solver_block;
mod vectors;

use solver_block::apply_allows;
pub use solver_block::WARNING_CODES;

use crate::ast::{self, *};
use crate::builtins::{self, Builtin};
use crate::diagnostics::{suggestions, Diagnostic, SourceFile};
use crate::ir::{BFn, Ex, Input, Kind, Range, UFn, Variability};
use crate::units::{eval_unit_scaled, Dim, Ratio};
use ocp_core::problem::{
    ConstraintInfo, ProblemInfo, SeedSpec, Sense as CoreSense, TimeEnd, TimeInfo, VariableInfo,
};
use ocp_core::seed::pso::PsoSettings;
use ocp_core::settings::{OptionValue, SettingError, Settings};
use std::collections::{HashMap, HashSet};
use std::ops::{Add, Div, Mul, Sub};

/// The unit of an expression: known, unknown (undeclared names) or a bare
/// literal, which takes whatever dimension its context needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum U {
    Known(Dim),
    Unknown,
    Literal,
}

impl U {
    fn known(self) -> Option<Dim> {
        match self {
            U::Known(d) => Some(d),
            _ => None,
        }
    }
}

/// A value written for a declaration in a converted unit (`h: ft in [0,
/// 69000]`): a plain number is in the declared unit and is converted by
/// `si`; an expression of declared quantities carries its own unit and is
/// already in SI.
fn in_declared(v: f64, u: U, si: f64) -> f64 {
    if u.known().is_some() {
        v
    } else {
        v * si
    }
}

/// A lowered expression with its unit.
#[derive(Clone, Debug)]
struct L {
    ex: Ex,
    unit: U,
}

impl L {
    fn lit(v: f64) -> L {
        L {
            ex: Ex::constant(v),
            unit: U::Literal,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum End {
    T0,
    Tf,
}

impl End {
    fn name(self) -> &'static str {
        match self {
            End::T0 => "t0",
            End::Tf => "tf",
        }
    }
}

/// Where an expression is lowered; decides what names mean.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Ctx {
    /// Parameter variability only: bounds, scales, table cells, constants.
    Const,
    /// Time-varying: dynamics, path, define.
    Path,
    /// Bare states evaluated at one end: initial, final, timed definitions.
    At(End),
    /// Static, with `x(t0)`, `x(tf)` and `integral(...)`: objective, boundary.
    Endpoint,
    /// Initial-guess expressions: `t`, statics at their guesses, `linear`, `interp`.
    Guess,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DeclKind {
    Constant,
    Parameter,
    Table,
    Function,
    State,
    Control,
    Static,
    Definition,
    TimeVar,
}

impl DeclKind {
    fn noun(self) -> &'static str {
        match self {
            DeclKind::Constant => "constant",
            DeclKind::Parameter => "parameter",
            DeclKind::Table => "table",
            DeclKind::Function => "function",
            DeclKind::State => "state",
            DeclKind::Control => "control",
            DeclKind::Static => "static variable",
            DeclKind::Definition => "definition",
            DeclKind::TimeVar => "time variable",
        }
    }
    fn article(self) -> &'static str {
        match self {
            DeclKind::State | DeclKind::Static => "a",
            _ if self.noun().starts_with(['a', 'e', 'i', 'o', 'u']) => "an",
            _ => "a",
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Decl {
    kind: DeclKind,
    index: usize,
    span: Span,
}

#[derive(Clone, Debug)]
enum Slot {
    Pending,
    Visiting,
    Done(f64, U),
    Failed,
}

struct ValueData<'a> {
    decl: &'a ValueDecl,
    is_param: bool,
    slot: Slot,
}

struct TableData<'a> {
    ast: &'a ast::Table,
    columns: Vec<(String, U)>,
    /// The SI value of one unit of each column.
    col_si: Vec<f64>,
    cells: Vec<Vec<Slot>>,
}

#[derive(Clone, Debug)]
struct VarData {
    name: String,
    unit: U,
    /// The SI value of one declared unit (1 for SI units).
    si: f64,
    /// The unit as written in the declaration.
    written_unit: Option<String>,
    unit_text: Option<String>,
    lo: f64,
    hi: f64,
    scale: Option<f64>,
    description: Option<String>,
    span: Span,
}

impl VarData {
    fn range(&self) -> Range {
        Range::new(self.lo, self.hi)
    }
}

#[derive(Clone, Debug)]
struct DefInstance<'a> {
    entry: &'a DefEntry,
    env: Vec<(String, i64)>,
}

struct DefFamily<'a> {
    arity: usize,
    span: Span,
    instances: HashMap<Vec<i64>, DefInstance<'a>>,
}

#[derive(Clone, Debug)]
enum Bind {
    Int(i64),
    Val(L),
}

#[derive(Clone, Debug, Default)]
struct Scope {
    vars: Vec<(String, Bind)>,
    /// Inside the body of this function: states and controls are not visible.
    func: Option<String>,
}

impl Scope {
    fn get(&self, name: &str) -> Option<&Bind> {
        self.vars
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b)
    }
    fn with(&self, name: &str, b: Bind) -> Scope {
        let mut s = self.clone();
        s.vars.push((name.to_string(), b));
        s
    }
}

#[derive(Clone, Copy, Debug)]
enum EndVal {
    Fixed(f64),
    Static(usize),
}

/// Path and boundary constraints as resolved, with the state values that
/// `initial { }` and `final { }` fix (and where).
struct Constraints {
    path: Vec<Ex>,
    path_info: Vec<ConstraintInfo>,
    boundary: Vec<Ex>,
    boundary_info: Vec<ConstraintInfo>,
    initial_fixed: Vec<Option<(f64, Span)>>,
    final_fixed: Vec<Option<(f64, Span)>>,
}

/// The resolved problem: expression graphs of the two function families,
/// the problem description and the initial guess.
#[derive(Debug)]
pub struct Resolved {
    pub info: ProblemInfo,
    pub dynamics: Vec<Ex>,
    pub path: Vec<Ex>,
    pub integrands: Vec<Ex>,
    pub objective: Ex,
    pub boundary: Vec<Ex>,
    pub static_guess: Vec<Option<f64>>,
    /// Guess expressions over `Input::Time` and `Input::Tau`.
    pub state_guess: Vec<Option<Ex>>,
    pub control_guess: Vec<Option<Ex>>,
}

struct Resolver<'a> {
    src: &'a SourceFile,
    /// The file's phases were lowered (see `crate::phases`).
    phased: bool,
    diags: Vec<Diagnostic>,
    globals: HashMap<String, Decl>,
    values: Vec<ValueData<'a>>,
    tables: Vec<TableData<'a>>,
    functions: Vec<&'a ast::Function>,
    fn_stack: Vec<String>,
    states: Vec<VarData>,
    controls: Vec<VarData>,
    statics: Vec<VarData>,
    time_name: String,
    time_unit: U,
    time_unit_text: Option<String>,
    t0: EndVal,
    tf: EndVal,
    def_names: Vec<String>,
    defs: Vec<DefFamily<'a>>,
    def_cache: HashMap<(usize, Vec<i64>, Ctx), L>,
    def_visiting: Vec<(usize, Vec<i64>)>,
    dyn_rhs: Vec<Option<L>>,
    in_dynamics: Option<usize>,
    integrands: Vec<Ex>,
    integral_names: Vec<String>,
    in_integral: bool,
    static_guess_values: Vec<f64>,
    /// What a constant context is, for messages ("bound of 'vx'").
    const_what: String,
    /// The code for a too-high variability in a constant context.
    const_code: &'static str,
    /// Where an endpoint expression is ("the objective").
    endpoint_what: &'static str,
    for_indices: Vec<(String, Span)>,
    /// Vector declarations `q[a..b]`, expanded into scalars `q[a]`..`q[b]`.
    vectors: HashMap<String, (i64, i64)>,
    /// W080 warnings for `abs` that a later `abs(z)^even` rewrite may retract.
    pending_abs: Vec<(Ex, Diagnostic)>,
    lints: Vec<Diagnostic>,
    /// `--set name=value` overrides of parameters.
    overrides: Vec<(String, f64)>,
    /// The whole constant expression being lowered, for messages.
    const_expr: Option<Span>,
    /// Expression nodes lowered so far, and the current nesting of
    /// `lower` (function calls inline their bodies, so both can grow far
    /// beyond the text's size); past [`MAX_LOWERED`] or [`MAX_DEPTH`] the
    /// model is rejected once (E032) instead of exhausting memory or stack.
    lowered: usize,
    depth: usize,
    too_big: bool,
    /// The outermost expression being lowered (where E032 points).
    top: Span,
}

/// Most expression nodes one model may expand to (after `for` loops,
/// definitions and function calls are expanded; the AUV takes about 10^4).
pub const MAX_LOWERED: usize = 2_000_000;
/// Deepest nesting of one expression after function calls are inlined.
pub const MAX_DEPTH: usize = 20_000;
/// Most items one (nested) `for` loop may expand to.
pub const MAX_FOR_ITEMS: usize = 100_000;

fn fmt_num(v: f64) -> String {
    if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{v}")
    }
}

/// Resolves a parsed file. Returns the resolved problem when there is no
/// error, and every diagnostic (errors and warnings) found.
pub fn resolve(
    file: &ast::File,
    src: &SourceFile,
    overrides: &[(String, f64)],
) -> (Option<Resolved>, Vec<Diagnostic>) {
    let mut r = Resolver {
        src,
        diags: Vec::new(),
        globals: HashMap::new(),
        values: Vec::new(),
        tables: Vec::new(),
        functions: Vec::new(),
        fn_stack: Vec::new(),
        states: Vec::new(),
        controls: Vec::new(),
        statics: Vec::new(),
        time_name: "t".into(),
        time_unit: U::Unknown,
        time_unit_text: None,
        t0: EndVal::Fixed(0.0),
        tf: EndVal::Fixed(1.0),
        def_names: Vec::new(),
        defs: Vec::new(),
        def_cache: HashMap::new(),
        def_visiting: Vec::new(),
        dyn_rhs: Vec::new(),
        in_dynamics: None,
        integrands: Vec::new(),
        integral_names: Vec::new(),
        in_integral: false,
        static_guess_values: Vec::new(),
        const_what: String::new(),
        const_code: "E028",
        endpoint_what: "the objective",
        for_indices: Vec::new(),
        vectors: file
            .vectors
            .iter()
            .map(|(n, a, b)| (n.clone(), (*a, *b)))
            .collect(),
        lowered: 0,
        phased: file.phased,
        depth: 0,
        too_big: false,
        top: Span::new(0, 0),
        pending_abs: Vec::new(),
        lints: Vec::new(),
        overrides: overrides.to_vec(),
        const_expr: None,
    };
    let out = r.run(file, overrides);
    let mut diags = r.diags;
    diags.extend(r.pending_abs.into_iter().map(|(_, d)| d));
    diags.extend(r.lints);
    // one diagnostic per (code, place): an inlined function reports once
    let mut seen = HashSet::new();
    diags.retain(|d| seen.insert((d.code, d.primary.span, d.message.clone())));
    apply_allows(file, &mut diags);
    diags.sort_by_key(|d| (d.severity, d.primary.span.start));
    let has_errors = diags.iter().any(|d| d.is_error());
    (if has_errors { None } else { out }, diags)
}

impl<'a> Resolver<'a> {
    fn err(&mut self, code: &'static str, span: Span, msg: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(code, span, msg));
        self.diags.last_mut().unwrap()
    }
    fn warn(&mut self, code: &'static str, span: Span, msg: impl Into<String>) -> &mut Diagnostic {
        self.lints.push(Diagnostic::warning(code, span, msg));
        self.lints.last_mut().unwrap()
    }
    fn line(&self, span: Span) -> usize {
        self.src.line_col(span.start).0
    }
    fn snippet(&self, span: Span) -> String {
        let s = self.src.snippet(span);
        let s: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
        if s.chars().count() > 60 {
            format!("{}…", s.chars().take(57).collect::<String>())
        } else {
            s
        }
    }

    // ------------------------------------------------------------ lowering
    // (declarations, constants, dynamics, constraints and guesses have
    // files of their own)

    fn lower(&mut self, e: &Expr, ctx: Ctx, sc: &Scope) -> Option<L> {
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

    fn lower_kind(&mut self, e: &Expr, ctx: Ctx, sc: &Scope) -> Option<L> {
        match &e.kind {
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

    fn lower_cond(&mut self, c: &Cond, ctx: Ctx, sc: &Scope) -> Option<Ex> {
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
    fn literal_beside_converted(&mut self, lit: &L, other: &L, sl: Span, so: Span) -> bool {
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

    fn same_unit(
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

    fn check_domain(&mut self, result: &Ex, inputs: &[&Ex], span: Span, what: &str) {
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

    fn binary(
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

    fn power(&mut self, a: L, b: L, _sa: Span, sb: Span, span: Span) -> Option<L> {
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

    fn unknown_name(&mut self, id: &Ident, sc: &Scope) {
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

    fn impure(&mut self, id: &Ident, kind: DeclKind, sc: &Scope) -> bool {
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

    fn too_variable(&mut self, span: Span, what: &str) {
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

    fn end_ex(&mut self, end: End, ctx: Ctx) -> Ex {
        let v = if end == End::T0 { self.t0 } else { self.tf };
        match v {
            EndVal::Fixed(x) => Ex::constant(x),
            EndVal::Static(i) if ctx == Ctx::Guess => {
                Ex::constant(self.static_guess_values.get(i).copied().unwrap_or(0.0))
            }
            EndVal::Static(i) => Ex::input(Input::Static(i), self.statics[i].range()),
        }
    }

    fn time_range(&self) -> Range {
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
    fn state_value(&mut self, id: &Ident, index: usize, ctx: Ctx) -> Option<L> {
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
    fn control_value(&mut self, id: &Ident, index: usize, ctx: Ctx) -> Option<L> {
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

    fn lower_name(&mut self, id: &Ident, ctx: Ctx, sc: &Scope) -> Option<L> {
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

    fn lower_def(&mut self, fam: usize, key: Vec<i64>, span: Span, ctx: Ctx) -> Option<L> {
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

    fn lower_index(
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

    fn lower_field(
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

    fn arity_error(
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

    fn lower_call(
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

    fn builtin(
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
    fn elementary(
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
    fn two_argument(&mut self, b: &Builtin, args: &[Expr], ls: &[L], span: Span) -> L {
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
    fn smooth(&mut self, b: &Builtin, args: &[Expr], ls: &[L]) -> Option<L> {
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

    fn lower_integral(&mut self, arg: &Expr, span: Span, ctx: Ctx, sc: &Scope) -> Option<L> {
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

    fn time_point(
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

    fn inline(&mut self, fi: usize, args: &[Expr], span: Span, ctx: Ctx, sc: &Scope) -> Option<L> {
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

    fn expand_iters(&mut self, iters: &[ast::Iter], sc: &Scope) -> Option<Vec<Vec<(String, i64)>>> {
        let mut combos: Vec<Vec<(String, i64)>> = vec![vec![]];
        for it in iters {
            if self.globals.contains_key(&it.var.name) || builtins::lookup(&it.var.name).is_some() {
                self.err(
                    "E004",
                    it.var.span,
                    format!(
                        "the loop index '{}' shadows a declared name; choose another",
                        it.var.name
                    ),
                );
                return None;
            }
            let mut next = Vec::new();
            for combo in &combos {
                let mut s = sc.clone();
                for (n, v) in combo {
                    s.vars.push((n.clone(), Bind::Int(*v)));
                }
                let values: Vec<i64> = match &it.domain {
                    IterDomain::Range(a, b) => {
                        let lo = self.const_int(a, "a range end", &s)?;
                        let hi = self.const_int(b, "a range end", &s)?;
                        if hi - lo > 100_000 {
                            self.err(
                                "E022",
                                it.span,
                                "a for range may have at most 100000 values",
                            );
                            return None;
                        }
                        (lo..=hi).collect()
                    }
                    IterDomain::Table(t) => {
                        match self.globals.get(&t.name).copied() {
                            Some(Decl {
                                kind: DeclKind::Table,
                                index,
                                ..
                            }) => (1..=self.tables[index].cells.len() as i64).collect(),
                            Some(d) => {
                                self.err(
                                "E022",
                                t.span,
                                format!("a for loop runs over a table or a range a..b; '{}' is {} {}", t.name, d.kind.article(), d.kind.noun()),
                            );
                                return None;
                            }
                            None => {
                                self.unknown_name(t, &s);
                                return None;
                            }
                        }
                    }
                };
                if next.len() + values.len() > MAX_FOR_ITEMS {
                    self.err(
                        "E022",
                        it.span,
                        format!("a for loop may expand to at most {MAX_FOR_ITEMS} items"),
                    );
                    return None;
                }
                for v in values {
                    let mut c = combo.clone();
                    c.push((it.var.name.clone(), v));
                    next.push(c);
                }
            }
            combos = next;
        }
        Some(combos)
    }

    /// `sum(k in set, e)`: the terms lowered one binding at a time; an empty
    /// set sums to 0. Every term must have one unit. The terms are added
    /// pairwise, so a long sum stays a shallow tree.
    fn lower_sum(&mut self, iters: &[ast::Iter], body: &Expr, ctx: Ctx, sc: &Scope) -> Option<L> {
        let combos = self.expand_iters(iters, sc)?;
        let mut terms: Vec<L> = Vec::with_capacity(combos.len());
        for combo in combos {
            let mut s = sc.clone();
            for (n, v) in combo {
                s.vars.push((n, Bind::Int(v)));
            }
            let term = self.lower(body, ctx, &s)?;
            if let Some(first) = terms.first() {
                let first = first.clone();
                if !self.same_unit(
                    "E070",
                    &first,
                    &term,
                    body.span,
                    body.span,
                    "the terms of a sum",
                ) {
                    return None;
                }
            }
            terms.push(term);
        }
        let unit = terms.iter().fold(U::Literal, |u, t| join_units(u, t.unit));
        let mut exs: Vec<Ex> = terms.into_iter().map(|t| t.ex).collect();
        if exs.is_empty() {
            return Some(L::lit(0.0));
        }
        while exs.len() > 1 {
            let mut next = Vec::with_capacity(exs.len().div_ceil(2));
            let mut it = exs.into_iter();
            while let Some(a) = it.next() {
                next.push(match it.next() {
                    Some(b) => Ex::add(a, b),
                    None => a,
                });
            }
            exs = next;
        }
        Some(L {
            ex: exs.pop().unwrap(),
            unit,
        })
    }

    fn instantiate_defs(&mut self, items: &'a [DefItem], env: &[(String, i64)]) {
        for it in items {
            match it {
                DefItem::For(iters, inner, _) => {
                    let mut sc = Scope::default();
                    for (n, v) in env {
                        sc.vars.push((n.clone(), Bind::Int(*v)));
                    }
                    let Some(combos) = self.expand_iters(iters, &sc) else {
                        continue;
                    };
                    for c in combos {
                        let mut e = env.to_vec();
                        e.extend(c);
                        self.instantiate_defs(inner, &e);
                    }
                }
                DefItem::Entry(entry) => {
                    let Some(Decl {
                        kind: DeclKind::Definition,
                        index,
                        ..
                    }) = self.globals.get(&entry.name.name).copied()
                    else {
                        continue;
                    };
                    let mut key = Vec::new();
                    let mut ok = true;
                    for ix in &entry.indices {
                        match env.iter().rev().find(|(n, _)| *n == ix.name) {
                            Some((_, v)) => key.push(*v),
                            None => {
                                self.err(
                                    "E004",
                                    ix.span,
                                    format!(
                                        "the index '{}' of '{}' is not a for index around it",
                                        ix.name, entry.name.name
                                    ),
                                );
                                ok = false;
                            }
                        }
                    }
                    if !ok {
                        continue;
                    }
                    if self.defs[index].instances.contains_key(&key) {
                        let line = self.line(self.defs[index].span);
                        self.err(
                            "E002",
                            entry.name.span,
                            format!(
                                "'{}' is defined twice for the same index (first at line {line})",
                                entry.name.name
                            ),
                        );
                        continue;
                    }
                    self.defs[index].instances.insert(
                        key,
                        DefInstance {
                            entry,
                            env: env.to_vec(),
                        },
                    );
                }
            }
        }
    }

    // ------------------------------------------------------------ driver

    fn run(&mut self, file: &'a ast::File, overrides: &[(String, f64)]) -> Option<Resolved> {
        self.collect(file);
        self.check_overrides(overrides);
        self.resolve_values();
        let (header, objectives) = self.declarations(file);
        // definitions
        for (item, _) in &file.items {
            if let Item::Define(items) = item {
                self.instantiate_defs(items, &[]);
            }
        }

        self.dynamics(file);
        let cons = self.constraints(file);
        let (objective, sense, objective_text) = self.objective(&objectives);

        // guesses, seed, solver options
        let (static_guess, state_guess, control_guess) = self.guesses(file);
        let seed = self.seed(file, &cons.initial_fixed, &cons.final_fixed);
        let solver = self.solver_settings(file);
        self.fixed_ends_against_path(&cons);

        let objective = objective?;
        if self.diags.iter().any(|d| d.is_error()) {
            return None;
        }
        let Constraints {
            path,
            path_info,
            boundary,
            boundary_info,
            initial_fixed,
            final_fixed,
        } = cons;
        let to_info = |v: &VarData| VariableInfo {
            name: v.name.clone(),
            unit: v.unit_text.clone(),
            lower: v.lo,
            upper: v.hi,
            scale: v.scale,
            description: v.description.clone(),
        };
        let te = |e: EndVal| match e {
            EndVal::Fixed(v) => TimeEnd::Fixed(v),
            EndVal::Static(i) => TimeEnd::Static(i),
        };
        let info = ProblemInfo {
            name: header
                .map(|h| h.name.name.clone())
                .unwrap_or_else(|| "problem".into()),
            description: header.and_then(|h| h.description.clone()),
            time: TimeInfo {
                name: self.time_name.clone(),
                unit: self.time_unit_text.clone(),
                start: te(self.t0),
                end: te(self.tf),
            },
            states: self.states.iter().map(to_info).collect(),
            controls: self.controls.iter().map(to_info).collect(),
            statics: self.statics.iter().map(to_info).collect(),
            path: path_info,
            boundary: boundary_info,
            integrals: self.integral_names.clone(),
            sense,
            objective: objective_text,
            initial_fixed: initial_fixed.iter().map(|f| f.map(|(v, _)| v)).collect(),
            final_fixed: final_fixed.iter().map(|f| f.map(|(v, _)| v)).collect(),
            seed,
            solver,
            phases: self.phase_infos(&file.phases),
        };
        Some(Resolved {
            info,
            dynamics: self
                .dyn_rhs
                .iter()
                .map(|l| {
                    l.as_ref()
                        .map(|l| l.ex.clone())
                        .unwrap_or_else(|| Ex::constant(0.0))
                })
                .collect(),
            path,
            integrands: std::mem::take(&mut self.integrands),
            objective,
            boundary,
            static_guess,
            state_guess,
            control_guess,
        })
    }

    /// The lowered phases' ends and copies by index.
    fn phase_infos(&mut self, layouts: &[ast::PhaseLayout]) -> Vec<ocp_core::problem::PhaseInfo> {
        // a number a phase's time declares carries its unit (see
        // `crate::phases`), so its value is in SI already
        let end = |r: &mut Self, e: &Expr| match &e.kind {
            ExprKind::Name(n) => match r.globals.get(&n.name) {
                Some(Decl {
                    kind: DeclKind::Static,
                    index,
                    ..
                }) => TimeEnd::Static(*index),
                _ => TimeEnd::Fixed(
                    r.lower_const(e, "a phase's end")
                        .map_or(f64::NAN, |(v, _)| v),
                ),
            },
            _ => TimeEnd::Fixed(
                r.lower_const(e, "a phase's end")
                    .map_or(f64::NAN, |(v, _)| v),
            ),
        };
        let index = |r: &Self, kind: DeclKind, names: &[(String, String)]| {
            names
                .iter()
                .filter_map(|(copy, user)| match r.globals.get(copy) {
                    Some(d) if d.kind == kind => Some((d.index, user.clone())),
                    _ => None,
                })
                .collect()
        };
        layouts
            .iter()
            .map(|l| ocp_core::problem::PhaseInfo {
                name: l.name.clone(),
                start: end(self, &l.start),
                end: end(self, &l.end),
                states: index(self, DeclKind::State, &l.states),
                controls: index(self, DeclKind::Control, &l.controls),
            })
            .collect()
    }

    /// `--set` names parameters: anything else is E097.
    fn check_overrides(&mut self, overrides: &[(String, f64)]) {
        for (name, _) in overrides {
            match self.globals.get(name) {
                Some(Decl {
                    kind: DeclKind::Parameter,
                    ..
                }) => {}
                Some(d) => {
                    let msg = if d.kind == DeclKind::Constant {
                        format!("cannot override '{name}': it is a constant; move it to parameters {{ }} to make it overridable")
                    } else {
                        format!(
                            "cannot override '{name}': it is {} {}, not a parameter",
                            d.kind.article(),
                            d.kind.noun()
                        )
                    };
                    let span = d.span;
                    self.err("E097", span, msg);
                }
                None => {
                    let params: Vec<String> = self
                        .globals
                        .iter()
                        .filter(|(_, d)| d.kind == DeclKind::Parameter)
                        .map(|(n, _)| n.clone())
                        .collect();
                    let mut msg = format!(
                        "cannot override '{name}' (--set): there is no parameter of that name"
                    );
                    if let Some(s) = suggestions(name, params.iter().map(|s| s.as_str()), 1).first()
                    {
                        msg.push_str(&format!("; did you mean '{s}'?"));
                    }
                    // the command line has no place in the file: the note
                    // says what can be set instead
                    let mut sorted = params.clone();
                    sorted.sort();
                    let note = if sorted.is_empty() {
                        "the model has no parameters; only names declared in parameters { } can be set".to_string()
                    } else {
                        format!("the model's parameters: {}", sorted.join(", "))
                    };
                    self.err("E097", Span::new(0, 0), msg).notes.push(note);
                }
            }
        }
    }

    /// Every constant, parameter and table cell, in declaration order.
    fn resolve_values(&mut self) {
        for i in 0..self.values.len() {
            let span = self.values[i].decl.name.span;
            self.value_of(i, span);
        }
        for t in 0..self.tables.len() {
            for r in 0..self.tables[t].cells.len() {
                for c in 0..self.tables[t].cells[r].len() {
                    let span = self.tables[t].ast.rows[r].span;
                    self.cell_of(t, r, c, span);
                }
            }
        }
    }

    /// The objective's expression (negated to maximize), its sense and text.
    fn objective(&mut self, objectives: &[&'a ast::Objective]) -> (Option<Ex>, CoreSense, String) {
        let mut objective = None;
        let mut sense = CoreSense::Minimize;
        let mut objective_text = String::new();
        if objectives.is_empty() {
            self.err(
                "E005",
                Span::new(0, 0),
                "no objective: add 'minimize ...;' or 'maximize ...;'",
            );
        }
        if objectives.len() > 1 {
            let lines: Vec<String> = objectives
                .iter()
                .map(|o| self.line(o.span).to_string())
                .collect();
            let span = objectives[1].span;
            self.err(
                "E005",
                span,
                format!(
                    "two objectives (lines {}); a problem has exactly one",
                    lines.join(", ")
                ),
            );
        }
        if let Some(o) = objectives.first() {
            self.endpoint_what = "the objective";
            if let Some(l) = self.lower(&o.expr, Ctx::Endpoint, &Scope::default()) {
                objective_text = self.snippet(o.expr.span);
                objective = Some(match o.sense {
                    Sense::Minimize => l.ex,
                    Sense::Maximize => {
                        sense = CoreSense::Maximize;
                        Ex::un(UFn::Neg, l.ex)
                    }
                });
            }
        }

        (objective, sense, objective_text)
    }
}

fn default_static_guess(v: &VarData) -> f64 {
    if v.lo.is_finite() && v.hi.is_finite() {
        0.5 * (v.lo + v.hi)
    } else {
        // max/min rather than clamp: bounds already reported as crossed
        // (E040) must not panic here
        0.0f64.max(v.lo).min(v.hi)
    }
}

fn join_units(a: U, b: U) -> U {
    match (a, b) {
        (U::Known(x), _) => U::Known(x),
        (_, U::Known(y)) => U::Known(y),
        (U::Literal, U::Literal) => U::Literal,
        _ => U::Unknown,
    }
}

fn cond_span(c: &Cond) -> Span {
    match c {
        Cond::Or(v) | Cond::And(v) => v
            .iter()
            .map(cond_span)
            .reduce(|a, b| a.to(b))
            .unwrap_or_default(),
        Cond::Not(x) => cond_span(x),
        Cond::Cmp(_, _, _, s) => *s,
        Cond::Bare(e) => e.span,
    }
}

/// The additive terms of an expression, with their signs.
fn sum_terms(e: &Expr) -> Vec<(bool, &Expr)> {
    let mut out = Vec::new();
    fn go<'e>(e: &'e Expr, neg: bool, out: &mut Vec<(bool, &'e Expr)>) {
        match &e.kind {
            ExprKind::Binary(BinOp::Add, a, b) => {
                go(a, neg, out);
                go(b, neg, out);
            }
            ExprKind::Binary(BinOp::Sub, a, b) => {
                go(a, neg, out);
                go(b, !neg, out);
            }
            _ => out.push((neg, e)),
        }
    }
    go(e, false, &mut out);
    out
}

/// Evaluates a path expression that depends only on states, with the given
/// state values; `None` if it depends on anything else or a value is missing.
fn eval_states(ex: &Ex, value: &dyn Fn(usize) -> Option<f64>) -> Option<f64> {
    fn go(
        ex: &Ex,
        value: &dyn Fn(usize) -> Option<f64>,
        memo: &mut HashMap<*const crate::ir::Node, f64>,
    ) -> Option<f64> {
        let p = std::rc::Rc::as_ptr(&ex.0);
        if let Some(v) = memo.get(&p) {
            return Some(*v);
        }
        let v = match ex.kind() {
            Kind::Const(v) => *v,
            Kind::Input(Input::State(i)) => value(*i)?,
            Kind::Input(_) => return None,
            Kind::Un(f, a) => crate::ir::eval_un(*f, go(a, value, memo)?),
            Kind::Bin(f, a, b) => crate::ir::eval_bin(*f, go(a, value, memo)?, go(b, value, memo)?),
            Kind::Powi(a, n) => go(a, value, memo)?.powi(*n),
            Kind::Powf(a, q) => go(a, value, memo)?.powf(*q),
            Kind::Select(c, a, b) => {
                if go(c, value, memo)? != 0.0 {
                    go(a, value, memo)?
                } else {
                    go(b, value, memo)?
                }
            }
            Kind::Interp(t, a) => crate::ir::interp_f64(&t.0, &t.1, go(a, value, memo)?),
            Kind::Spline1(s, a) => s.eval(go(a, value, memo)?),
            Kind::Spline2(s, a, b) => s.eval(go(a, value, memo)?, go(b, value, memo)?),
        };
        memo.insert(p, v);
        Some(v)
    }
    go(ex, value, &mut HashMap::new())
}
