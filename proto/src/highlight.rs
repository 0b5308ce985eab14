//! The highlight asset (`specula-highlight`, version 1): a sketched highlight (SPEC §9)
//! as one JSON file, its texture layers as PNG images inside it (base64), and the edit
//! operations that change it (`PATCH /v1/highlights/{id}` takes a list, each list one new
//! version, so edits replay and undo). `docs/highlight-format.md` is the contract.

use serde::{Deserialize, Serialize};

/// The `format` field of every highlight asset.
pub const HIGHLIGHT_FORMAT: &str = "specula-highlight";
/// The current version of the highlight asset.
pub const HIGHLIGHT_VERSION: u32 = 1;

/// A highlight: a lighting configuration per key light direction, and a diffuse term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HighlightAsset {
    /// Always [`HIGHLIGHT_FORMAT`].
    pub format: String,
    /// Always [`HIGHLIGHT_VERSION`].
    pub version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// kd, linear RGB: ρ_d = kd/π.
    pub diffuse: [f64; 3],
    /// ρ_s = specular_scale × colour × intensity, sr⁻¹.
    pub specular_scale: f64,
    /// Exactly three, for the keys `n`, `t` and `b` in that order.
    pub keys: Vec<HighlightKey>,
}

/// One key's configuration: the light direction it belongs to, the shape, the layers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HighlightKey {
    /// `n` (the normal), `t` (the tangent) or `b` (the bitangent).
    pub key: String,
    /// The closed polar spline R(θ): 3 to 256 control points.
    pub curve: Vec<CurvePoint>,
    pub layers: HighlightLayers,
}

/// A control point of the polar spline; tangents are dR/dθ on each side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CurvePoint {
    pub theta_rad: f64,
    pub radius: f64,
    pub tangent_left: f64,
    pub tangent_right: f64,
}

/// How a key's layers are read on the sketching plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LayerParametrization {
    /// Horizontal θ/2π (wrapping), vertical d = ρ/R(θ).
    Polar,
    /// d(cos θ, sin θ) from [−1, 1]² onto [0, 1]², top row at v = 0.
    Cartesian,
}

/// The two multiplicative layers of a key, `size` × `size` texels each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HighlightLayers {
    pub parametrization: LayerParametrization,
    pub size: u32,
    /// An 8-bit RGB PNG, base64 (standard alphabet, padded): the colour layer, linear.
    pub colour_png: String,
    /// An 8-bit grey PNG, base64: the intensity layer.
    pub intensity_png: String,
}

/// Which layer an edit paints into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LayerName {
    Colour,
    Intensity,
}

/// A colour stop of a gradient.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GradientStop {
    /// Position in [0, 1].
    pub at: f64,
    /// Linear RGB in [0, 1].
    pub rgb: [f32; 3],
}

/// A predefined shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ShapePreset {
    Circle { radius: f64 },
    Ellipse { a: f64, b: f64 },
    Petals { petals: u32, r_min: f64, r_max: f64 },
    Star { spikes: u32, inner: f64, outer: f64 },
    Rectangle { width: f64, height: f64 },
}

