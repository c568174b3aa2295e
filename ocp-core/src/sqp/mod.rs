//! The sparse SQP: settings, status, Hessian handling and the driver.

pub mod curvature;
mod elastic;
mod eqp;
mod filter;
mod hessian;
mod kkt;
mod line_search;
mod local;
mod log;
mod result;
mod saddle;
mod settings;
mod solver;
mod status;
mod workspace;

pub use elastic::{ELASTIC_STREAK, RESTART_PENALTY};
pub use hessian::{bfgs_update, convexify};
pub use result::SqpResult;
pub use settings::{HessianMode, SettingsError, SqpSettings};
pub use solver::{solve, solve_from, Start};
pub use status::SqpStatus;
