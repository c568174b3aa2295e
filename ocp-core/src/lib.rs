//! Continuous optimal control problems, their Gauss pseudospectral
//! transcription and the sparse SQP that solves it.
pub mod nlp;
pub mod problem;
pub mod seed;
pub mod transcription;

pub use problem::{OcpModel, ProblemInfo};
