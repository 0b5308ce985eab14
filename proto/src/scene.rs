//! The preview scene: what `POST /v1/previews` and `specula preview` render. A scene names
//! its geometry, camera, lights and materials; the renderer builds its shaders from exactly
//! what a scene contains. World space is right-handed with +y up; lengths are in scene
//! units, radiance in linear sRGB.

use serde::{Deserialize, Serialize};

use crate::material::IsfMaterial;

/// A complete scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Output width in pixels (1..=4096).
    #[serde(default = "default_size")]
    pub width_px: u32,
    /// Output height in pixels (1..=4096).
    #[serde(default = "default_size")]
    pub height_px: u32,
    #[serde(default)]
    pub camera: Camera,
    /// Lights; an empty list renders the default procedural sky.
    #[serde(default)]
    pub lights: Vec<Light>,
    /// What is drawn. Every object carries its own material.
    pub objects: Vec<SceneObject>,
    /// Linear RGB behind the objects when no environment light is visible.
    #[serde(default = "default_background")]
    pub background_rgb: [f32; 3],
}

fn default_size() -> u32 {
    512
}

fn default_background() -> [f32; 3] {
    [0.02, 0.02, 0.025]
}

/// A pinhole camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub position: [f32; 3],
    pub target: [f32; 3],
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    /// Vertical field of view in degrees (1..=170).
    #[serde(default = "default_fov")]
    pub fov_y_deg: f32,
    /// Exposure in stops: pixel = radiance · 2^exposure_ev before display encoding.
    #[serde(default)]
    pub exposure_ev: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

fn default_fov() -> f32 {
    30.0
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            position: [0.0, 0.9, 4.0],
            target: [0.0, 0.0, 0.0],
            up: default_up(),
            fov_y_deg: default_fov(),
            exposure_ev: 0.0,
        }
    }
}

/// One light source. Lights cast no shadows in previews.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Light {
    /// A light at infinity: irradiance `irradiance_rgb` on a surface facing it.
    Directional {
        /// Direction towards the light (normalised by the renderer).
        dir_to_light_world: [f32; 3],
        irradiance_rgb: [f32; 3],
    },
    /// An isotropic point light: irradiance I/d² on a surface facing it.
    Point {
        position_world: [f32; 3],
        intensity_rgb: [f32; 3],
    },
    /// Image-based lighting, sampled by importance (luminance × sin θ).
    Environment {
        #[serde(default)]
        map: EnvironmentMap,
        /// Scale applied to the map's radiance.
        #[serde(default = "default_intensity")]
        intensity: f32,
        /// Samples per pixel (1..=4096), half from the light and half from the
        /// material, combined by multiple importance sampling. Absent: the renderer adds
        /// passes until its noise estimate is below about 1/255 or its time budget
        /// (about a second) is spent, and reports the samples it reached.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        samples_per_pixel: Option<u32>,
        /// Whether the map is seen behind the objects.
        #[serde(default = "default_true")]
        visible: bool,
    },
}

fn default_intensity() -> f32 {
    1.0
}

fn default_true() -> bool {
    true
}

/// An equirectangular environment: +y is up, u = φ/2π with φ = atan2(z, x), v = θ/π
/// from +y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvironmentMap {
    /// The default: an analytic sky with a sun.
    Sky {
        /// Sun elevation above the horizon, degrees.
        #[serde(default = "default_sun_elevation")]
        sun_elevation_deg: f32,
        /// Sun azimuth, degrees, from +x towards +z.
        #[serde(default = "default_sun_azimuth")]
        sun_azimuth_deg: f32,
    },
    /// A Radiance `.hdr` or OpenEXR file on the machine doing the rendering. Only local
    /// renders (the CLI) may read files; the service refuses this variant.
    File { path: String },
}

fn default_sun_elevation() -> f32 {
    35.0
}

fn default_sun_azimuth() -> f32 {
    60.0
}

impl Default for EnvironmentMap {
    fn default() -> Self {
        EnvironmentMap::Sky {
            sun_elevation_deg: default_sun_elevation(),
            sun_azimuth_deg: default_sun_azimuth(),
        }
    }
}

/// One drawn object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    pub geometry: Geometry,
    pub material: MaterialRef,
    /// Translation applied after scaling.
    #[serde(default)]
    pub translate_world: [f32; 3],
    /// Uniform scale.
    #[serde(default = "default_scale")]
    pub scale: f32,
}

fn default_scale() -> f32 {
    1.0
}

/// Built-in shapes and user meshes. Built-in shapes have unit radius around the origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Geometry {
    Sphere,
    /// A square of side 2 in y = 0, facing +y.
    Plane,
    /// A shader-ball-like test shape: a sphere with a groove ring on a pedestal.
    ShaderBall,
    /// A Wavefront OBJ mesh, given inline; it is centred and scaled to unit radius.
    Obj {
        obj_text: String,
    },
}

