//! The WGSL sources in `shaders/` and how a pipeline's shader is composed from them:
//! the common prelude, only the light kinds the scene has, one material module, and
//! the fragment entry. Nothing a scene does not use is compiled.

/// Bindings, vertex stage, hash and frame helpers.
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");
/// The `lights` storage buffer (directional and point lights).
pub const LIGHTS: &str = include_str!("../../shaders/lights.wgsl");
pub const LIGHT_DIRECTIONAL: &str = include_str!("../../shaders/light_directional.wgsl");
pub const LIGHT_POINT: &str = include_str!("../../shaders/light_point.wgsl");
pub const LIGHT_ENV: &str = include_str!("../../shaders/light_env.wgsl");
/// The environment map binding and its texel lookup, for the light and the background.
pub const ENV_LOOKUP: &str = include_str!("../../shaders/env_lookup.wgsl");
/// `specula_sample` and `specula_pdf`: the cosine lobe mixed with a material's
/// specular lobe (environment scenes, and exported code), which is one of the
/// `LOBE_*` pairs below (`render::sampling::Lobe`).
pub const BSDF_SAMPLING: &str = include_str!("../../shaders/sampling/mix.wgsl");
/// The same two functions for exported GLSL and HLSL, with `VEC2`/`VEC3`/`VEC4`
/// standing for the language's vector types.
pub const BSDF_SAMPLING_C: &str = include_str!("../../shaders/sampling/mix.glsl");
/// The θ_h table lobe.
pub const LOBE_TABLE: &str = include_str!("../../shaders/sampling/table.wgsl");
pub const LOBE_TABLE_C: &str = include_str!("../../shaders/sampling/table.glsl");
/// GGX visible normals.
pub const LOBE_GGX: &str = include_str!("../../shaders/sampling/ggx.wgsl");
pub const LOBE_GGX_C: &str = include_str!("../../shaders/sampling/ggx.glsl");
/// Beckmann normals (Cook–Torrance, Ward).
pub const LOBE_BECKMANN: &str = include_str!("../../shaders/sampling/beckmann.wgsl");
pub const LOBE_BECKMANN_C: &str = include_str!("../../shaders/sampling/beckmann.glsl");
/// A Phong lobe about the normal (Blinn–Phong, Ashikhmin–Shirley).
pub const LOBE_PHONG: &str = include_str!("../../shaders/sampling/phong.wgsl");
pub const LOBE_PHONG_C: &str = include_str!("../../shaders/sampling/phong.glsl");
/// The fragment entry; `SHADE_LIGHTS` is replaced by the calls.
pub const MAIN: &str = include_str!("../../shaders/main.wgsl");
/// The visible environment's own small pipeline, without its lookup (see
/// [`background_shader`]).
pub const BACKGROUND_ENV: &str = include_str!("../../shaders/background_env.wgsl");

/// The visible environment's shader: `BACKGROUND_ENV` and the lookup it calls.
pub fn background_shader() -> String {
    format!("{BACKGROUND_ENV}\n{ENV_LOOKUP}")
}
/// Exposure and sRGB encoding on the GPU, for viewers that keep the render there.
pub const DISPLAY: &str = include_str!("../../shaders/display.wgsl");
/// The measured-MERL material module.
pub const MERL: &str = include_str!("../../shaders/merl.wgsl");
/// The sketched-highlight material module (`HL_KEYS` is prepended by `codegen::highlight`).
pub const HIGHLIGHT: &str = include_str!("../../shaders/highlight.wgsl");

/// Which light code a pipeline contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LightLayout {
    pub directional: u32,
    pub point: u32,
    pub env: bool,
}

/// The object shader for one material module under one light layout; under an
/// environment, `sampling_lobe` is the material's specular lobe code
/// ([`crate::sampling::Lobe::wgsl`]).
pub fn object_shader(material_code: &str, lights: LightLayout, sampling_lobe: &str) -> String {
    let mut src = String::with_capacity(COMMON.len() + material_code.len() + 4096);
    src.push_str(COMMON);
    src.push_str("\n// ---- material ----\n");
    src.push_str(material_code);
    let mut calls = Vec::new();
    if lights.directional > 0 || lights.point > 0 {
        src.push_str(&format!(
            "\nconst N_DIRECTIONAL: u32 = {}u;\nconst N_POINT: u32 = {}u;\n",
            lights.directional, lights.point
        ));
        src.push_str(LIGHTS);
    }
    if lights.directional > 0 {
        src.push_str(LIGHT_DIRECTIONAL);
        calls.push("sum = sum + light_directional(t, b, n, v);");
    }
    if lights.point > 0 {
        src.push_str(LIGHT_POINT);
        calls.push("sum = sum + light_point(in.world_pos, t, b, n, v);");
    }
    if lights.env {
        src.push_str(ENV_LOOKUP);
        src.push_str(LIGHT_ENV);
        src.push_str(BSDF_SAMPLING);
        src.push_str(sampling_lobe);
        calls.push("sum = sum + light_env(pixel, t, b, n, v);");
    }
    if !calls.contains(&"sum = sum + light_env(pixel, t, b, n, v);") {
        // `pixel` is only read by the environment light.
        calls.push("_ = pixel;");
    }
    src.push('\n');
    src.push_str(&MAIN.replace("SHADE_LIGHTS", &calls.join("\n    ")));
    src
}
