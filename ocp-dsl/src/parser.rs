//! pest pairs -> syntax tree with spans. Operator precedence is handled by a
//! Pratt parser set up as in section 1.13 of the language reference: unary
//! minus is registered *before* `^`, so `-x^2` is `-(x^2)` and `2^-1` is 0.5.

use crate::ast::*;
use crate::diagnostics::{suggestions, Diagnostic};
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser as _;
use std::sync::OnceLock;

#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
struct OcpParser;

/// The block keywords, for "did you mean" on unknown blocks.
pub const BLOCK_KEYWORDS: &[&str] = &[
    "problem",
    "constants",
    "parameters",
    "table",
    "fn",
    "time",
    "variables",
    "states",
    "controls",
    "define",
    "dynamics",
    "path",
    "initial",
    "final",
    "boundary",
    "minimize",
    "maximize",
    "guess",
    "seed",
    "solver",
    "phase",
    "link",
];

/// All keywords of the language.
pub const KEYWORDS: &[&str] = &[
    "problem",
    "constants",
    "parameters",
    "table",
    "fn",
    "return",
    "let",
    "time",
    "variables",
    "states",
    "controls",
    "define",
    "dynamics",
    "path",
    "initial",
    "final",
    "boundary",
    "minimize",
    "maximize",
    "guess",
    "seed",
    "solver",
    "for",
    "in",
    "scale",
    "and",
    "or",
    "not",
    "phase",
    "link",
    "if",
];

/// Deepest nesting of brackets the parser accepts; deeper input is
/// rejected up front so that no input can exhaust the stack.
const MAX_NESTING: usize = 200;

/// Most terms and operators in one expression: a chain `a + b + ...` nests
/// one level per operator in the syntax tree, and the passes after the
/// parser walk that tree recursively.
pub const MAX_EXPR_SIZE: usize = 10_000;

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg) | Op::prefix(Rule::pos))
            .op(Op::infix(Rule::pow, Assoc::Right))
            .op(Op::postfix(Rule::call) | Op::postfix(Rule::index) | Op::postfix(Rule::field))
    })
}

fn span_of(p: &Pair<Rule>) -> Span {
    let s = p.as_span();
    Span::new(s.start(), s.end())
}

/// Parses a whole file. On a syntax error, returns one diagnostic with a
/// hint for the common slips (P001-P007) where one applies.
pub fn parse_file(text: &str) -> Result<File, Box<Diagnostic>> {
    if let Some(d) = check_nesting(text) {
        return Err(Box::new(d));
    }
    match OcpParser::parse(Rule::file, text) {
        Ok(mut pairs) => {
            let file = pairs.next().expect("file rule");
            if let Some(d) = check_size(&file) {
                return Err(Box::new(d));
            }
            Ok(build_file(file))
        }
        Err(e) => Err(Box::new(syntax_error(text, e))),
    }
}

/// Parses a single expression (used by tests and `--set`).
pub fn parse_expr(text: &str) -> Result<Expr, Box<Diagnostic>> {
    if let Some(d) = check_nesting(text) {
        return Err(Box::new(d));
    }
    match OcpParser::parse(Rule::expr, text) {
        Ok(mut pairs) => {
            let p = pairs.next().expect("expr rule");
            if let Some(d) = check_size(&p) {
                return Err(Box::new(d));
            }
            if p.as_span().end() != text.trim_end().len() {
                let at = p.as_span().end();
                return Err(Box::new(Diagnostic::error(
                    "P000",
                    Span::new(at, at + 1),
                    "unexpected text after the expression",
                )));
            }
            Ok(build_expr(p))
        }
        Err(e) => Err(Box::new(syntax_error(text, e))),
    }
}

/// The first expression with more than [`MAX_EXPR_SIZE`] terms and
/// operators (counted without building the tree, which is what could
/// exhaust the stack).
fn check_size(root: &Pair<Rule>) -> Option<Diagnostic> {
    // expressions nested in the last outermost one are counted with it
    let mut inside_until = 0;
    for p in root.clone().into_inner().flatten() {
        if p.as_rule() != Rule::expr || p.as_span().start() < inside_until {
            continue;
        }
        inside_until = p.as_span().end();
        let size = p.clone().into_inner().flatten().count();
        if size > MAX_EXPR_SIZE {
            let at = p.as_span().start();
            return Some(
                Diagnostic::error(
                    "P009",
                    Span::new(at, at + 1),
                    format!(
                        "expression too long: {size} terms and operators, at most {MAX_EXPR_SIZE}"
                    ),
                )
                .with_label("this expression")
                .with_help("split it into named parts in define { }"),
            );
        }
    }
    None
}

