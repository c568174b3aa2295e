//! The settings of a whole solve, typed: what a model's `solver { }` block
//! and the command line's `--solver key=value` set. The language resolves
//! its block into [`Settings`] and a caller lays its own keys on top with
//! [`Settings::set`], so both are checked by one schema.

use crate::sqp::{HessianMode, SqpSettings};
use crate::transcription::mesh::RefineSettings;
use crate::transcription::GpmSettings;
use serde::{Deserialize, Serialize};

/// A value as written for a key: a number, or a word or string.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum OptionValue {
    /// A number.
    Number(f64),
    /// A word or a string.
    Text(String),
}

impl OptionValue {
    /// A command-line value: a number if it parses as one, else text
    /// (quotes removed).
    pub fn parse(s: &str) -> OptionValue {
        let s = s.trim();
        match s.parse::<f64>() {
            Ok(x) => OptionValue::Number(x),
            Err(_) => OptionValue::Text(s.trim_matches('"').to_string()),
        }
    }

    fn shown(&self) -> String {
        match self {
            OptionValue::Number(v) if v.is_infinite() => {
                if *v > 0.0 {
                    "inf".into()
                } else {
                    "-inf".into()
                }
            }
            OptionValue::Number(v) => format!("{v}"),
            OptionValue::Text(t) => format!("'{t}'"),
        }
    }
}

/// The QP solver of the SQP's subproblems.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum QpBackend {
    /// `condensed` on a mesh of one interval, `ipm` on the others
    /// (default).
    #[default]
    Auto,
    /// The built-in sparse interior-point method.
    Ipm,
    /// Clarabel, a pure-Rust conic interior-point solver.
    Clarabel,
    /// OSQP (ADMM); only with the cargo feature `osqp`.
    Osqp,
    /// The built-in dual active-set method, hot-started from the previous
    /// QP's working set, with the interior-point method for the QPs it
    /// hands on (`active_set`).
    #[serde(rename = "active_set")]
    ActiveSet,
    /// The equality rows eliminated and a dense dual active-set method on
    /// the rest, for QPs small enough once condensed (`condensed`).
    Condensed,
}

impl QpBackend {
    /// The name used in `solver { qp = ...; }`.
    pub fn name(self) -> &'static str {
        match self {
            QpBackend::Auto => "auto",
            QpBackend::Ipm => "ipm",
            QpBackend::Clarabel => "clarabel",
            QpBackend::Osqp => "osqp",
            QpBackend::ActiveSet => "active_set",
            QpBackend::Condensed => "condensed",
        }
    }
}

/// How the mesh is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MeshMode {
    /// One mesh, solved once (`mesh = none` or `fixed`, default).
    #[default]
    Fixed,
    /// hp refinement until the ODE error and the dense margins meet their
    /// tolerances (`mesh = hp`).
    Hp,
}

/// Everything a solve is set up with. Each field is a `solver { }` key of
/// the language reference (section 1.16), named in its doc.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// `nodes`: LG points of the first mesh (default 40).
    pub nodes: usize,
    /// `segments`: mesh intervals of the first mesh (default unset: one
    /// interval, or intervals of about 8 points with `mesh = hp`).
    pub segments: Option<usize>,
    /// `tol`, `constr_tol`, `max_iter`, `time_limit`, `hessian`,
    /// `second_order`, `elastic_penalty`: the SQP.
    pub sqp: SqpSettings,
    /// `scaling` (`bounds` or `none`) and `control_penalty`: the transcription.
    pub gpm: GpmSettings,
    /// `qp`: the QP backend (default `auto`).
    pub qp: QpBackend,
    /// `mesh`: fixed or hp-refined (default fixed).
    pub mesh: MeshMode,
    /// `mesh_tol`, `max_mesh_iter`: the refinement, used with `mesh = hp`.
    pub refine: RefineSettings,
    /// `print_level`: 0 asks callers not to show the iteration log
    /// (default 1). The library itself never prints.
    pub print_level: u32,
    /// `output`: a file the solution is written to after the solve, as
    /// `solution.json` when the name ends in `.json`, else as CSV.
    pub output: Option<String>,
    /// `candidates`: corridors the PSO seed solves from, in place of its
    /// block's `candidates` (default unset: the block's).
    pub candidates: Option<usize>,
    /// `threads`: threads for the seeder's swarms and the candidates'
    /// solves (default unset: one per core). The answer does not depend on it.
    pub threads: Option<usize>,
    /// `hops`: rounds of mesh hops after the candidates (the best answer
    /// solved on neighbouring meshes and back, kept when it does better;
    /// default 4, 0 for none).
    pub hops: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            nodes: 40,
            segments: None,
            sqp: SqpSettings::default(),
            gpm: GpmSettings::default(),
            qp: QpBackend::default(),
            mesh: MeshMode::default(),
            refine: RefineSettings::default(),
            print_level: 1,
            output: None,
            candidates: None,
            threads: None,
            hops: 4,
        }
    }
}

