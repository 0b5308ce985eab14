//! The one error type of the `brdf` crate. Every variant says what is wrong and where,
//! because these messages reach users verbatim (CLI, HTTP problem bodies).

use thiserror::Error;

/// Errors from reading, validating and fitting measured BRDFs.
#[derive(Debug, Error)]
pub enum BrdfError {
    #[error("I/O error while {context}: {source}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },
    #[error("MERL header: expected dims (90, 90, 180), found ({0}, {1}, {2})")]
    MerlDims(i32, i32, i32),
    #[error(
        "MERL file truncated: expected {expected_bytes} bytes, found only {found_bytes} (stopped in the {channel} block)"
    )]
    MerlTruncated {
        expected_bytes: u64,
        found_bytes: u64,
        channel: &'static str,
    },
    #[error("MERL file has trailing bytes: expected exactly {expected_bytes} bytes, found more")]
    MerlTrailing { expected_bytes: u64 },
    #[error(
        "non-finite value {value} in the {channel} block at sample {index} (theta_h index {i}, theta_d index {j}, phi_d index {k}), byte offset {offset}"
    )]
    MerlNonFinite {
        value: f64,
        channel: &'static str,
        index: usize,
        i: usize,
        j: usize,
        k: usize,
        offset: u64,
    },
    #[error(
        "value {value:e} sr^-1 in the {channel} channel at {at} is beyond {limit:e} sr^-1, the largest BRDF value accepted (the fit's arithmetic and the f32 shaders would overflow)"
    )]
    ValueOutOfRange {
        value: f64,
        limit: f64,
        channel: &'static str,
        at: String,
    },
    #[error("text samples, line {line}: {message}")]
    TextSyntax { line: usize, message: String },
    #[error(
        "measurement holds no valid sample in channel {channel}: every value is negative (unmeasured)"
    )]
    AllInvalid { channel: &'static str },
    #[error("measurement is empty: {0}")]
    Empty(String),
    #[error("{format} file, {at}: {message}")]
    Malformed {
        format: &'static str,
        at: String,
        message: String,
    },
    #[error("{format} file not supported: {message}")]
    Unsupported {
        format: &'static str,
        message: String,
    },
    #[error("unrecognised measurement format: {0}")]
    UnknownFormat(String),
    #[error("invalid parameter {name}: {message}")]
    InvalidParameter { name: String, message: String },
    #[error("invalid material document: {0}")]
    InvalidMaterial(String),
    #[error("linear program failed: {0}")]
    Lp(String),
    #[error("fit failed for channel {channel}: {message}")]
    FitFailed {
        channel: &'static str,
        message: String,
    },
    /// A candidate's solution that failed validation (a pole, a negative numerator,
    /// a non-finite coefficient); the fit goes on with the other candidates.
    #[error("{0}")]
    Rejected(String),
}

/// `Result` with [`BrdfError`].
pub type Result<T, E = BrdfError> = std::result::Result<T, E>;

impl BrdfError {
    pub(crate) fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        BrdfError::Io {
            context: context.into(),
            source,
        }
    }

    pub fn param(name: impl Into<String>, message: impl Into<String>) -> Self {
        BrdfError::InvalidParameter {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// Channel names in RGB order, for messages.
pub(crate) const CHANNEL_NAMES: [&str; 3] = ["red", "green", "blue"];
