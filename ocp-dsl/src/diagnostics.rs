//! Diagnostics: codes, spans and their rendering as `file:line:col`, the
//! source line, a caret under the span and `help:` lines (section 3.2 of
//! the language reference).

use crate::ast::Span;
use std::fmt::Write as _;

/// Whether a diagnostic stops the compilation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// The model is not compiled.
    Error,
    /// The model is compiled; something in it is likely a mistake.
    Warning,
}

/// A span of the user's file with a short text shown under it.
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    /// Where, in bytes of the file.
    pub span: Span,
    /// The text under the caret (may be empty).
    pub message: String,
}

/// One finding about a model file.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// `P001`..`P007` for syntax, `E001`.. for errors, `W041`.. for warnings.
    pub code: &'static str,
    /// The one-line message after the code.
    pub message: String,
    /// The span the message is about.
    pub primary: Label,
    /// Other spans that explain it (where a name was first declared).
    pub secondary: Vec<Label>,
    /// `note:` lines: facts that explain the message.
    pub notes: Vec<String>,
    /// `help:` lines: what to write instead.
    pub helps: Vec<String>,
}

impl Diagnostic {
    /// An error with code `code` at `span`.
    pub fn error(code: &'static str, span: Span, message: impl Into<String>) -> Self {
        Self::new(Severity::Error, code, span, message)
    }
    /// A warning with code `code` at `span`.
    pub fn warning(code: &'static str, span: Span, message: impl Into<String>) -> Self {
        Self::new(Severity::Warning, code, span, message)
    }
    fn new(severity: Severity, code: &'static str, span: Span, message: impl Into<String>) -> Self {
        Diagnostic {
            severity,
            code,
            message: message.into(),
            primary: Label {
                span,
                message: String::new(),
            },
            secondary: Vec::new(),
            notes: Vec::new(),
            helps: Vec::new(),
        }
    }
    /// The text under the primary caret.
    pub fn with_label(mut self, message: impl Into<String>) -> Self {
        self.primary.message = message.into();
        self
    }
    /// Adds a second span with its own text.
    pub fn with_secondary(mut self, span: Span, message: impl Into<String>) -> Self {
        self.secondary.push(Label {
            span,
            message: message.into(),
        });
        self
    }
    /// Adds a `note:` line.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }
    /// Adds a `help:` line.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.helps.push(help.into());
        self
    }
    /// True for an error, false for a warning.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// A source text with its name, for turning byte offsets into lines and columns.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The name shown in messages (the path as given).
    pub name: String,
    /// The whole text.
    pub text: String,
    line_starts: Vec<usize>,
}