fn check_nesting(text: &str) -> Option<Diagnostic> {
    let mut depth = 0usize;
    let mut in_comment = false;
    let mut in_string = false;
    for (i, c) in text.char_indices() {
        match c {
            '\n' => in_comment = false,
            _ if in_comment => {}
            '"' => in_string = !in_string,
            _ if in_string => {}
            '#' => in_comment = true,
            '(' | '[' | '{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(
                        Diagnostic::error(
                            "P008",
                            Span::new(i, i + 1),
                            format!("brackets nested more than {MAX_NESTING} deep"),
                        )
                        .with_label("too deep"),
                    );
                }
            }
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    None
}

// ---------------------------------------------------------------- syntax errors

fn rule_name(r: &Rule) -> String {
    match r {
        Rule::ident => "a name",
        Rule::number => "a number",
        Rule::string => "a string",
        Rule::semi => "';'",
        Rule::expr => "an expression",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => "an operator",
        Rule::neg | Rule::pos => "a sign",
        Rule::call | Rule::index | Rule::field => "'(', '[' or '.'",
        Rule::array => "'['",
        Rule::paren => "'('",
        Rule::if_expr => "'if'",
        Rule::sum_expr => "'sum'",
        Rule::unit => "a unit",
        Rule::bounds => "'in [lo, hi]'",
        Rule::scale_attr => "'scale'",
        Rule::rel => "a relation ('<=', '>=' or '=')",
        Rule::cmp => "a comparison",
        Rule::EOI => "the end of the file",
        Rule::header
        | Rule::constants
        | Rule::parameters
        | Rule::table
        | Rule::function
        | Rule::time_decl
        | Rule::variables
        | Rule::states
        | Rule::controls
        | Rule::define
        | Rule::dynamics
        | Rule::path
        | Rule::initial
        | Rule::final_block
        | Rule::boundary
        | Rule::objective
        | Rule::guess
        | Rule::seed
        | Rule::solver
        | Rule::phase
        | Rule::link
        | Rule::allow => "a block",
        Rule::value_decl | Rule::var_decl => "a declaration",
        Rule::constraint | Rule::con_for => "a constraint",
        Rule::dyn_eq => "an equation 'der(x) = ...;'",
        Rule::dyn_for => "a for loop",
        Rule::def_entry | Rule::def_for => "a definition",
        Rule::unit_op => "'*' or '/'",
        Rule::label => "a label",
        other => return format!("{other:?}"),
    }
    .to_string()
}

fn word_at(text: &str, pos: usize) -> &str {
    let rest = &text[pos.min(text.len())..];
    let end = rest
        .char_indices()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_'))
        .map(|(i, _)| i)
        .unwrap_or(rest.len());
    &rest[..end]
}

/// End of the last token before `pos` (skipping whitespace and comments).
fn prev_token_end(text: &str, pos: usize) -> usize {
    // Walk back over whitespace; comments are skipped line by line.
    let bytes = text.as_bytes();
    let mut i = pos.min(bytes.len());
    loop {
        while i > 0 && (bytes[i - 1] as char).is_whitespace() {
            i -= 1;
        }
        // If the current line has a comment that ends here, skip it.
        let line_start = text[..i].rfind('\n').map(|p| p + 1).unwrap_or(0);
        match comment_start(&text[line_start..i]) {
            Some(c) if i > 0 => {
                i = line_start + c;
            }
            _ => return i,
        }
    }
}

fn comment_start(line: &str) -> Option<usize> {
    let mut in_str = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => in_str = !in_str,
            '#' if !in_str => return Some(i),
            _ => {}
        }
    }
    None
}

fn error_pos(e: &pest::error::Error<Rule>) -> usize {
    match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    }
}

