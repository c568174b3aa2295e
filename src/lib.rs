//! `ocp`: optimal control from plain text. Write a problem in a `.ocp`
//! file (or in Rust with [`ModelBuilder`]), and [`Solver`] transcribes it
//! with the Gauss pseudospectral method and solves it with a sparse SQP,
//! then checks the answer between the nodes.
//!
//! ```no_run
//! let model = ocp::compile_file("models/auv.ocp")?;
//! let solution = ocp::Solver::for_model(&model).solve(&model, &ocp::Guess::Auto)?;
//! println!("{} tf = {:?}", solution.status(), solution.static_value("tf"));
//! # Ok::<(), ocp::Error>(())
//! ```
//!
//! The two crates underneath are re-exported: [`core`] (problem,
//! transcription, SQP, verification) and [`dsl`] (the language).
#![warn(missing_docs)]

pub use ocp_core as core;
pub use ocp_dsl as dsl;

mod candidates;
mod error;
mod guess;
mod hops;
pub mod report;
pub mod rust_model;
mod solver;

pub use candidates::{Candidate, INFEASIBLE_AGREE};
pub use error::Error;
pub use guess::{Guess, PsoReport};
pub use hops::Hop;
pub use ocp_core::observe::{Event, Observer, Silent};
pub use ocp_core::settings::{MeshMode, OptionValue, QpBackend, Settings};
pub use ocp_core::sqp::SqpStatus;
pub use ocp_core::OcpModel;
pub use rust_model::{ModelBuilder, RustModel};
pub use solver::{Solution, Solver};

/// A model compiled from the language.
pub type Model = ocp_dsl::CompiledModel;

/// Compiles a `.ocp` file; its warnings are dropped (see
/// [`dsl::compile_file`] to keep them, or to override parameters).
pub fn compile_file(path: impl AsRef<std::path::Path>) -> Result<Model, Error> {
    Ok(ocp_dsl::compile_file(path.as_ref(), &[])?.model)
}

/// Compiles a model from its text; `name` is shown in diagnostics.
pub fn compile_str(name: &str, text: &str) -> Result<Model, Error> {
    Ok(ocp_dsl::compile_str(name, text, &[])?.model)
}
