//! The facade's one error type: what stops a solve before it starts.
//! A solve that runs and fails is not an error but a status of its
//! [`Solution`](crate::Solution).

use std::path::PathBuf;

/// Why a model could not be compiled or a solve could not be set up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The model file could not be read or has errors; the diagnostics are
    /// rendered with file, line and column.
    #[error(transparent)]
    Model(#[from] ocp_dsl::DslError),
    /// A setting out of its range, or a key that is not a setting.
    #[error(transparent)]
    Setting(#[from] ocp_core::settings::SettingError),
    /// A guess word that is none of `pso`, `linear`, `spline` or a `.json` file.
    #[error("unknown guess '{0}': use pso, linear, spline or a solution .json file")]
    UnknownGuess(String),
    /// A PSO guess for a model without a `seed pso { }` block.
    #[error("--guess pso needs a seed pso {{ }} block in the model")]
    NoSeedBlock,
    /// The seeder could not start.
    #[error(transparent)]
    Pso(#[from] ocp_core::seed::pso::PsoError),
    /// A guess file that cannot be used.
    #[error("the guess file '{}': {message}", path.display())]
    GuessFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The QP backend asked for is not compiled in.
    #[error("QP backend '{name}' is not built in (available: {available})")]
    Backend {
        /// The backend asked for.
        name: String,
        /// The ones compiled in.
        available: String,
    },
    /// A model written in Rust that is not complete.
    #[error("Rust model: {0}")]
    RustModel(String),
    /// A thread solving one of the PSO seed's candidates failed.
    #[error("a thread solving a PSO candidate failed")]
    Candidates,
    /// The transcription could not be built for this model and mesh.
    #[error(transparent)]
    Transcription(#[from] ocp_core::transcription::TranscriptionError),
}
