//! From a `proto::Scene` to what both renderers draw: validated camera, world-space
//! meshes, resolved materials, light lists and the environment's sample pool. Scenes
//! are checked field by field; an error names the field.

use std::sync::Arc;

use proto::{
    Camera, EnvironmentMap, Geometry, Light, LightPreset, MaterialRef, Scene, SceneObject,
    ScenePreset,
};

use crate::env::{EnvMap, EnvSample, EnvSampler, pool_size};
use crate::error::{RenderError, Result};
use crate::geometry::{self, Mesh};
use crate::material::RenderMaterial;
use crate::math::{CameraFrame, V3, length, normalize};
use crate::sampling::BsdfSampler;

/// Largest image side.
pub const MAX_SIDE_PX: u32 = 4096;
/// Most objects and most lights in one scene.
pub const MAX_OBJECTS: usize = 64;
pub const MAX_LIGHTS: usize = 64;

/// An object ready to draw: its world-space mesh and an index into `materials`.
#[derive(Debug, Clone)]
pub struct PreparedObject {
    pub mesh: Arc<Mesh>,
    pub material: usize,
}

/// The environment light of a scene.
#[derive(Debug, Clone)]
pub struct PreparedEnv {
    pub map: Arc<EnvMap>,
    /// The light-sample pool, drawn once per scene.
    pub samples: Vec<EnvSample>,
    /// p(u, v) per texel (`EnvSampler::texel_density`), for the pdf of BSDF samples.
    pub texel_density: Vec<f32>,
    /// The light's intensity, which BSDF samples multiply the map by.
    pub intensity: f32,
    /// Light samples per pixel, from the pool.
    pub light_samples_per_pixel: u32,
    /// BSDF samples per pixel; 0 renders by light sampling alone.
    pub bsdf_samples_per_pixel: u32,
    /// One sampling table per entry of `PreparedScene::materials`.
    pub bsdf_samplers: Vec<BsdfSampler>,
    /// Where this pass's light and BSDF sample indices start: progressive passes
    /// continue the sequences instead of repeating them.
    pub light_sample_offset: u32,
    pub bsdf_sample_offset: u32,
    /// The share of samples drawn from the materials (`BsdfSampler::bsdf_fraction`, the
    /// largest over the scene's materials); the rest come from the light.
    pub bsdf_fraction: f32,
    /// Set when the scene gave no sample count: render in passes until converged.
    pub progressive: Option<Progressive>,
    pub visible: bool,
}

/// When a progressive render stops: at `target_noise_srgb8` estimated RMS noise, at
/// `max_samples_per_pixel`, or when the next pass would end after `budget_ms`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progressive {
    pub target_noise_srgb8: f64,
    pub budget_ms: f64,
    pub max_samples_per_pixel: u32,
}

impl Default for Progressive {
    fn default() -> Self {
        Progressive {
            target_noise_srgb8: 1.0,
            budget_ms: 1000.0,
            max_samples_per_pixel: 1024,
        }
    }
}

impl PreparedEnv {
    /// Samples per pixel in all.
    pub fn samples_per_pixel(&self) -> u32 {
        self.light_samples_per_pixel + self.bsdf_samples_per_pixel
    }

    /// Renders with `light` light samples and `bsdf` BSDF samples per pixel (at least
    /// one in all): `bsdf = 0` is the light-sampling-only estimator. The pool is kept.
    pub fn set_samples_per_pixel(&mut self, light: u32, bsdf: u32) {
        self.light_samples_per_pixel = light;
        self.bsdf_samples_per_pixel = bsdf;
    }

    /// How many of the first `total` samples per pixel are BSDF samples under
    /// `bsdf_fraction` (rounded down, at least one light sample): counting from 0 makes
    /// passes that continue one another add up to the single pass of their total.
    pub fn bsdf_share_of(&self, total: u32) -> u32 {
        ((total as f64 * self.bsdf_fraction as f64).floor() as u32).min(total.saturating_sub(1))
    }
}

/// Everything a renderer needs, identical for the GPU and the CPU.
#[derive(Debug, Clone)]
pub struct PreparedScene {
    pub width_px: u32,
    pub height_px: u32,
    pub camera: CameraFrame,
    pub exposure_ev: f32,
    pub objects: Vec<PreparedObject>,
    pub materials: Vec<Arc<RenderMaterial>>,
    /// (direction to light, irradiance).
    pub directional: Vec<(V3, [f32; 3])>,
    /// (position, intensity).
    pub point: Vec<(V3, [f32; 3])>,
    pub env: Option<PreparedEnv>,
    pub background_rgb: [f32; 3],
}

/// Resolves the material references a scene makes; the server and the CLI know the
/// library, the renderer only inline materials.
pub trait MaterialResolver {
    fn resolve(&self, reference: &MaterialRef) -> Result<Arc<RenderMaterial>>;
}