/// A key that is not a setting, or a value it cannot take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SettingError {
    /// No setting has this key.
    #[error("unknown solver option '{key}'")]
    Unknown {
        /// The key as written.
        key: String,
    },
    /// The key's value is out of range or of the wrong kind.
    #[error("{message}")]
    Invalid {
        /// The key.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// What values a key takes.
#[derive(Clone, Copy, Debug)]
enum Kind {
    /// An integer at least this large.
    Int(i64),
    Positive,
    /// A finite number at least 0.
    NonNegative,
    Choice(&'static [&'static str]),
    Text,
}

/// Largest value of an integer setting.
const MAX_INT: f64 = 1e7;

/// The keys, in the order the language reference lists them.
const SCHEMA: &[(&str, Kind)] = &[
    ("nodes", Kind::Int(2)),
    ("segments", Kind::Int(1)),
    ("tol", Kind::Positive),
    ("constr_tol", Kind::Positive),
    ("max_iter", Kind::Int(1)),
    ("hessian", Kind::Choice(&["exact", "bfgs"])),
    ("merit", Kind::Choice(&["l1"])),
    ("scaling", Kind::Choice(&["bounds", "none"])),
    ("print_level", Kind::Int(0)),
    ("output", Kind::Text),
    (
        "qp",
        Kind::Choice(&["auto", "ipm", "clarabel", "osqp", "active_set", "condensed"]),
    ),
    ("time_limit", Kind::Positive),
    ("mesh", Kind::Choice(&["none", "fixed", "hp"])),
    ("mesh_tol", Kind::Positive),
    ("max_mesh_iter", Kind::Int(0)),
    ("switches", Kind::Choice(&["on", "off"])),
    ("singular", Kind::Choice(&["on", "off"])),
    ("second_order", Kind::Choice(&["check", "none"])),
    ("control_penalty", Kind::NonNegative),
    ("elastic_penalty", Kind::Positive),
    ("candidates", Kind::Int(1)),
    ("threads", Kind::Int(1)),
    ("hops", Kind::Int(0)),
];

