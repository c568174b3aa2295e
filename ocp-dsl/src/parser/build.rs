//! pest pairs to the syntax tree, one function per grammar rule.

use super::*;

pub(super) fn build_file(file: Pair<Rule>) -> File {
    let mut out = File::default();
    for p in file.into_inner() {
        let span = span_of(&p);
        if p.as_rule() == Rule::header {
            let mut it = p.into_inner();
            let name = ident(it.next().unwrap());
            let description = it
                .next()
                .filter(|q| q.as_rule() == Rule::string)
                .map(string);
            out.header = Some(Header {
                name,
                description,
                span,
            });
            continue;
        }
        if let Some(item) = build_item(p) {
            out.items.push((item, span));
        }
    }
    out
}

/// One block of the file or of a phase (`None` for the end of input).
fn build_item(p: Pair<Rule>) -> Option<Item> {
    Some(match p.as_rule() {
        Rule::constants => Item::Constants(p.into_inner().map(value_decl).collect()),
        Rule::parameters => Item::Parameters(p.into_inner().map(value_decl).collect()),
        Rule::table => Item::Table(table(p)),
        Rule::function => Item::Function(function(p)),
        Rule::time_decl => Item::Time(time_decl(p)),
        Rule::variables => Item::Variables(p.into_inner().map(var_decl).collect()),
        Rule::states => Item::States(p.into_inner().map(var_decl).collect()),
        Rule::controls => Item::Controls(p.into_inner().map(var_decl).collect()),
        Rule::define => Item::Define(p.into_inner().map(def_item).collect()),
        Rule::dynamics => Item::Dynamics(p.into_inner().map(dyn_item).collect()),
        Rule::path => Item::Path(p.into_inner().map(con_item).collect()),
        Rule::initial => Item::Initial(p.into_inner().map(con_item).collect()),
        Rule::final_block => Item::Final(p.into_inner().map(con_item).collect()),
        Rule::boundary => Item::Boundary(p.into_inner().map(con_item).collect()),
        Rule::objective => Item::Objective(objective(p)),
        Rule::guess => Item::Guess(p.into_inner().map(guess_entry).collect()),
        Rule::seed => Item::Seed(seed(p)),
        Rule::solver => Item::Solver(p.into_inner().map(solver_entry).collect()),
        Rule::allow => Item::Allow(
            p.into_inner()
                .filter(|q| q.as_rule() == Rule::ident)
                .map(ident)
                .collect(),
        ),
        Rule::phase => {
            let span = span_of(&p);
            let mut it = p.into_inner();
            let name = ident(it.next().unwrap());
            let items = it
                .filter_map(|q| {
                    let s = span_of(&q);
                    build_item(q).map(|i| (i, s))
                })
                .collect();
            Item::Phase(Phase { name, items, span })
        }
        Rule::link => Item::Link(p.into_inner().map(con_item).collect()),
        Rule::EOI => return None,
        r => unreachable!("unexpected rule {r:?} at file level"),
    })
}

fn ident(p: Pair<Rule>) -> Ident {
    Ident {
        name: p.as_str().to_string(),
        span: span_of(&p),
    }
}

fn string(p: Pair<Rule>) -> String {
    p.into_inner()
        .next()
        .map(|q| q.as_str().to_string())
        .unwrap_or_default()
}

fn value_decl(p: Pair<Rule>) -> ValueDecl {
    let span = span_of(&p);
    let mut name = None;
    let mut unit_ = None;
    let mut value = None;
    let mut description = None;
    for q in p.into_inner() {
        match q.as_rule() {
            Rule::ident => name = Some(ident(q)),
            Rule::unit => unit_ = Some(unit(q)),
            Rule::expr => value = Some(build_expr(q)),
            Rule::string => description = Some(string(q)),
            _ => {}
        }
    }
    ValueDecl {
        name: name.unwrap(),
        unit: unit_,
        value: value.unwrap(),
        description,
        span,
    }
}