/// A mistake in the tokens around `pos` (a comparison outside `if`, a
/// non-ASCII letter, `**`, `1.`, `.5`, `2x`), named with its own code.
fn lexical_mistake(text: &str, pos: usize, prev_end: usize, word: &str) -> Option<Diagnostic> {
    let prev_char = text[..prev_end].chars().last();
    let next_char = text[pos..].chars().next();
    // E024: a comparison outside `if(...)`
    let rest = &text[pos..];
    let cmp = if rest.starts_with("!=") {
        Some("!=")
    } else if rest.starts_with('<') && !rest.starts_with("<=") {
        Some("<")
    } else if rest.starts_with('>') && !rest.starts_with(">=") {
        Some(">")
    } else {
        None
    };
    if let Some(op) = cmp {
        return Some(
            Diagnostic::error(
                "E024",
                Span::new(pos, pos + op.len()),
                format!("comparison '{op}' is only allowed in the first argument of if(...)"),
            )
            .with_label("not a constraint relation")
            .with_help("constraints use <=, >= or ="),
        );
    }
    // a letter outside ASCII (names are [A-Za-z_][A-Za-z0-9_]*, section 1.2)
    if let Some(c) = next_char.filter(|c| !c.is_ascii() && c.is_alphanumeric()) {
        return Some(
            Diagnostic::error(
                "P000",
                Span::new(pos, pos + c.len_utf8()),
                format!("names are written in ASCII letters, digits and `_`; found `{c}`"),
            )
            .with_label("not an ASCII letter")
            .with_help("spell the name in ASCII, e.g. `theta` instead of `θ`"),
        );
    }
    // P003: `**`
    if next_char == Some('*') && prev_char == Some('*') {
        return Some(
            Diagnostic::error("P003", Span::new(pos - 1, pos + 1), "use `^` for powers")
                .with_label("`**` is not an operator")
                .with_help("write `x^2` for x squared"),
        );
    }
    // P004: `1.` with no digit after the point
    if prev_char == Some('.') && prev_end == pos && prev_end >= 2 {
        let before = text[..prev_end - 1].chars().last();
        if before.is_some_and(|c| c.is_ascii_digit()) {
            let num_start = text[..prev_end - 1]
                .rfind(|c: char| !(c.is_ascii_digit()))
                .map_or(0, |p| after_char(text, p));
            let lit = &text[num_start..prev_end];
            return Some(
                Diagnostic::error(
                    "P004",
                    Span::new(num_start, prev_end),
                    format!("a decimal point must be followed by a digit: write `{lit}0`"),
                )
                .with_label("incomplete number"),
            );
        }
    }
    // `.5`
    if next_char == Some('.') && text[pos + 1..].starts_with(|c: char| c.is_ascii_digit()) {
        let digits = word_at(text, pos + 1);
        return Some(
            Diagnostic::error(
                "P004",
                Span::new(pos, pos + 1 + digits.len()),
                format!("a number must start with a digit: write `0.{digits}`"),
            )
            .with_label("incomplete number"),
        );
    }
    // P002: `2x`
    if prev_end == pos
        && prev_char.is_some_and(|c| c.is_ascii_digit())
        && next_char.is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '(')
    {
        let num_start = text[..prev_end]
            .rfind(|c: char| !(c.is_ascii_digit() || c == '.'))
            .map_or(0, |p| after_char(text, p));
        let num = &text[num_start..prev_end];
        let rhs = if next_char == Some('(') { "(" } else { word };
        return Some(
            Diagnostic::error(
                "P002",
                Span::new(num_start, pos + rhs.len().max(1)),
                format!("implicit multiplication is not supported: write `{num}*{rhs}`"),
            )
            .with_label("missing `*`"),
        );
    }
    None
}

/// The byte after the character that starts at `p`.
fn after_char(text: &str, p: usize) -> usize {
    p + text[p..].chars().next().map_or(1, char::len_utf8)
}

