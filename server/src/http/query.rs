//! Typed query strings. Each handler's query parameters are one struct that refuses
//! unknown keys (`deny_unknown_fields`, so a typo such as `colour=` is a 400 that names
//! it, not a silently ignored key). Values arrive as strings and are checked by the
//! handler's own parser against this server's limits (`size_of`, `spp_of`,
//! `version_of`), so that an error names the key, the value and what was expected.
//! [`Checked`] is the extractor: its rejection is an [`AppError`], a problem+json 400
//! like every other error.

use axum::extract::{FromRequestParts, Query};
use axum::http::request::Parts;
use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::error::AppError;

/// A query string deserialised into `T`; a malformed or unknown key is a 400.
#[derive(Debug, Clone, Copy, Default)]
pub struct Checked<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Checked<T> {
    type Rejection = AppError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, AppError> {
        Query::<T>::try_from_uri(&parts.uri)
            .map(|Query(q)| Checked(q))
            .map_err(|e| AppError::BadRequest(e.body_text()))
    }
}

/// A preset preview: `scene`, `light`, `size`, `spp` and `version`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetQuery {
    pub scene: Option<String>,
    pub light: Option<String>,
    pub size: Option<String>,
    pub spp: Option<String>,
    pub version: Option<String>,
}

/// A versioned read: `version` (default: the latest).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VersionQuery {
    pub version: Option<String>,
}

/// Exported shader code: `lang` and `version`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CodeQuery {
    pub lang: Option<String>,
    pub version: Option<String>,
}

/// An export's `version` and `measured`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    pub version: Option<String>,
    pub measured: Option<bool>,
}

/// A MaterialX, glTF or USD export's `version` and (MaterialX only) `shader`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportFileQuery {
    pub version: Option<String>,
    pub shader: Option<String>,
}

/// A comparison's settings: `budgets`, `models` and `lobes`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparisonQuery {
    pub budgets: Option<String>,
    pub models: Option<String>,
    pub lobes: Option<String>,
}

/// A comparison rendered side by side: its settings and the panel `size`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparisonRenderQuery {
    pub budgets: Option<String>,
    pub models: Option<String>,
    pub lobes: Option<String>,
    pub size: Option<String>,
}

impl ComparisonRenderQuery {
    /// The comparison's own settings (the table is shared with the JSON, CSV and chart).
    pub fn settings(&self) -> ComparisonQuery {
        ComparisonQuery {
            budgets: self.budgets.clone(),
            models: self.models.clone(),
            lobes: self.lobes.clone(),
        }
    }
}

/// The library's list: `tag`, `q` (text), `form`, `sort` and `archived`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialListQuery {
    pub tag: Option<String>,
    pub q: Option<String>,
    pub form: Option<String>,
    pub sort: Option<String>,
    /// `true`: the archived materials instead of the library.
    pub archived: Option<bool>,
    /// `true`: only the materials that must be refitted (`stale_import`).
    pub stale: Option<bool>,
}

/// The highlight list: `archived`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HighlightListQuery {
    /// `true`: the archived highlights instead of the others.
    pub archived: Option<bool>,
}

/// An upload's display `name`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UploadQuery {
    pub name: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::Request;

    async fn parse<T: DeserializeOwned>(uri: &str) -> Result<T, AppError> {
        let (mut parts, ()) = Request::builder().uri(uri).body(()).unwrap().into_parts();
        Checked::<T>::from_request_parts(&mut parts, &())
            .await
            .map(|Checked(q)| q)
    }

    #[tokio::test]
    async fn known_keys_parse_and_absent_ones_are_none() {
        let q: PresetQuery = parse("/x?scene=plane&size=64").await.unwrap();
        assert_eq!(q.scene.as_deref(), Some("plane"));
        assert_eq!(q.size.as_deref(), Some("64"));
        assert!(q.light.is_none() && q.spp.is_none() && q.version.is_none());
        let q: VersionQuery = parse("/x").await.unwrap();
        assert!(q.version.is_none());
    }

    #[tokio::test]
    async fn an_unknown_key_is_a_400_that_names_it_and_the_known_ones() {
        let err = parse::<PresetQuery>("/x?colour=red").await.unwrap_err();
        let AppError::BadRequest(text) = err else {
            panic!("{err:?}");
        };
        assert!(text.contains("colour"), "{text}");
        assert!(text.contains("scene") && text.contains("version"), "{text}");
    }

    #[tokio::test]
    async fn a_repeated_key_is_refused() {
        let err = parse::<VersionQuery>("/x?version=1&version=2")
            .await
            .unwrap_err();
        assert!(
            matches!(err, AppError::BadRequest(ref t) if t.contains("version")),
            "{err:?}"
        );
    }
}