/// Resolves every reference to one material: a panel of a strip, or the material an
/// interactive viewer shows on its own scene.
#[derive(Debug, Clone)]
pub struct SingleMaterial(pub Arc<RenderMaterial>);

impl MaterialResolver for SingleMaterial {
    fn resolve(&self, _: &MaterialRef) -> Result<Arc<RenderMaterial>> {
        Ok(Arc::clone(&self.0))
    }
}

/// Resolves inline ISF documents and analytic models; refuses library references.
#[derive(Debug, Clone, Copy, Default)]
pub struct InlineMaterials;

impl MaterialResolver for InlineMaterials {
    fn resolve(&self, reference: &MaterialRef) -> Result<Arc<RenderMaterial>> {
        resolve_inline(reference).unwrap_or_else(|| {
            Err(RenderError::Scene(
                "library materials need a server: give the material inline".into(),
            ))
        })
    }
}

/// The inline cases every resolver shares; `None` for library references.
pub fn resolve_inline(reference: &MaterialRef) -> Option<Result<Arc<RenderMaterial>>> {
    match reference {
        MaterialRef::Isf { material } => Some(RenderMaterial::from_isf(material).map(Arc::new)),
        MaterialRef::Analytic { model, params } => {
            let params: Vec<(String, String)> =
                params.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
            Some(RenderMaterial::analytic(model, &params).map(Arc::new))
        }
        MaterialRef::InlineHighlight { asset } => {
            Some(RenderMaterial::from_highlight(asset).map(Arc::new))
        }
        MaterialRef::Library { .. }
        | MaterialRef::Measured { .. }
        | MaterialRef::Highlight { .. } => None,
    }
}

fn finite3(v: [f32; 3], what: &str) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(RenderError::Scene(format!("{what} must be finite")))
    }
}

fn non_negative3(v: [f32; 3], what: &str) -> Result<()> {
    finite3(v, what)?;
    if v.iter().all(|x| *x >= 0.0) {
        Ok(())
    } else {
        Err(RenderError::Scene(format!("{what} must be >= 0")))
    }
}

/// Where environment maps may come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileAccess {
    /// Local renders may read `.hdr`/`.exr` files.
    Allowed,
    /// The service refuses file paths in scenes.
    Denied,
}

/// Validates and prepares a scene.
pub fn prepare(
    scene: &Scene,
    resolver: &dyn MaterialResolver,
    files: FileAccess,
) -> Result<PreparedScene> {
    check_sizes(scene)?;
    let camera = prepare_camera(
        &scene.camera,
        scene.width_px as f32 / scene.height_px as f32,
    )?;
    non_negative3(scene.background_rgb, "background_rgb")?;
    let (objects, materials) = prepare_objects(scene, resolver)?;
    let lights: Vec<Light> = if scene.lights.is_empty() {
        vec![default_environment()]
    } else {
        scene.lights.clone()
    };
    let mut directional = Vec::new();
    let mut point = Vec::new();
    let mut env = None;
    for (i, light) in lights.iter().enumerate() {
        let at = format!("lights[{i}]");
        match light {
            Light::Directional {
                dir_to_light_world,
                irradiance_rgb,
            } => {
                finite3(*dir_to_light_world, &format!("{at}.dir_to_light_world"))?;
                if length(*dir_to_light_world) < 1e-6 {
                    return Err(RenderError::Scene(format!(
                        "{at}.dir_to_light_world is zero"
                    )));
                }
                non_negative3(*irradiance_rgb, &format!("{at}.irradiance_rgb"))?;
                directional.push((normalize(*dir_to_light_world), *irradiance_rgb));
            }
            Light::Point {
                position_world,
                intensity_rgb,
            } => {
                finite3(*position_world, &format!("{at}.position_world"))?;
                non_negative3(*intensity_rgb, &format!("{at}.intensity_rgb"))?;
                point.push((*position_world, *intensity_rgb));
            }
            Light::Environment { .. } => {
                if env.is_some() {
                    return Err(RenderError::Scene(format!(
                        "{at}: a scene has at most one environment light"
                    )));
                }
                env = Some(prepare_environment(light, &at, files)?);
            }
        }
    }
    if let Some(env) = &mut env {
        // The split between light and BSDF samples, combined by MIS, from the
        // materials' sampling tables.
        env.bsdf_samplers = materials.iter().map(|m| BsdfSampler::new(m)).collect();
        env.bsdf_fraction = env
            .bsdf_samplers
            .iter()
            .map(BsdfSampler::bsdf_fraction)
            .fold(0.1, f32::max);
        let total = env.samples_per_pixel();
        let bsdf = env.bsdf_share_of(total);
        env.set_samples_per_pixel(total - bsdf, bsdf);
    }
    Ok(PreparedScene {
        width_px: scene.width_px,
        height_px: scene.height_px,
        camera,
        exposure_ev: scene.camera.exposure_ev,
        objects,
        materials,
        directional,
        point,
        env,
        background_rgb: scene.background_rgb,
    })
}

