//! The error body of every HTTP error: RFC 9457 `application/problem+json`.

use serde::{Deserialize, Serialize};

/// The media type of a [`Problem`] body.
pub const PROBLEM_CONTENT_TYPE: &str = "application/problem+json";

/// An RFC 9457 problem-details body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Problem {
    /// A URI reference naming the kind of problem, e.g. `/problems/invalid-measurement`.
    #[serde(rename = "type")]
    pub kind: String,
    /// A short summary of the kind of problem.
    pub title: String,
    /// A stable machine-readable code, e.g. `measurement.bad_dims`, `queue.full`.
    pub code: String,
    /// The HTTP status code.
    pub status: u16,
    /// What exactly is wrong, and where.
    pub detail: String,
    /// Where in the input the problem is (a field, a byte offset, a line), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<String>,
}

/// The `code`s of the problems that mean "your token": missing, unknown, or not allowed
/// to do this. The server writes them and clients tell them apart by them.
pub const AUTH_MISSING: &str = "auth.missing";
pub const AUTH_INVALID: &str = "auth.invalid";
pub const AUTH_FORBIDDEN: &str = "auth.forbidden";

impl Problem {
    /// Whether the server refused the caller's token, rather than the request.
    pub fn is_auth(&self) -> bool {
        [AUTH_MISSING, AUTH_INVALID, AUTH_FORBIDDEN].contains(&self.code.as_str())
    }
}