fn syntax_error(text: &str, e: pest::error::Error<Rule>) -> Diagnostic {
    let pos = error_pos(&e).min(text.len());
    let (positives, _) = match &e.variant {
        pest::error::ErrorVariant::ParsingError {
            positives,
            negatives,
        } => (positives.clone(), negatives.clone()),
        pest::error::ErrorVariant::CustomError { .. } => (vec![], vec![]),
    };
    let here = Span::new(pos, (pos + 1).min(text.len()).max(pos));
    let word = word_at(text, pos);
    let prev_end = prev_token_end(text, pos);
    let next_char = text[pos..].chars().next();
    let expects_name = positives.contains(&Rule::ident);

    if let Some(d) = lexical_mistake(text, pos, prev_end, word) {
        return d;
    }
    // P007: a keyword where a name was expected
    if expects_name && !word.is_empty() && KEYWORDS.contains(&word) {
        return Diagnostic::error(
            "P007",
            Span::new(pos, pos + word.len()),
            format!("`{word}` is a keyword and cannot be used as a name"),
        )
        .with_label("keyword")
        .with_help(format!("choose another name, such as `{word}_`"));
    }
    // P006: an unknown block at the top level
    let at_top_level = positives.iter().any(|r| {
        matches!(
            r,
            Rule::EOI | Rule::constants | Rule::states | Rule::dynamics | Rule::objective
        )
    });
    if let Some(d) = not_yet_supported(text, pos, next_char) {
        return d;
    }
    if at_top_level && !word.is_empty() && !KEYWORDS.contains(&word) {
        let mut d = Diagnostic::error(
            "P006",
            Span::new(pos, pos + word.len()),
            match suggestions(word, BLOCK_KEYWORDS.iter().copied(), 1).first() {
                Some(s) => format!("unknown block `{word}`; did you mean `{s}`?"),
                None => format!("unknown block `{word}`"),
            },
        )
        .with_label("not a block");
        d = d.with_help(format!("blocks are: {}", BLOCK_KEYWORDS.join(", ")));
        return d;
    }
    // P005: an unclosed `(`
    if let Some(open) = unclosed_paren(text, pos) {
        if matches!(next_char, Some(';' | '}' | '<' | '>' | '=' | ',') | None) {
            return Diagnostic::error("P005", here, "unclosed `(`")
                .with_label("expected `)` before this")
                .with_secondary(Span::new(open, open + 1), "opened here");
        }
    }
    // P001: a missing `;` (the parse goes further once one is inserted)
    if prev_end < pos && text[prev_end..pos].contains('\n') && semicolon_helps(text, prev_end, pos)
    {
        let next_word = word_at(text, pos);
        let next_len = next_word.len().max(1);
        let (line, _) = line_of(text, prev_end);
        return Diagnostic::error(
            "P001",
            Span::new(prev_end, prev_end + 1),
            format!("expected ';' at the end of line {line}"),
        )
        .with_label("add ';' here")
        .with_secondary(
            Span::new(pos, pos + next_len),
            "the next statement starts here",
        );
    }
    if semicolon_helps(text, prev_end, pos) && next_char.is_some() {
        return Diagnostic::error("P001", here, "expected ';'").with_label("add ';' before this");
    }
    // generic: pest's positives in plain words
    let mut wanted: Vec<String> = positives.iter().map(rule_name).collect();
    wanted.sort();
    wanted.dedup();
    let found = match next_char {
        None => "the end of the file".to_string(),
        Some(_) if !word.is_empty() => format!("`{word}`"),
        Some(c) => format!("`{c}`"),
    };
    let msg = if wanted.is_empty() {
        format!("unexpected {found}")
    } else {
        format!("expected {}, found {found}", join_or(&wanted))
    };
    Diagnostic::error("P000", here, msg).with_label("unexpected here")
}

/// P010: a construct of a later version of the language (docs/ocp-language.md
/// section 4), named, where the parser would only say what it expected.
fn not_yet_supported(text: &str, pos: usize, next_char: Option<char>) -> Option<Diagnostic> {
    // `q[1..3]` in a declaration block
    let block = enclosing_block(text, pos);
    let declares = ["states", "controls", "variables", "parameters"].contains(&block);
    if declares && next_char == Some('[') {
        let name_start = word_start(&text[..pos]);
        let name = &text[name_start..pos];
        return Some(
            Diagnostic::error(
                "P010",
                Span::new(name_start, pos + 1),
                format!("vector {block} (`{name}[...]`) are not supported yet"),
            )
            .with_label("a later version of the language")
            .with_help(format!(
                "declare one name per component, as `{name}1; {name}2; {name}3;`"
            )),
        );
    }
    None
}

/// Where the identifier that ends `s` starts (its length if none does). The
/// character before it may be any character, of any width.
fn word_start(s: &str) -> usize {
    s.char_indices()
        .rev()
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '_'))
        .map_or(0, |(p, c)| p + c.len_utf8())
}

/// The keyword of the innermost `{` block open at `pos` ("" at the top level).
fn enclosing_block(text: &str, pos: usize) -> &str {
    let mut depth = 0usize;
    for (i, c) in text[..pos].char_indices().rev() {
        match c {
            '}' => depth += 1,
            '{' if depth > 0 => depth -= 1,
            '{' => {
                let before = text[..i].trim_end();
                return &before[word_start(before)..];
            }
            _ => {}
        }
    }
    ""
}