/// One edit of a highlight asset. `key` absent means every key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum HighlightEdit {
    /// R → factor·R (glossiness: < 1 is sharper).
    Scale {
        factor: f64,
        #[serde(default)]
        key: Option<String>,
    },
    /// Replace the shape with a preset of `points` control points.
    SetShape {
        shape: ShapePreset,
        points: u32,
        #[serde(default)]
        key: Option<String>,
    },
    /// Least-squares fit of a stroke (points on the plane) to the whole curve, or to the
    /// arc `[from_rad, to_rad]` (counter-clockwise) only: replace arc.
    FitStroke {
        key: String,
        points: Vec<[f64; 2]>,
        #[serde(default)]
        arc_rad: Option<[f64; 2]>,
    },
    /// A vector gradient: `polar` (centre to curve) or `linear` (along `angle_deg`).
    Gradient {
        kind: GradientKind,
        stops: Vec<GradientStop>,
        #[serde(default)]
        angle_deg: f64,
        #[serde(default = "colour_layer")]
        layer: LayerName,
        #[serde(default)]
        key: Option<String>,
    },
    /// A brush stroke painted into a layer (plane units: the curve is at distance 1).
    Brush {
        points: Vec<[f64; 2]>,
        radius: f64,
        rgb: [f32; 3],
        #[serde(default = "half")]
        hardness: f64,
        #[serde(default = "colour_layer")]
        layer: LayerName,
        #[serde(default)]
        key: Option<String>,
    },
    /// A Gaussian (`size` = σ in texels) or box (`size` = radius in texels) filter of
    /// the intensity layer.
    Filter {
        filter: FilterKind,
        size: f64,
        #[serde(default)]
        key: Option<String>,
    },
    /// A PNG (base64) imported as a layer, resampled to the layer's size.
    ImportLayer {
        png: String,
        #[serde(default = "colour_layer")]
        layer: LayerName,
        #[serde(default)]
        key: Option<String>,
    },
    /// How the key's layers are read.
    SetParametrization {
        parametrization: LayerParametrization,
        #[serde(default)]
        key: Option<String>,
    },
    /// kd of the diffuse term.
    SetDiffuse { rgb: [f64; 3] },
    /// The highlight's peak BRDF value, sr⁻¹.
    SetSpecularScale { value: f64 },
}

fn colour_layer() -> LayerName {
    LayerName::Colour
}

fn half() -> f64 {
    0.5
}

/// Gradient kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum GradientKind {
    Polar,
    Linear,
}

/// Filter kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
    Gaussian,
    Box,
}

/// A library highlight at one version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HighlightRecord {
    pub id: crate::ids::HighlightId,
    pub version: u32,
    pub latest_version: u32,
    pub name: String,
    pub tags: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<String>,
    #[serde(default)]
    pub shared: bool,
    /// Archived: left out of the highlight list (`?archived=true` lists it), still read
    /// and rendered by id.
    #[serde(default)]
    pub archived: bool,
    pub created_ms: i64,
    /// The version the edits apply to: the previous one, or the one a revert went back
    /// to (0 for version 1).
    #[serde(default)]
    pub base_version: u32,
    /// The edits that made this version from `base_version` (empty for version 1).
    #[serde(default)]
    pub edits: Vec<HighlightEdit>,
    pub asset: HighlightAsset,
    /// What this version was saved for, as its author wrote it ("" when none was given).
    #[serde(default)]
    pub note: String,
}

/// A highlight listing entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HighlightSummary {
    pub id: crate::ids::HighlightId,
    pub latest_version: u32,
    pub name: String,
    pub tags: Vec<String>,
    /// Bytes of the asset's JSON.
    pub bytes: u64,
    #[serde(default)]
    pub shared: bool,
    /// Listed only with `?archived=true`.
    #[serde(default)]
    pub archived: bool,
    pub created_ms: i64,
}

/// `POST /v1/highlights`: from a preset, or from an asset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct NewHighlight {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub tags: Option<Vec<String>>,
    /// A preset: `circle`, `ellipse`, `petals` (four-leaf clover), `star`, `rectangle`,
    /// or a thesis scenario: `clover` (Fig. 2.6), `dispersion` (Fig. 2.8), `smiley`
    /// (Fig. 2.9).
    #[serde(default)]
    pub preset: Option<String>,
    /// Control points of a preset shape [default: 40].
    #[serde(default)]
    pub points: Option<u32>,
    /// An asset document instead of a preset.
    #[serde(default)]
    pub asset: Option<HighlightAsset>,
}

/// `PATCH /v1/highlights/{id}`: edits applied in order, giving one new version.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct HighlightPatch {
    #[serde(default)]
    pub edits: Vec<HighlightEdit>,
    /// Undo: the new version's asset is that of this earlier version (edits replay from
    /// there).
    #[serde(default)]
    pub revert_to: Option<u32>,
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub tags: Option<Vec<String>>,
    /// Share with every team (owner only).
    #[serde(default)]
    pub shared: Option<bool>,
    /// Archive (true) or restore (false), owner only: an archived highlight leaves the
    /// list but stays readable by id. Recorded as a version, like every change.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub archived: Option<bool>,
    /// A note on the new version: what the change is for.
    #[serde(default)]
    pub note: Option<String>,
}
