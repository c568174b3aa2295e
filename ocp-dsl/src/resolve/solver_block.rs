//! The `solver { }` block, resolved into the core's typed settings, and the
//! file-level `allow` of warning codes.

use super::*;

/// The warning codes of the catalogue (section 3.3), which `allow` takes.
pub const WARNING_CODES: &[&str] = &[
    "W041", "W045", "W046", "W051", "W080", "W081", "W082", "W083", "W091",
];

/// Drops the warnings whose codes the file's `allow` items name; a name
/// that is not a warning code is an error where it is written.
pub(super) fn apply_allows(file: &ast::File, diags: &mut Vec<Diagnostic>) {
    let mut allowed = HashSet::new();
    for (item, _) in &file.items {
        let Item::Allow(codes) = item else { continue };
        for c in codes {
            if WARNING_CODES.contains(&c.name.as_str()) {
                allowed.insert(c.name.clone());
            } else {
                let what = if c.name.starts_with('E') || c.name.starts_with('P') {
                    "an error code: errors cannot be allowed"
                } else {
                    "not a warning code"
                };
                diags.push(Diagnostic::error(
                    "E099",
                    c.span,
                    format!("'{}' is {what}", c.name),
                ));
                diags
                    .last_mut()
                    .unwrap()
                    .helps
                    .push(format!("allow takes {}", WARNING_CODES.join(", ")));
            }
        }
    }
    diags.retain(|d| d.is_error() || !allowed.contains(d.code));
}

impl<'a> Resolver<'a> {
    /// The `solver { }` block as typed settings: each key is set in turn on
    /// the defaults (a later key wins), and a key or value the settings
    /// refuse is reported where it is written. Dotted keys are reserved for
    /// back-end namespaces and ignored.
    pub(super) fn solver_settings(&mut self, file: &'a ast::File) -> Settings {
        let mut out = Settings::default();
        for (item, _) in &file.items {
            let Item::Solver(entries) = item else {
                continue;
            };
            for e in entries {
                let key = e.key.name.as_str();
                let value = match &e.value {
                    OptValue::Str(s) => OptionValue::Text(s.clone()),
                    OptValue::Expr(Expr {
                        kind: ExprKind::Name(n),
                        ..
                    }) if !self.globals.contains_key(&n.name)
                        && builtins::lookup(&n.name).is_none() =>
                    {
                        OptionValue::Text(n.name.clone())
                    }
                    OptValue::Expr(x) => {
                        match self.lower_const(x, &format!("solver option '{key}'")) {
                            Some((v, _)) => OptionValue::Number(v),
                            None => continue,
                        }
                    }
                };
                if key.contains('.') {
                    continue;
                }
                match out.set(key, &value) {
                    Ok(()) => {}
                    Err(SettingError::Unknown { .. }) => {
                        let names: Vec<&str> = Settings::keys().collect();
                        let mut msg = format!("unknown solver option '{key}'");
                        if let Some(s) = suggestions(key, names.iter().copied(), 1).first() {
                            msg.push_str(&format!("; did you mean '{s}'?"));
                        }
                        self.err("E095", e.key.span, msg)
                            .helps
                            .push(format!("options are: {}", names.join(", ")));
                    }
                    Err(err) => {
                        self.err("E096", e.value_span, err.to_string());
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use ocp_core::settings::{MeshMode, QpBackend};

    const BASE: &str = "time t in [0, 1];\nstates { x; }\ncontrols { u; }\ndynamics { der(x) = u; }\nminimize integral(u^2);\n";

    #[test]
    fn a_solver_block_resolves_to_typed_settings_and_a_later_key_wins() {
        let text = format!(
            "{BASE}solver {{ nodes = 12; mesh = hp; qp = clarabel; nodes = 14; ipopt.tol = 1; }}\n"
        );
        let c = crate::compile_str("solver.ocp", &text, &[]).unwrap();
        let s = &ocp_core::OcpModel::info(&c.model).solver;
        assert_eq!(s.nodes, 14);
        assert_eq!(s.mesh, MeshMode::Hp);
        assert_eq!(s.qp, QpBackend::Clarabel);
    }

    #[test]
    fn a_bad_solver_key_or_value_is_reported_where_it_is_written() {
        let text = format!("{BASE}solver {{ max_iters = 5; tol = -1; }}\n");
        let e = crate::compile_str("solver.ocp", &text, &[]).unwrap_err();
        let d = e.diagnostics();
        let at = |code: &str| {
            d.iter()
                .find(|x| x.code == code)
                .map(|x| x.primary.span.start)
        };
        // both on line 6: the key for E095, the value for E096
        let line6 = BASE.len();
        assert!(at("E095").is_some_and(|p| p >= line6), "{e}");
        assert!(at("E096").is_some_and(|p| p > at("E095").unwrap()), "{e}");
        assert!(e.to_string().contains("did you mean 'max_iter'"), "{e}");
    }
}
