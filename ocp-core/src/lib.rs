//! Continuous optimal control problems, their Gauss pseudospectral
//! transcription and the sparse SQP that solves it.
pub mod problem;

pub use problem::{OcpModel, ProblemInfo};
