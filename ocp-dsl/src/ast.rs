//! The syntax tree of a `.ocp` file. Every node keeps the byte span of the
//! source text it came from, so that every diagnostic can point at it.

/// A byte range `[start, end)` in the source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// The first byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The span `[start, end)`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

/// A name as written, with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Pos,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    /// The operator as written, for the parser's tests.
    #[cfg(test)]
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Number(f64),
    Name(Ident),
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `f(a, b)`, `x(tf)`, `der(x)`, `integral(e)`: told apart by name resolution.
    Call(Box<Expr>, Vec<Expr>),
    /// `obs[k]`, `cx[c]`.
    Index(Box<Expr>, Vec<Expr>),
    /// `obs[k].a`.
    Field(Box<Expr>, Ident),
    /// `[0, 0.5, 1]`, only as an `interp` argument.
    Array(Vec<Expr>),
    If(Box<Cond>, Box<Expr>, Box<Expr>),
    /// `65600 [ft]`: a number in a unit.
    Quantity(f64, Unit),
    /// `sum(k in 1..n, e)`, expanded at compile time like a `for`.
    Sum(Vec<Iter>, Box<Expr>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Cond {
    Or(Vec<Cond>),
    And(Vec<Cond>),
    Not(Box<Cond>),
    Cmp(CmpOp, Expr, Expr, Span),
    /// A bare number or expression used as a condition (rejected, E024).
    Bare(Expr),
}

/// A unit annotation such as `kg*m^2/s`.
#[derive(Clone, Debug, PartialEq)]
pub enum UnitExpr {
    One,
    Name(Ident),
    Mul(Box<UnitExpr>, Box<UnitExpr>),
    Div(Box<UnitExpr>, Box<UnitExpr>),
    Pow(Box<UnitExpr>, i32),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub expr: UnitExpr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ValueDecl {
    pub name: Ident,
    pub unit: Option<Unit>,
    pub value: Expr,
    pub description: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: Ident,
    pub unit: Option<Unit>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub cells: Vec<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: Ident,
    pub columns: Vec<Column>,
    pub rows: Vec<Row>,
    /// `from "file.csv"`: the path as written and the span of the string;
    /// the rows are read from it before the model is resolved.
    pub file: Option<(String, Span)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LetStmt {
    pub name: Ident,
    pub value: Expr,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Function {
    pub name: Ident,
    pub params: Vec<Ident>,
    pub lets: Vec<LetStmt>,
    pub body: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TimeDecl {
    pub name: Ident,
    pub unit: Option<Unit>,
    pub start: Expr,
    pub end: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct VarDecl {
    pub name: Ident,
    /// `[a..b]` of a vector declaration.
    pub range: Option<(Expr, Expr)>,
    pub unit: Option<Unit>,
    pub bounds: Option<(Expr, Expr)>,
    pub scale: Option<Expr>,
    pub description: Option<String>,
    pub span: Span,
}

/// An iterator of a `for`: `k in obs` or `i in 1..4`.
#[derive(Clone, Debug, PartialEq)]
pub struct Iter {
    pub var: Ident,
    pub domain: IterDomain,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum IterDomain {
    Range(Expr, Expr),
    Table(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub enum DefItem {
    For(Vec<Iter>, Vec<DefItem>, Span),
    Entry(DefEntry),
}

#[derive(Clone, Debug, PartialEq)]
pub struct DefEntry {
    pub name: Ident,
    pub indices: Vec<Ident>,
    pub unit: Option<Unit>,
    pub value: Expr,
    pub span: Span,
}

/// An equation of `dynamics { }` or a `for` over some.
#[derive(Clone, Debug, PartialEq)]
pub enum DynItem {
    Eq(Box<DynEq>),
    For(Vec<Iter>, Vec<DynItem>, Span),
}

#[derive(Clone, Debug, PartialEq)]
pub struct DynEq {
    pub mass: Option<Expr>,
    pub state: Ident,
    /// `k` of `der(q[k])`.
    pub index: Option<Expr>,
    /// Span of `M*der(x)` (or `der(x)`).
    pub lhs_span: Span,
    pub rhs: Expr,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rel {
    Le,
    Ge,
    Eq,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    pub name: Ident,
    pub indices: Vec<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Constraint {
    pub label: Option<Label>,
    pub first: Expr,
    pub rel1: (Rel, Span),
    pub second: Expr,
    pub rest: Option<((Rel, Span), Expr)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ConItem {
    For(Vec<Iter>, Vec<ConItem>, Span),
    Constraint(Box<Constraint>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sense {
    Minimize,
    Maximize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Objective {
    pub sense: Sense,
    pub expr: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GuessEntry {
    pub name: Ident,
    /// `k` of `q[k] = ...` (a constant).
    pub index: Option<Expr>,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SeedValue {
    Names(Vec<Ident>),
    Tuple(Vec<Expr>),
    Str(String),
    Expr(Expr),
}

#[derive(Clone, Debug, PartialEq)]
pub struct SeedEntry {
    pub key: Ident,
    pub value: SeedValue,
    pub value_span: Span,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Seed {
    pub kind: Ident,
    pub entries: Vec<SeedEntry>,
    pub span: Span,
    /// The phase this block seeds, set when phases are lowered (`None`: the
    /// whole problem).
    pub phase: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum OptValue {
    Str(String),
    Expr(Expr),
}

#[derive(Clone, Debug, PartialEq)]
pub struct SolverEntry {
    pub key: Ident,
    pub value: OptValue,
    pub value_span: Span,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub name: Ident,
    pub description: Option<String>,
    pub span: Span,
}

/// The kind of a block, for messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Constants(Vec<ValueDecl>),
    Parameters(Vec<ValueDecl>),
    Table(Table),
    Function(Function),
    Time(TimeDecl),
    Variables(Vec<VarDecl>),
    States(Vec<VarDecl>),
    Controls(Vec<VarDecl>),
    Define(Vec<DefItem>),
    Dynamics(Vec<DynItem>),
    Path(Vec<ConItem>),
    Initial(Vec<ConItem>),
    Final(Vec<ConItem>),
    Boundary(Vec<ConItem>),
    Objective(Objective),
    Guess(Vec<GuessEntry>),
    Seed(Seed),
    Solver(Vec<SolverEntry>),
    /// `allow W080, W083;`: warning codes not to report for this model.
    Allow(Vec<Ident>),
    /// `phase NAME { ... }`: a phase with its own time and blocks.
    Phase(Phase),
    /// `link { ... }`: constraints between the phases' ends.
    Link(Vec<ConItem>),
}

/// A phase: its name and its blocks (time, states, controls, define,
/// dynamics, path, initial, final, guess), in source order.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    pub name: Ident,
    pub items: Vec<(Item, Span)>,
    pub span: Span,
}

/// A parsed file: the optional header and the blocks in source order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    pub header: Option<Header>,
    pub items: Vec<(Item, Span)>,
    /// The vectors declared (`q[1..3]`), as (name, first index, last index),
    /// filled when the declarations are expanded into scalars.
    pub vectors: Vec<(String, i64, i64)>,
    /// Set when the file's phases were lowered onto one normalized clock:
    /// `t0` and `tf` may then be static variables that no time declares.
    pub phased: bool,
    /// The lowered phases, in order (empty for one phase).
    pub phases: Vec<PhaseLayout>,
}

/// A lowered phase: its name, its time's ends as written, and the names of
/// its copies (`climb.h`) with the names the user wrote (`h`).
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseLayout {
    pub name: String,
    pub start: Expr,
    pub end: Expr,
    pub states: Vec<(String, String)>,
    pub controls: Vec<(String, String)>,
}