fn line_of(text: &str, pos: usize) -> (usize, usize) {
    let line = text[..pos].matches('\n').count() + 1;
    (line, 0)
}

fn join_or(items: &[String]) -> String {
    match items.len() {
        0 => String::new(),
        1 => items[0].clone(),
        n => format!("{} or {}", items[..n - 1].join(", "), items[n - 1]),
    }
}

/// True if inserting `;` at `at` lets the parse reach beyond `err_pos`.
fn semicolon_helps(text: &str, at: usize, err_pos: usize) -> bool {
    let mut fixed = String::with_capacity(text.len() + 1);
    fixed.push_str(&text[..at]);
    fixed.push(';');
    fixed.push_str(&text[at..]);
    match OcpParser::parse(Rule::file, &fixed) {
        Ok(_) => true,
        Err(e) => error_pos(&e) > err_pos + 1,
    }
}

/// The byte offset of a `(` before `pos` that is not closed, in the current statement.
fn unclosed_paren(text: &str, pos: usize) -> Option<usize> {
    let stmt_start = text[..pos]
        .rfind([';', '{', '}'])
        .map(|p| p + 1)
        .unwrap_or(0);
    let mut stack = Vec::new();
    let mut in_comment = false;
    for (i, c) in text[stmt_start..pos].char_indices() {
        match c {
            '\n' => in_comment = false,
            _ if in_comment => {}
            '#' => in_comment = true,
            '(' => stack.push(stmt_start + i),
            ')' => {
                stack.pop();
            }
            _ => {}
        }
    }
    stack.last().copied()
}

// ---------------------------------------------------------------- tree building

fn build_file(file: Pair<Rule>) -> File {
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

pub(crate) fn build_expr(p: Pair<Rule>) -> Expr {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn show(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Number(v) => format!("{v}"),
            ExprKind::Name(i) => i.name.clone(),
            ExprKind::Unary(UnOp::Neg, a) => format!("(-{})", show(a)),
            ExprKind::Unary(UnOp::Pos, a) => format!("(+{})", show(a)),
            ExprKind::Binary(op, a, b) => format!("({} {} {})", show(a), op.symbol(), show(b)),
            ExprKind::Call(f, args) => format!(
                "{}({})",
                show(f),
                args.iter().map(show).collect::<Vec<_>>().join(", ")
            ),
            ExprKind::Index(a, ix) => format!(
                "{}[{}]",
                show(a),
                ix.iter().map(show).collect::<Vec<_>>().join(", ")
            ),
            ExprKind::Field(a, f) => format!("{}.{}", show(a), f.name),
            ExprKind::Array(v) => {
                format!("[{}]", v.iter().map(show).collect::<Vec<_>>().join(", "))
            }
            ExprKind::If(..) => "if(..)".into(),
            ExprKind::Sum(_, e) => format!("sum(.., {})", show(e)),
            ExprKind::Quantity(v, _) => format!("{v}[unit]"),
        }
    }

    fn p(s: &str) -> String {
        show(&parse_expr(s).unwrap())
    }

    #[test]
    fn precedence_of_section_1_10() {
        assert_eq!(p("-x^2"), "(-(x ^ 2))");
        assert_eq!(p("-2^2"), "(-(2 ^ 2))");
        assert_eq!(p("2^-1"), "(2 ^ (-1))");
        assert_eq!(p("a^b^c"), "(a ^ (b ^ c))");
        assert_eq!(p("a^-b^c"), "(a ^ (-(b ^ c)))");
        assert_eq!(p("a/b/c"), "((a / b) / c)");
        assert_eq!(p("1/2*x"), "((1 / 2) * x)");
        assert_eq!(p("-obs[k].a"), "(-obs[k].a)");
        assert_eq!(p("x(tf)^2"), "(x(tf) ^ 2)");
        assert_eq!(p("a - b - c"), "((a - b) - c)");
        assert_eq!(p("a + b*c"), "(a + (b * c))");
    }

    #[test]
    fn parses_the_flagship() {
        let text = include_str!("../../models/auv.ocp");
        let f = parse_file(text).unwrap();
        assert!(f.header.is_some());
        assert!(f.items.len() > 10);
    }
}
