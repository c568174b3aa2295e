//! Legendre-Gauss nodes and weights, the Gauss pseudospectral method
//! (differentiation matrix, quadrature), variable and constraint layout,
//! sparsity patterns, interpolation and the mesh.

pub mod gpm;
pub mod interpolation;
pub mod layout;
pub mod legendre;
pub mod mesh;
pub mod switches;

pub use gpm::{Costates, Gpm, GpmSettings, TranscriptionError};
pub use interpolation::Trajectory;
pub use mesh::{Mesh, MeshInterval};
pub use switches::{Switch, SwitchKind};