fn table(p: Pair<Rule>) -> Table {
    let span = span_of(&p);
    let mut it = p.into_inner();
    let name = ident(it.next().unwrap());
    let mut columns = Vec::new();
    let mut rows = Vec::new();
    let mut file = None;
    for q in it {
        match q.as_rule() {
            Rule::column => {
                let mut c = q.into_inner();
                let name = ident(c.next().unwrap());
                columns.push(Column {
                    name,
                    unit: c.next().map(unit),
                });
            }
            Rule::row => rows.push(Row {
                span: span_of(&q),
                cells: q.into_inner().map(build_expr).collect(),
            }),
            Rule::table_file => {
                let s = q.into_inner().next().unwrap();
                file = Some((string(s.clone()), span_of(&s)));
            }
            _ => {}
        }
    }
    Table {
        name,
        columns,
        rows,
        file,
        span,
    }
}

fn function(p: Pair<Rule>) -> Function {
    let span = span_of(&p);
    let mut it = p.into_inner();
    let name = ident(it.next().unwrap());
    let mut params = Vec::new();
    let mut lets = Vec::new();
    let mut body = None;
    for q in it {
        match q.as_rule() {
            Rule::fn_params => params = q.into_inner().map(ident).collect(),
            Rule::fn_expr_body => body = Some(build_expr(q.into_inner().next().unwrap())),
            Rule::fn_block_body => {
                for r in q.into_inner() {
                    match r.as_rule() {
                        Rule::let_stmt => {
                            let mut l = r.into_inner();
                            lets.push(LetStmt {
                                name: ident(l.next().unwrap()),
                                value: build_expr(l.next().unwrap()),
                            });
                        }
                        Rule::expr => body = Some(build_expr(r)),
                        _ => {}
                    }
                }
            }
            _ => {}
        }
    }
    Function {
        name,
        params,
        lets,
        body: body.unwrap(),
        span,
    }
}

fn time_decl(p: Pair<Rule>) -> TimeDecl {
    let span = span_of(&p);
    let mut name = None;
    let mut unit_ = None;
    let mut ends = Vec::new();
    for q in p.into_inner() {
        match q.as_rule() {
            Rule::ident => name = Some(ident(q)),
            Rule::unit => unit_ = Some(unit(q)),
            Rule::expr => ends.push(build_expr(q)),
            _ => {}
        }
    }
    let end = ends.pop().unwrap();
    let start = ends.pop().unwrap();
    TimeDecl {
        name: name.unwrap(),
        unit: unit_,
        start,
        end,
        span,
    }
}

fn var_decl(p: Pair<Rule>) -> VarDecl {
    let span = span_of(&p);
    let mut d = VarDecl {
        name: Ident {
            name: String::new(),
            span,
        },
        range: None,
        unit: None,
        bounds: None,
        scale: None,
        description: None,
        span,
    };
    for q in p.into_inner() {
        match q.as_rule() {
            Rule::ident => d.name = ident(q),
            Rule::var_range => {
                let mut r = q.into_inner();
                d.range = Some((build_expr(r.next().unwrap()), build_expr(r.next().unwrap())));
            }
            Rule::unit => d.unit = Some(unit(q)),
            Rule::bounds => {
                let mut b = q.into_inner();
                d.bounds = Some((build_expr(b.next().unwrap()), build_expr(b.next().unwrap())));
            }
            Rule::scale_attr => d.scale = Some(build_expr(q.into_inner().next().unwrap())),
            Rule::string => d.description = Some(string(q)),
            _ => {}
        }
    }
    d
}

fn iters(p: Pair<Rule>) -> Vec<Iter> {
    p.into_inner()
        .map(|it| {
            let span = span_of(&it);
            let mut i = it.into_inner();
            let var = ident(i.next().unwrap());
            let dom = i.next().unwrap();
            let domain = match dom.as_rule() {
                Rule::range => {
                    let mut r = dom.into_inner();
                    IterDomain::Range(build_expr(r.next().unwrap()), build_expr(r.next().unwrap()))
                }
                _ => IterDomain::Table(ident(dom)),
            };
            Iter { var, domain, span }
        })
        .collect()
}

