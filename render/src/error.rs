//! The render crate's one error type.

use thiserror::Error;

/// What can go wrong while preparing or rendering a scene, or exporting code.
#[derive(Debug, Error)]
pub enum RenderError {
    /// The scene is invalid: the message says which field and why.
    #[error("invalid scene: {0}")]
    Scene(String),
    /// A material cannot be rendered or exported.
    #[error("material: {0}")]
    Material(String),
    /// An environment map could not be read.
    #[error("environment map {path}: {reason}")]
    Environment { path: String, reason: String },
    /// No GPU adapter or device could be created.
    #[error("no GPU: {0}")]
    NoGpu(String),
    /// The GPU rejected a shader or a pipeline (a bug in generated code).
    #[error("GPU pipeline: {0}")]
    Pipeline(String),
    /// The GPU failed while rendering or reading back.
    #[error("GPU: {0}")]
    Device(String),
    /// Encoding the output image failed.
    #[error("image encoding: {0}")]
    Encode(String),
    /// Drawing a chart failed.
    #[error("chart: {0}")]
    Plot(String),
    /// The render was called off through its [`crate::Cancel`] before it finished.
    #[error("the render was cancelled")]
    Cancelled,
    #[error(transparent)]
    Brdf(#[from] brdf::BrdfError),
}

pub type Result<T, E = RenderError> = std::result::Result<T, E>;
