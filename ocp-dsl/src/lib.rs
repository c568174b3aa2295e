//! The `.ocp` modelling language.
pub mod ast;
pub mod diagnostics;
pub mod parser;
