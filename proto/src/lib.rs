//! Specula's wire types, and nothing else: the ids of the library's things (`ids`), the versioned fitted-material document
//! (`material`), the analytic material document (`analytic`), the highlight asset and its edits (`highlight`), a material's OpenPBR approximation (`interchange`), the fit report (`report`), the service's API types (`api`), the preview scene (`scene`) and the
//! error body every HTTP error uses (`problem`). These are plain serde types so that the CLI, the server and third
//! parties agree on one JSON shape; the numerics that fill them live in `brdf`.

pub mod analytic;
pub mod api;
pub mod highlight;
pub mod ids;
pub mod interchange;
pub mod material;
pub mod problem;
pub mod report;
pub mod scene;

pub use analytic::*;
pub use api::*;
pub use highlight::*;
pub use ids::{HighlightId, JobId, MaterialId, MeasurementId};
pub use interchange::*;
pub use material::*;
pub use problem::Problem;
pub use report::*;
pub use scene::*;
