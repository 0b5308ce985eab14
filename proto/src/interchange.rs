//! The interchange approximation of a material: the OpenPBR Surface parameters that
//! render closest to it (judged by Elog, SPEC §10), which the MaterialX, glTF and USD
//! exports carry, with what the approximation costs beside the material's own error.

use serde::{Deserialize, Serialize};

/// The OpenPBR Surface (v1.1) parameters an export sets; every other input keeps the
/// specification's default. Colours are linear Rec.709, weights in [0, 1], roughnesses
/// the specification's perceptual roughness (GGX α = roughness²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct OpenPbrSurface {
    pub base_weight: f64,
    pub base_color: [f64; 3],
    pub base_metalness: f64,
    pub specular_weight: f64,
    pub specular_color: [f64; 3],
    pub specular_roughness: f64,
    pub specular_ior: f64,
    pub coat_weight: f64,
    pub coat_roughness: f64,
    pub coat_ior: f64,
}

impl Default for OpenPbrSurface {
    /// The specification's defaults for these inputs.
    fn default() -> Self {
        OpenPbrSurface {
            base_weight: 1.0,
            base_color: [0.8; 3],
            base_metalness: 0.0,
            specular_weight: 1.0,
            specular_color: [1.0; 3],
            specular_roughness: 0.3,
            specular_ior: 1.5,
            coat_weight: 0.0,
            coat_roughness: 0.0,
            coat_ior: 1.6,
        }
    }
}

/// How the parameters were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum InterchangeMapping {
    /// The models agree: the parameters are the material's own (a Lambert material).
    Exact,
    /// The lobe's shape maps exactly (GGX α to roughness²); the rest is fitted.
    ShapeExact,
    /// Every parameter fitted by Elog.
    Fitted,
}

/// A material's OpenPBR approximation and its cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Interchange {
    /// The shading model the parameters are for: `open_pbr_surface`.
    pub model: String,
    pub surface: OpenPbrSurface,
    pub mapping: InterchangeMapping,
    /// The approximation's Elog against the material's measurement, the same error as
    /// the material's own `elog` (absent without a measurement).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elog: Option<f64>,
    /// The material's own Elog against its measurement, for comparison.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material_elog: Option<f64>,
    /// The approximation's Elog against the material itself (what Specula renders): the
    /// cost of the interchange alone.
    pub elog_to_material: f64,
    /// Direction pairs the fit was judged on.
    pub samples: usize,
    /// Wall time of the fit, milliseconds.
    pub fit_ms: f64,
}