/// The image size and the object and light counts within the service's limits.
fn check_sizes(scene: &Scene) -> Result<()> {
    let bad = |msg: String| Err(RenderError::Scene(msg));
    for (name, v) in [("width_px", scene.width_px), ("height_px", scene.height_px)] {
        if v == 0 || v > MAX_SIDE_PX {
            return bad(format!("{name} is {v}; it must be in 1..={MAX_SIDE_PX}"));
        }
    }
    if scene.objects.is_empty() {
        return bad("objects is empty; a scene needs at least one object".into());
    }
    if scene.objects.len() > MAX_OBJECTS {
        return bad(format!(
            "{} objects; at most {MAX_OBJECTS}",
            scene.objects.len()
        ));
    }
    if scene.lights.len() > MAX_LIGHTS {
        return bad(format!(
            "{} lights; at most {MAX_LIGHTS}",
            scene.lights.len()
        ));
    }
    Ok(())
}

/// Each object's mesh and the index of its material; each distinct material
/// reference is resolved once.
fn prepare_objects(
    scene: &Scene,
    resolver: &dyn MaterialResolver,
) -> Result<(Vec<PreparedObject>, Vec<Arc<RenderMaterial>>)> {
    let mut materials: Vec<Arc<RenderMaterial>> = Vec::new();
    let mut material_refs: Vec<&MaterialRef> = Vec::new();
    let mut objects = Vec::with_capacity(scene.objects.len());
    for (i, object) in scene.objects.iter().enumerate() {
        let mesh = prepare_mesh(object).map_err(|e| match e {
            RenderError::Scene(m) => RenderError::Scene(format!("objects[{i}]: {m}")),
            other => other,
        })?;
        let material = match material_refs.iter().position(|r| **r == object.material) {
            Some(k) => k,
            None => {
                let m = resolver
                    .resolve(&object.material)
                    .map_err(|e| RenderError::Scene(format!("objects[{i}].material: {e}")))?;
                materials.push(m);
                material_refs.push(&object.material);
                materials.len() - 1
            }
        };
        objects.push(PreparedObject {
            mesh: Arc::new(mesh),
            material,
        });
    }
    Ok((objects, materials))
}

/// An environment light (`at` names it in errors): its map, its pool of light
/// samples, and its sample count, or progressive passes when it has none. The BSDF
/// share is set once the materials are known.
fn prepare_environment(light: &Light, at: &str, files: FileAccess) -> Result<PreparedEnv> {
    let bad = |msg: String| Err(RenderError::Scene(msg));
    let Light::Environment {
        map,
        intensity,
        samples_per_pixel,
        visible,
    } = light
    else {
        return bad(format!("{at} is not an environment light"));
    };
    if !(intensity.is_finite() && *intensity >= 0.0) {
        return bad(format!("{at}.intensity must be finite and >= 0"));
    }
    if let Some(spp) = samples_per_pixel
        && !(1..=4096).contains(spp)
    {
        return bad(format!(
            "{at}.samples_per_pixel is {spp}; it must be in 1..=4096"
        ));
    }
    let progressive = samples_per_pixel.is_none().then(Progressive::default);
    let spp = samples_per_pixel.unwrap_or(Progressive::default().max_samples_per_pixel);
    let map = Arc::new(match map {
        EnvironmentMap::Sky {
            sun_elevation_deg,
            sun_azimuth_deg,
        } => {
            if !(sun_elevation_deg.is_finite() && sun_azimuth_deg.is_finite()) {
                return bad(format!("{at}.map: sun angles must be finite"));
            }
            EnvMap::sky(*sun_elevation_deg, *sun_azimuth_deg)
        }
        EnvironmentMap::File { path } => match files {
            FileAccess::Allowed => EnvMap::from_file(path)?,
            FileAccess::Denied => {
                return bad(format!(
                    "{at}.map: file environment maps are only read by local renders"
                ));
            }
        },
    });
    let sampler = EnvSampler::new(&map)?;
    let samples = sampler.pool(&map, pool_size(spp), *intensity);
    Ok(PreparedEnv {
        map,
        samples,
        texel_density: sampler.texel_density(),
        intensity: *intensity,
        light_samples_per_pixel: spp,
        bsdf_samples_per_pixel: 0,
        bsdf_samplers: Vec::new(),
        light_sample_offset: 0,
        bsdf_sample_offset: 0,
        bsdf_fraction: 0.5,
        progressive,
        visible: *visible,
    })
}