/// Which material an object wears.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MaterialRef {
    /// A library material by id (its latest version, or `version`).
    Library {
        id: crate::ids::MaterialId,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        version: Option<u32>,
    },
    /// A fitted ISF material document given inline.
    Isf { material: Box<IsfMaterial> },
    /// An analytic reference BRDF by name and parameters, as `specula synth` takes them
    /// (e.g. `{"model": "ggx", "params": {"alpha": "0.2", "kd": "0.1"}}`).
    Analytic {
        model: String,
        #[serde(default)]
        params: std::collections::BTreeMap<String, String>,
    },
    /// The measurement a library material was fitted from (its source file), rendered by
    /// trilinear interpolation of its MERL grid (black where the grid is unmeasured,
    /// e.g. an RGL file beyond its 85° cut-off): the reference a fit is judged against.
    Measured { material_id: crate::ids::MaterialId },
    /// A library highlight asset by id (its latest version, or `version`).
    Highlight {
        id: crate::ids::HighlightId,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        version: Option<u32>,
    },
    /// A highlight asset given inline.
    InlineHighlight {
        asset: Box<crate::highlight::HighlightAsset>,
    },
}

/// A preset enum's names: `ALL`, `as_str` (the name its query parameter takes), `Display`
/// and `FromStr` (one alias too; an unknown name is refused with the names to use).
macro_rules! preset_names {
    ($ty:ident, $what:literal, alias $alias:literal => $canon:literal,
     { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            pub const ALL: [$ty; [$($name),+].len()] = [$($ty::$variant),+];

            /// The name its query parameter takes.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl std::str::FromStr for $ty {
            type Err = String;

            fn from_str(name: &str) -> Result<$ty, String> {
                let name = if name == $alias { $canon } else { name };
                $ty::ALL
                    .into_iter()
                    .find(|p| p.as_str() == name)
                    .ok_or_else(|| {
                        let names = $ty::ALL.map($ty::as_str);
                        format!(concat!($what, " {:?} is not a preset; use one of {:?}"), name, names)
                    })
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

/// The preset scenes (`?scene=`): one object, framed by its own camera.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum ScenePreset {
    #[default]
    Sphere,
    Plane,
    #[serde(alias = "shaderball")]
    ShaderBall,
}

preset_names!(ScenePreset, "scene", alias "shaderball" => "shader_ball", {
    Sphere => "sphere",
    Plane => "plane",
    ShaderBall => "shader_ball",
});

/// The preset lightings (`?light=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LightPreset {
    /// The procedural sky.
    #[default]
    #[serde(alias = "sky")]
    Env,
    /// One directional light.
    Sun,
    /// One point light.
    Point,
}

preset_names!(LightPreset, "light", alias "sky" => "env", {
    Env => "env",
    Sun => "sun",
    Point => "point",
});

/// What a render did, returned beside the image (in headers on HTTP).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RenderStats {
    /// `gpu` or `cpu`.
    pub renderer: String,
    /// The adapter's name and backend, or why the CPU path was used.
    pub device: String,
    /// Distinct pipelines the scene needed.
    pub pipelines: u32,
    /// Pipelines created for this render (0 when all came from the cache).
    pub pipelines_created: u32,
    /// Bytes of WGSL in the scene's shaders, summed over its pipelines.
    pub shader_bytes: u64,
    /// Wall time of the render, from scene to pixels, in milliseconds.
    pub render_ms: f64,
    /// Environment samples per pixel rendered (0 without an environment light).
    #[serde(default)]
    pub samples_per_pixel: u32,
    /// The estimated RMS noise of the image in 8-bit sRGB levels, from the spread of
    /// its progressive passes; absent when the sample count was given (one pass).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_srgb8: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_from_their_names_and_aliases_and_say_what_exists() {
        for p in ScenePreset::ALL {
            assert_eq!(p.as_str().parse::<ScenePreset>(), Ok(p));
        }
        for p in LightPreset::ALL {
            assert_eq!(p.as_str().parse::<LightPreset>(), Ok(p));
        }
        assert_eq!("shaderball".parse(), Ok(ScenePreset::ShaderBall));
        assert_eq!("sky".parse(), Ok(LightPreset::Env));
        let e = "cube".parse::<ScenePreset>().expect_err("no cube");
        assert!(e.contains("\"cube\"") && e.contains("shader_ball"), "{e}");
        let e = "moon".parse::<LightPreset>().expect_err("no moon");
        assert!(e.contains("\"moon\"") && e.contains("point"), "{e}");
    }
}