impl Settings {
    /// The keys [`set`](Self::set) takes.
    pub fn keys() -> impl Iterator<Item = &'static str> {
        SCHEMA.iter().map(|(k, _)| *k)
    }

    /// Sets one key from its written value, checked against the key's type
    /// and range; the settings are unchanged on an error.
    pub fn set(&mut self, key: &str, value: &OptionValue) -> Result<(), SettingError> {
        let (_, kind) = SCHEMA
            .iter()
            .find(|(k, _)| *k == key)
            .ok_or_else(|| SettingError::Unknown { key: key.into() })?;
        let invalid = |message: String| SettingError::Invalid {
            key: key.into(),
            message,
        };
        let shown = value.shown();
        let (num, text) = match value {
            OptionValue::Number(v) => (Some(*v), None),
            OptionValue::Text(t) => (None, Some(t.as_str())),
        };
        match *kind {
            Kind::Int(min) => match num {
                Some(v) if v.fract() == 0.0 && v >= min as f64 && v <= MAX_INT => {}
                _ => {
                    return Err(invalid(format!(
                        "'{key}' must be an integer from {min} to {MAX_INT}, found {shown}"
                    )))
                }
            },
            Kind::Positive => match num {
                Some(v) if v > 0.0 && v.is_finite() => {}
                _ => {
                    return Err(invalid(format!(
                        "'{key}' must be a positive number, found {shown}"
                    )))
                }
            },
            Kind::NonNegative => match num {
                Some(v) if v >= 0.0 && v.is_finite() => {}
                _ => {
                    return Err(invalid(format!(
                        "'{key}' must be a number at least 0, found {shown}"
                    )))
                }
            },
            Kind::Choice(c) => match text {
                Some(t) if c.contains(&t) => {}
                _ => {
                    return Err(invalid(format!(
                        "'{key}' must be one of {}, found {shown}",
                        c.join(", ")
                    )))
                }
            },
            Kind::Text => {
                if text.is_none() {
                    return Err(invalid(format!("'{key}' must be a string, found {shown}")));
                }
            }
        }
        let n = num.unwrap_or(0.0);
        let t = text.unwrap_or("");
        match key {
            "nodes" => self.nodes = n as usize,
            "segments" => self.segments = Some(n as usize),
            "tol" => self.sqp.tol = n,
            "constr_tol" => self.sqp.constr_tol = n,
            "max_iter" => self.sqp.max_iter = n as usize,
            "time_limit" => self.sqp.time_limit = n,
            "hessian" => {
                self.sqp.hessian = if t == "bfgs" {
                    HessianMode::Bfgs
                } else {
                    HessianMode::Exact
                }
            }
            // the l1 merit is the only one
            "merit" => {}
            "scaling" => self.gpm.scaling = t != "none",
            "control_penalty" => self.gpm.control_penalty = n,
            "elastic_penalty" => self.sqp.elastic_penalty = n,
            "second_order" => self.sqp.second_order = t != "none",
            "qp" => {
                self.qp = match t {
                    "clarabel" => QpBackend::Clarabel,
                    "osqp" => QpBackend::Osqp,
                    "active_set" => QpBackend::ActiveSet,
                    "condensed" => QpBackend::Condensed,
                    "ipm" => QpBackend::Ipm,
                    _ => QpBackend::Auto,
                }
            }
            "print_level" => self.print_level = n as u32,
            "mesh" => {
                self.mesh = if t == "hp" {
                    MeshMode::Hp
                } else {
                    MeshMode::Fixed
                }
            }
            "mesh_tol" => self.refine.tol = n,
            "max_mesh_iter" => self.refine.max_iter = n as usize,
            "switches" => self.refine.switches = t != "off",
            "singular" => self.refine.singular = t != "off",
            "output" => self.output = Some(t.to_string()),
            "candidates" => self.candidates = Some(n as usize),
            "threads" => self.threads = Some(n as usize),
            "hops" => self.hops = n as usize,
            _ => unreachable!("every key of SCHEMA is set above"),
        }
        Ok(())
    }

    /// Checks the settings as a whole (for settings built in Rust rather
    /// than through [`set`](Self::set)).
    pub fn validate(&self) -> Result<(), SettingError> {
        let invalid = |key: &str, message: String| SettingError::Invalid {
            key: key.into(),
            message,
        };
        if self.nodes < 2 {
            return Err(invalid("nodes", "'nodes' must be at least 2".into()));
        }
        if self.candidates == Some(0) {
            return Err(invalid(
                "candidates",
                "'candidates' must be at least 1".into(),
            ));
        }
        if self.threads == Some(0) {
            return Err(invalid("threads", "'threads' must be at least 1".into()));
        }
        if self.segments == Some(0) {
            return Err(invalid("segments", "'segments' must be at least 1".into()));
        }
        self.sqp
            .validate()
            .map_err(|e| invalid(e.name, e.to_string()))?;
        if !(self.gpm.control_penalty >= 0.0 && self.gpm.control_penalty.is_finite()) {
            return Err(invalid(
                "control_penalty",
                format!(
                    "'control_penalty' must be a number at least 0, found {}",
                    self.gpm.control_penalty
                ),
            ));
        }
        if !(self.refine.tol > 0.0 && self.refine.tol.is_finite()) {
            return Err(invalid(
                "mesh_tol",
                format!(
                    "'mesh_tol' must be a positive number, found {}",
                    self.refine.tol
                ),
            ));
        }
        Ok(())
    }

    /// The first mesh's intervals: `segments`, else one, or with `mesh =
    /// hp` intervals of about 8 points (a single high-degree interval would
    /// make the refinement's first solve dense and slow).
    pub fn first_mesh_intervals(&self) -> usize {
        match (self.segments, self.mesh) {
            (Some(k), _) => k.max(1),
            (None, MeshMode::Fixed) => 1,
            (None, MeshMode::Hp) => self.nodes.div_ceil(8).max(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_sets_its_field_and_bad_values_change_nothing() {
        let mut s = Settings::default();
        s.set("nodes", &OptionValue::Number(60.0)).unwrap();
        s.set("mesh", &OptionValue::Text("hp".into())).unwrap();
        s.set("qp", &OptionValue::Text("clarabel".into())).unwrap();
        s.set("tol", &OptionValue::Number(1e-8)).unwrap();
        assert_eq!(s.nodes, 60);
        assert_eq!(s.mesh, MeshMode::Hp);
        assert_eq!(s.qp, QpBackend::Clarabel);
        assert_eq!(s.sqp.tol, 1e-8);
        assert_eq!(s.first_mesh_intervals(), 8);
        // `fixed` is `none` by another name
        let mut f = s.clone();
        f.set("mesh", &OptionValue::Text("fixed".into())).unwrap();
        assert_eq!(f.mesh, MeshMode::Fixed);
        let before = s.clone();
        assert!(matches!(
            s.set("nodes", &OptionValue::Number(2.5)),
            Err(SettingError::Invalid { .. })
        ));
        assert!(matches!(
            s.set("max_iters", &OptionValue::Number(5.0)),
            Err(SettingError::Unknown { .. })
        ));
        assert!(s.set("tol", &OptionValue::Number(f64::NAN)).is_err());
        assert_eq!(s, before);
        // every key of the schema is one `set` takes
        for k in Settings::keys() {
            let r = Settings::default().set(k, &OptionValue::Number(1.0));
            assert!(!matches!(r, Err(SettingError::Unknown { .. })), "{k}");
        }
    }

    #[test]
    fn settings_round_trip_through_json() {
        let mut s = Settings::default();
        s.set("mesh", &OptionValue::Text("hp".into())).unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: Settings = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        // missing fields take their defaults
        let partial: Settings = serde_json::from_str(r#"{"nodes": 12}"#).unwrap();
        assert_eq!(partial.nodes, 12);
        assert_eq!(partial.sqp, SqpSettings::default());
    }
}
