//! Names, tables, `for` expansion, function inlining and definitions; unit
//! and variability checks; all the semantic diagnostics of section 3.3. The
//! result is a set of expression graphs over the decision inputs.
//!
//! This file holds the resolver's state and the order of its passes
//! ([`resolve`]); each pass or kind of expression has a file of its own:
//! `declarations` and `constants` (what is declared and its values),
//! `lower` (operators and units), `names`, `calls`, `loops` (`for` and
//! `sum`), `dynamics`, `constraints`, `guess`, `data` (tables), and the
//! `solver { }` and `seed { }` blocks.

mod calls;
mod constants;
mod constraints;
mod data;
mod declarations;
mod dynamics;
mod guess;
mod loops;
mod lower;
mod names;
mod seed_block;
mod solver_block;
#[cfg(test)]
mod test_util;
mod vectors;
#[cfg(test)]
use test_util::{codes_of, compiled, model_with};

use solver_block::apply_allows;

use crate::ast::{self, *};
use crate::builtins::{self, Builtin};
use crate::diagnostics::{suggestions, Diagnostic, SourceFile};
use crate::ir::{BFn, Ex, Input, Kind, Range, UFn, Variability};
use crate::units::{eval_unit_scaled, Dim, Ratio};
use ocp_core::problem::{
    ConstraintInfo, ProblemInfo, SeedLeg, SeedSpec, Sense as CoreSense, TimeEnd, TimeInfo,
    VariableInfo,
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

    /// The static variable `e` names, if it is a name of one (a free end
    /// of a phase).
    fn static_named(&self, e: &Expr) -> Option<usize> {
        match &e.kind {
            ExprKind::Name(n) => match self.globals.get(&n.name) {
                Some(Decl {
                    kind: DeclKind::Static,
                    index,
                    ..
                }) => Some(*index),
                _ => None,
            },
            _ => None,
        }
    }

    /// The lowered phases' ends and copies by index.
    fn phase_infos(&mut self, layouts: &[ast::PhaseLayout]) -> Vec<ocp_core::problem::PhaseInfo> {
        // a number a phase's time declares carries its unit (see
        // `crate::phases`), so its value is in SI already
        let end = |r: &mut Self, e: &Expr| match r.static_named(e) {
            Some(index) => TimeEnd::Static(index),
            None => TimeEnd::Fixed(
                r.lower_const(e, "a phase's end")
                    .map_or(f64::NAN, |(v, _)| v),
            ),
        };
        // a vector's copy stands for its components, `out.q[1]` as `q[1]`
        use crate::vectors::component;
        let index = |r: &Self, kind: DeclKind, names: &[(String, String)]| {
            let mut out = Vec::new();
            for (copy, user) in names {
                let pairs = match r.vectors.get(copy) {
                    Some(&(lo, hi)) => (lo..=hi)
                        .map(|k| (component(copy, k), component(user, k)))
                        .collect(),
                    None => vec![(copy.clone(), user.clone())],
                };
                for (c, u) in pairs {
                    if let Some(d) = r.globals.get(&c).filter(|d| d.kind == kind) {
                        out.push((d.index, u));
                    }
                }
            }
            out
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
