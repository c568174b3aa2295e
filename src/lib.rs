//! `ocp`: an optimal-control toolkit. This facade re-exports the two crates:
//! [`core`] (problem, transcription, solver) and [`dsl`] (the `.ocp` language).
pub use ocp_core as core;
pub use ocp_dsl as dsl;

pub mod cli;