fn def_item(p: Pair<Rule>) -> DefItem {
    let span = span_of(&p);
    match p.as_rule() {
        Rule::def_for => {
            let mut it = p.into_inner();
            let its = iters(it.next().unwrap());
            DefItem::For(its, it.map(def_item).collect(), span)
        }
        _ => {
            let mut e = DefEntry {
                name: Ident {
                    name: String::new(),
                    span,
                },
                indices: vec![],
                unit: None,
                value: Expr {
                    kind: ExprKind::Number(0.0),
                    span,
                },
                span,
            };
            for q in p.into_inner() {
                match q.as_rule() {
                    Rule::ident => e.name = ident(q),
                    Rule::def_indices => e.indices = q.into_inner().map(ident).collect(),
                    Rule::unit => e.unit = Some(unit(q)),
                    Rule::expr => e.value = build_expr(q),
                    _ => {}
                }
            }
            DefItem::Entry(e)
        }
    }
}

fn dyn_item(p: Pair<Rule>) -> DynItem {
    let span = span_of(&p);
    match p.as_rule() {
        Rule::dyn_for => {
            let mut it = p.into_inner();
            let its = iters(it.next().unwrap());
            DynItem::For(its, it.map(dyn_item).collect(), span)
        }
        _ => DynItem::Eq(Box::new(dyn_eq(p))),
    }
}

fn dyn_eq(p: Pair<Rule>) -> DynEq {
    let span = span_of(&p);
    let mut mass = None;
    let mut state = None;
    let mut index = None;
    let mut lhs_start = None;
    let mut lhs_end = 0;
    let mut rhs = None;
    for q in p.into_inner() {
        match q.as_rule() {
            Rule::mass => {
                lhs_start = Some(q.as_span().start());
                let inner = q.into_inner().next().unwrap();
                mass = Some(match inner.as_rule() {
                    Rule::expr => build_expr(inner),
                    Rule::number => number_expr(inner),
                    _ => {
                        let id = ident(inner);
                        Expr {
                            span: id.span,
                            kind: ExprKind::Name(id),
                        }
                    }
                });
            }
            Rule::der_lhs => {
                lhs_start.get_or_insert(q.as_span().start());
                lhs_end = q.as_span().end();
                let mut inner = q.into_inner();
                state = Some(ident(inner.next().unwrap()));
                index = inner.next().map(build_expr);
            }
            Rule::expr => rhs = Some(build_expr(q)),
            _ => {}
        }
    }
    DynEq {
        mass,
        state: state.unwrap(),
        index,
        lhs_span: Span::new(lhs_start.unwrap_or(span.start), lhs_end),
        rhs: rhs.unwrap(),
        span,
    }
}

fn rel(p: Pair<Rule>) -> (Rel, Span) {
    let r = match p.as_str() {
        "<=" => Rel::Le,
        ">=" => Rel::Ge,
        _ => Rel::Eq,
    };
    (r, span_of(&p))
}

fn con_item(p: Pair<Rule>) -> ConItem {
    let span = span_of(&p);
    match p.as_rule() {
        Rule::con_for => {
            let mut it = p.into_inner();
            let its = iters(it.next().unwrap());
            ConItem::For(its, it.map(con_item).collect(), span)
        }
        _ => {
            let mut label = None;
            let mut exprs = Vec::new();
            let mut rels = Vec::new();
            for q in p.into_inner() {
                match q.as_rule() {
                    Rule::label => {
                        let lspan = span_of(&q);
                        let mut l = q.into_inner();
                        let name = ident(l.next().unwrap());
                        label = Some(Label {
                            name,
                            indices: l.map(build_expr).collect(),
                            span: lspan,
                        });
                    }
                    Rule::expr => exprs.push(build_expr(q)),
                    Rule::rel => rels.push(rel(q)),
                    _ => {}
                }
            }
            let mut ex = exprs.into_iter();
            let first = ex.next().unwrap();
            let second = ex.next().unwrap();
            let rest = ex.next().map(|e| (rels[1], e));
            ConItem::Constraint(Box::new(Constraint {
                label,
                first,
                rel1: rels[0],
                second,
                rest,
                span,
            }))
        }
    }
}

fn objective(p: Pair<Rule>) -> Objective {
    let span = span_of(&p);
    let mut sense = Sense::Minimize;
    let mut expr = None;
    for q in p.into_inner() {
        match q.as_rule() {
            Rule::maximize_kw => sense = Sense::Maximize,
            Rule::expr => expr = Some(build_expr(q)),
            _ => {}
        }
    }
    Objective {
        sense,
        expr: expr.unwrap(),
        span,
    }
}

