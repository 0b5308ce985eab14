//! Specula's numerical core: measured-BRDF formats, analytic reference BRDFs, Stark's
//! (r, s) space and the Isotropic Shading Function, rational models and the
//! Differential Correction Algorithm that fits them. Pure numerics and file formats:
//! no IO runtime, no tokio. The science is in `shared/SPEC.md`; section numbers in
//! comments refer to it.

pub mod analytic;
pub mod analytic_fit;
pub mod basis;
pub mod cluster;
pub mod compare;
pub mod correction;
pub mod dca;
pub mod error;
pub mod fidelity;
pub mod fit;
pub mod geometry;
pub mod highlight;
pub mod highlight_asset;
pub mod interchange;
pub mod isf;
mod least_squares;
pub mod lp;
pub mod measured;
pub mod measurement;
pub mod merl;
pub mod model;
pub mod rng;
pub mod text;

pub use error::{BrdfError, Result};
pub use measurement::Measurement;
