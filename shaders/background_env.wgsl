// The visible environment behind the objects: one fullscreen triangle whose fragments
// look up the equirectangular map along the primary ray (nearest texel, as the CPU
// reference does). Only scenes with a visible environment light include it.

struct Globals {
    view_proj: mat4x4<f32>,
    camera_pos: vec4<f32>,
    cam_forward: vec4<f32>,
    cam_right: vec4<f32>,
    cam_up: vec4<f32>,
    view: vec4<f32>,
    counts: vec4<u32>,
    bsdf_counts: vec4<u32>,
    env_scale: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
@group(0) @binding(3) var env_map: texture_2d<f32>;

@vertex
fn vs_background(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 1.0, 1.0);
}

const PI: f32 = 3.14159265358979;

@fragment
fn fs_background(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    // The primary ray through the pixel centre (`render::math::CameraFrame::ray_dir`).
    let ndc_x = 2.0 * frag.x / globals.view.z - 1.0;
    let ndc_y = 1.0 - 2.0 * frag.y / globals.view.w;
    let tan_half = globals.view.x;
    let d = normalize(globals.cam_forward.xyz
        + globals.cam_right.xyz * (ndc_x * tan_half * globals.view.y)
        + globals.cam_up.xyz * (ndc_y * tan_half));
    // u = φ/2π with φ = atan2(z, x) in [0, 2π), v = θ/π from +y (`render::env::uv`).
    var phi = atan2(d.z, d.x);
    if (phi < 0.0) {
        phi = phi + 2.0 * PI;
    }
    let theta = acos(clamp(d.y, -1.0, 1.0));
    let u = min(phi / (2.0 * PI), 0.999999);
    let v = min(theta / PI, 0.999999);
    let w = globals.counts.z;
    let h = globals.counts.w;
    let i = min(u32(u * f32(w)), w - 1u);
    let j = min(u32(v * f32(h)), h - 1u);
    return vec4<f32>(textureLoad(env_map, vec2<u32>(i, j), 0).rgb, 1.0);
}