fn guess_entry(p: Pair<Rule>) -> GuessEntry {
    let span = span_of(&p);
    let mut it = p.into_inner();
    let name = ident(it.next().unwrap());
    let mut it = it.filter(|q| q.as_rule() == Rule::expr);
    let first = build_expr(it.next().unwrap());
    match it.next() {
        Some(v) => GuessEntry {
            name,
            index: Some(first),
            value: build_expr(v),
            span,
        },
        None => GuessEntry {
            name,
            index: None,
            value: first,
            span,
        },
    }
}

fn seed(p: Pair<Rule>) -> Seed {
    let span = span_of(&p);
    let mut it = p.into_inner();
    let kind = ident(it.next().unwrap());
    let entries = it
        .map(|q| {
            let span = span_of(&q);
            let mut e = q.into_inner();
            let key = ident(e.next().unwrap());
            let v = e.next().unwrap();
            let value_span = span_of(&v);
            let value = match v.as_rule() {
                Rule::names => SeedValue::Names(
                    v.into_inner()
                        .map(|n| Ident {
                            name: n.as_str().to_string(),
                            span: span_of(&n),
                        })
                        .collect(),
                ),
                Rule::tuple => SeedValue::Tuple(v.into_inner().map(build_expr).collect()),
                Rule::string => SeedValue::Str(string(v)),
                _ => SeedValue::Expr(build_expr(v)),
            };
            SeedEntry {
                key,
                value,
                value_span,
                span,
            }
        })
        .collect();
    Seed {
        kind,
        entries,
        span,
        phase: None,
    }
}

fn solver_entry(p: Pair<Rule>) -> SolverEntry {
    let span = span_of(&p);
    let mut it = p.into_inner();
    let key = ident(it.next().unwrap());
    let v = it.next().unwrap();
    let value_span = span_of(&v);
    let value = match v.as_rule() {
        Rule::string => OptValue::Str(string(v)),
        _ => OptValue::Expr(build_expr(v)),
    };
    SolverEntry {
        key,
        value,
        value_span,
        span,
    }
}

fn unit(p: Pair<Rule>) -> Unit {
    let span = span_of(&p);
    let e = p.into_inner().next().unwrap();
    Unit {
        expr: unit_expr(e),
        span: Span::new(span.start + 1, span.end),
    }
}

fn unit_expr(p: Pair<Rule>) -> UnitExpr {
    let mut it = p.into_inner();
    let mut acc = unit_term(it.next().unwrap());
    while let Some(op) = it.next() {
        let rhs = unit_term(it.next().unwrap());
        acc = if op.as_str() == "*" {
            UnitExpr::Mul(Box::new(acc), Box::new(rhs))
        } else {
            UnitExpr::Div(Box::new(acc), Box::new(rhs))
        };
    }
    acc
}

fn unit_term(p: Pair<Rule>) -> UnitExpr {
    let mut it = p.into_inner();
    let atom = it.next().unwrap().into_inner().next().unwrap();
    let base = match atom.as_rule() {
        Rule::unit_one => UnitExpr::One,
        Rule::unit_name => UnitExpr::Name(Ident {
            name: atom.as_str().to_string(),
            span: span_of(&atom),
        }),
        _ => unit_expr(atom),
    };
    match it.next() {
        Some(pw) => UnitExpr::Pow(Box::new(base), pw.as_str().parse().unwrap_or(i32::MAX)),
        None => base,
    }
}

fn number_expr(p: Pair<Rule>) -> Expr {
    Expr {
        span: span_of(&p),
        kind: ExprKind::Number(p.as_str().parse().unwrap_or(f64::INFINITY)),
    }
}

