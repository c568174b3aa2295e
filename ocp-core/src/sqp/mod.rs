//! The sparse SQP: settings, status, Hessian handling and the driver.

pub mod curvature;
mod eqp;
mod hessian;
mod settings;
mod solver;
mod status;

pub use hessian::{bfgs_update, convexify};
pub use settings::{HessianMode, SettingsError, SqpSettings};
pub use solver::{solve, solve_from, SqpResult, ELASTIC_STREAK, RESTART_PENALTY};
pub use status::SqpStatus;