/// The default light: the procedural sky, rendered progressively (no sample count).
pub fn default_environment() -> Light {
    Light::Environment {
        map: EnvironmentMap::default(),
        intensity: 1.0,
        samples_per_pixel: None,
        visible: true,
    }
}

fn prepare_camera(c: &Camera, aspect: f32) -> Result<CameraFrame> {
    for (name, v) in [
        ("camera.position", c.position),
        ("camera.target", c.target),
        ("camera.up", c.up),
    ] {
        finite3(v, name)?;
    }
    if !(c.fov_y_deg.is_finite() && (1.0..=170.0).contains(&c.fov_y_deg)) {
        return Err(RenderError::Scene(format!(
            "camera.fov_y_deg is {}; it must be in 1..=170",
            c.fov_y_deg
        )));
    }
    if !(c.exposure_ev.is_finite() && c.exposure_ev.abs() <= 32.0) {
        return Err(RenderError::Scene(
            "camera.exposure_ev must be in -32..=32".into(),
        ));
    }
    let view = crate::math::sub(c.target, c.position);
    if length(view) < 1e-6 {
        return Err(RenderError::Scene(
            "camera.target equals camera.position".into(),
        ));
    }
    // The frame is built from view × up: an up along the view (or zero) leaves it undefined.
    let up_len = length(c.up);
    let side = crate::math::cross(view, c.up);
    if up_len < 1e-6 || length(side) < 1e-4 * length(view) * up_len {
        return Err(RenderError::Scene(
            "camera.up is zero or parallel to the view direction (target − position)".into(),
        ));
    }
    Ok(CameraFrame::new(
        c.position,
        c.target,
        c.up,
        c.fov_y_deg,
        aspect,
    ))
}

fn prepare_mesh(object: &SceneObject) -> Result<Mesh> {
    if !(object.scale.is_finite() && object.scale > 0.0) {
        return Err(RenderError::Scene(format!(
            "scale {} must be > 0",
            object.scale
        )));
    }
    finite3(object.translate_world, "translate_world")?;
    let mesh = match &object.geometry {
        Geometry::Sphere => geometry::sphere(96, 192),
        Geometry::Plane => geometry::plane(),
        Geometry::ShaderBall => geometry::shader_ball(),
        Geometry::Obj { obj_text } => geometry::obj(obj_text)?,
    };
    Ok(mesh.transformed(object.scale, object.translate_world))
}

/// Gives every environment light of `scene` `samples_per_pixel` (`None`: progressive).
pub fn set_samples_per_pixel(scene: &mut Scene, samples: Option<u32>) {
    for light in &mut scene.lights {
        if let Light::Environment {
            samples_per_pixel, ..
        } = light
        {
            *samples_per_pixel = samples;
        }
    }
}

/// A preset scene: its object and camera, its lights, `size_px` square.
pub fn preset(
    scene: ScenePreset,
    light: LightPreset,
    size_px: u32,
    material: MaterialRef,
) -> Result<Scene> {
    let (geometry, camera) = match scene {
        ScenePreset::Sphere => (
            Geometry::Sphere,
            Camera {
                position: [0.0, 0.8, 4.2],
                target: [0.0, 0.0, 0.0],
                fov_y_deg: 34.0,
                ..Camera::default()
            },
        ),
        ScenePreset::Plane => (
            Geometry::Plane,
            Camera {
                position: [0.0, 2.4, 2.4],
                target: [0.0, 0.0, 0.0],
                fov_y_deg: 45.0,
                ..Camera::default()
            },
        ),
        ScenePreset::ShaderBall => (
            Geometry::ShaderBall,
            Camera {
                position: [0.0, 1.0, 4.2],
                target: [0.0, 0.0, 0.0],
                fov_y_deg: 34.0,
                ..Camera::default()
            },
        ),
    };
    let lights = match light {
        LightPreset::Env => vec![default_environment()],
        LightPreset::Sun => vec![Light::Directional {
            dir_to_light_world: [0.6, 0.7, 0.8],
            irradiance_rgb: [3.0, 3.0, 3.0],
        }],
        LightPreset::Point => vec![Light::Point {
            position_world: [1.5, 2.5, 3.0],
            intensity_rgb: [40.0, 40.0, 40.0],
        }],
    };
    if !(16..=MAX_SIDE_PX).contains(&size_px) {
        return Err(RenderError::Scene(format!(
            "size is {size_px}; it must be in 16..={MAX_SIDE_PX}"
        )));
    }
    Ok(Scene {
        width_px: size_px,
        height_px: size_px,
        camera,
        lights,
        objects: vec![SceneObject {
            geometry,
            material,
            translate_world: [0.0; 3],
            scale: 1.0,
        }],
        background_rgb: [0.02, 0.02, 0.025],
    })
}