pub(super) fn build_expr(p: Pair<Rule>) -> Expr {
    debug_assert_eq!(p.as_rule(), Rule::expr);
    pratt()
        .map_primary(primary)
        .map_prefix(|op, rhs| {
            let span = span_of(&op).to(rhs.span);
            let o = if op.as_rule() == Rule::neg {
                UnOp::Neg
            } else {
                UnOp::Pos
            };
            Expr {
                kind: ExprKind::Unary(o, Box::new(rhs)),
                span,
            }
        })
        .map_postfix(|lhs, op| {
            let span = lhs.span.to(span_of(&op));
            let kind = match op.as_rule() {
                Rule::call => {
                    ExprKind::Call(Box::new(lhs), op.into_inner().map(build_expr).collect())
                }
                Rule::index => {
                    ExprKind::Index(Box::new(lhs), op.into_inner().map(build_expr).collect())
                }
                _ => ExprKind::Field(Box::new(lhs), ident(op.into_inner().next().unwrap())),
            };
            Expr { kind, span }
        })
        .map_infix(|lhs, op, rhs| {
            let span = lhs.span.to(rhs.span);
            let o = match op.as_rule() {
                Rule::add => BinOp::Add,
                Rule::sub => BinOp::Sub,
                Rule::mul => BinOp::Mul,
                Rule::div => BinOp::Div,
                _ => BinOp::Pow,
            };
            Expr {
                kind: ExprKind::Binary(o, Box::new(lhs), Box::new(rhs)),
                span,
            }
        })
        .parse(p.into_inner())
}

fn primary(p: Pair<Rule>) -> Expr {
    let span = span_of(&p);
    match p.as_rule() {
        Rule::number => number_expr(p),
        Rule::ident => {
            let id = ident(p);
            Expr {
                kind: ExprKind::Name(id),
                span,
            }
        }
        Rule::paren => {
            let mut e = build_expr(p.into_inner().next().unwrap());
            e.span = span;
            e
        }
        Rule::array => Expr {
            kind: ExprKind::Array(p.into_inner().map(build_expr).collect()),
            span,
        },
        Rule::if_expr => {
            let mut it = p.into_inner();
            let c = cond(it.next().unwrap());
            let a = build_expr(it.next().unwrap());
            let b = build_expr(it.next().unwrap());
            Expr {
                kind: ExprKind::If(Box::new(c), Box::new(a), Box::new(b)),
                span,
            }
        }
        Rule::quantity => {
            let mut it = p.into_inner();
            let n = number_expr(it.next().unwrap());
            let ExprKind::Number(v) = n.kind else {
                unreachable!("a quantity starts with a number")
            };
            let u = it.next().unwrap();
            let unit = Unit {
                span: span_of(&u),
                expr: unit_expr(u),
            };
            Expr {
                kind: ExprKind::Quantity(v, unit),
                span,
            }
        }
        Rule::sum_expr => {
            let mut it = p.into_inner();
            let its = iters(it.next().unwrap());
            let body = build_expr(it.next().unwrap());
            Expr {
                kind: ExprKind::Sum(its, Box::new(body)),
                span,
            }
        }
        Rule::expr => build_expr(p),
        r => unreachable!("unexpected primary {r:?}"),
    }
}

fn cond(p: Pair<Rule>) -> Cond {
    match p.as_rule() {
        Rule::cond => {
            let mut v: Vec<Cond> = p.into_inner().map(cond).collect();
            if v.len() == 1 {
                v.pop().unwrap()
            } else {
                Cond::Or(v)
            }
        }
        Rule::cond_and => {
            let mut v: Vec<Cond> = p.into_inner().map(cond).collect();
            if v.len() == 1 {
                v.pop().unwrap()
            } else {
                Cond::And(v)
            }
        }
        Rule::cond_not => {
            let mut it = p.into_inner();
            let first = it.next().unwrap();
            if first.as_rule() == Rule::not_kw {
                Cond::Not(Box::new(cond(it.next().unwrap())))
            } else {
                cond(first)
            }
        }
        Rule::cond_atom => {
            let q = p.into_inner().next().unwrap();
            if q.as_rule() == Rule::expr {
                Cond::Bare(build_expr(q))
            } else {
                cond(q)
            }
        }
        Rule::cmp_expr => {
            let span = span_of(&p);
            let mut it = p.into_inner();
            let a = build_expr(it.next().unwrap());
            let op = match it.next().unwrap().as_str() {
                "<" => CmpOp::Lt,
                "<=" => CmpOp::Le,
                ">" => CmpOp::Gt,
                ">=" => CmpOp::Ge,
                "==" => CmpOp::Eq,
                _ => CmpOp::Ne,
            };
            let b = build_expr(it.next().unwrap());
            Cond::Cmp(op, a, b, span)
        }
        r => unreachable!("unexpected condition rule {r:?}"),
    }
}