impl SourceFile {
    /// A source named `name` with the text `text`.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        let mut line_starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                line_starts.push(i + 1);
            }
        }
        SourceFile {
            name: name.into(),
            text,
            line_starts,
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = self.clamp(offset);
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let col = self.text[self.line_starts[line]..offset].chars().count() + 1;
        (line + 1, col)
    }

    fn clamp(&self, mut offset: usize) -> usize {
        offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        offset
    }

    /// The text of 1-based line `line`, without its newline.
    pub fn line_text(&self, line: usize) -> &str {
        let start = self.line_starts[line - 1];
        let end = self
            .line_starts
            .get(line)
            .map(|&e| e - 1)
            .unwrap_or(self.text.len());
        self.text[start..end.max(start)].trim_end_matches('\r')
    }

    /// The text a span covers (clamped to the file and to characters).
    pub fn snippet(&self, span: Span) -> &str {
        let s = self.clamp(span.start);
        let e = self.clamp(span.end.max(s));
        &self.text[s..e]
    }

    /// `file:line:col` of a span's start.
    pub fn location(&self, span: Span) -> String {
        let (l, c) = self.line_col(span.start);
        format!("{}:{}:{}", self.name, l, c)
    }

    /// Renders one diagnostic, rustc style.
    pub fn render(&self, d: &Diagnostic) -> String {
        let mut out = String::new();
        let sev = match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let _ = writeln!(out, "{sev}[{}]: {}", d.code, d.message);
        let mut labels: Vec<(&Label, bool)> = vec![(&d.primary, true)];
        labels.extend(d.secondary.iter().map(|l| (l, false)));
        let max_line = labels
            .iter()
            .map(|(l, _)| self.line_col(l.span.start).0)
            .max()
            .unwrap_or(1);
        let w = max_line.to_string().len();
        let pad = " ".repeat(w);
        let _ = writeln!(out, "{pad}--> {}", self.location(d.primary.span));
        let _ = writeln!(out, "{pad} |");
        labels.sort_by_key(|(l, p)| (self.line_col(l.span.start).0, !*p));
        let mut last_line = 0;
        for (label, primary) in labels {
            let (line, col) = self.line_col(label.span.start);
            if last_line != 0 && line > last_line + 1 {
                let _ = writeln!(out, "{pad} ·");
            }
            if line != last_line {
                let _ = writeln!(out, "{line:>w$} | {}", self.line_text(line));
            }
            last_line = line;
            let (end_line, end_col) = self.line_col(label.span.end);
            let width = if end_line == line {
                end_col.saturating_sub(col).max(1)
            } else {
                (self.line_text(line).chars().count() + 1)
                    .saturating_sub(col)
                    .max(1)
            };
            let mark = if primary { "^" } else { "-" };
            let _ = writeln!(
                out,
                "{pad} | {}{} {}",
                " ".repeat(col - 1),
                mark.repeat(width),
                label.message
            )
            .map(|_| ());
        }
        for n in &d.notes {
            let _ = writeln!(out, "{pad} = note: {n}");
        }
        for h in &d.helps {
            let _ = writeln!(out, "{pad} = help: {h}");
        }
        // trailing spaces after an empty label message are noise
        out.lines()
            .map(|l| l.trim_end())
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    }

    /// Renders all diagnostics, errors and warnings in source order.
    pub fn render_all(&self, diags: &[Diagnostic]) -> String {
        diags
            .iter()
            .map(|d| self.render(d))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// E031 for a number literal that no double holds (it parsed as
/// infinity), quoting it as `written` where the caller has the text.
pub fn too_large_number(span: Span, written: Option<&str>) -> Diagnostic {
    let number = written.map_or("number".to_string(), |w| format!("number {w}"));
    let msg = format!("the {number} is larger than the largest one a double holds (about 1.8e308)");
    Diagnostic::error("E031", span, msg)
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidates closest to `name`, best first (at most `max`), within a
/// distance that scales with the name's length.
pub fn suggestions<'a, I>(name: &str, candidates: I, max: usize) -> Vec<&'a str>
where
    I: IntoIterator<Item = &'a str>,
{
    let limit = (name.chars().count() / 3).max(1);
    let mut scored: Vec<(usize, &str)> = candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (edit_distance(&name.to_lowercase(), &c.to_lowercase()), c))
        .filter(|(d, _)| *d <= limit)
        .collect();
    scored.sort();
    scored.dedup_by(|a, b| a.1 == b.1);
    scored.into_iter().take(max).map(|(_, c)| c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_and_render() {
        let src = SourceFile::new("a.ocp", "states {\n  px: m;\n}\n");
        assert_eq!(src.line_col(0), (1, 1));
        assert_eq!(src.line_col(11), (2, 3));
        let d = Diagnostic::error("E001", Span::new(11, 13), "unknown name 'px'")
            .with_label("here")
            .with_help("declare it");
        let r = src.render(&d);
        assert!(r.starts_with("error[E001]: unknown name 'px'\n --> a.ocp:2:3\n"));
        assert!(r.contains("2 |   px: m;\n  |   ^^ here\n"));
        assert!(r.contains("= help: declare it"));
    }

    #[test]
    fn suggestion_by_edit_distance() {
        assert_eq!(edit_distance("dynamic", "dynamics"), 1);
        assert_eq!(suggestions("vz", ["vx", "vy", "psi"], 2), vec!["vx", "vy"]);
        assert!(suggestions("zzzz", ["vx"], 2).is_empty());
    }
}
