// Specula preview pipeline: the part every object shader shares. The renderer appends
// the light functions and the material module the scene needs, then `fs_main`.
// Frames: world space is +y up; shading happens in the local frame (t, b, n) with
// n = z, where every material function takes l and v. Each material module declares
// its own numbers at @group(1) @binding(0).

struct Globals {
    view_proj: mat4x4<f32>,
    camera_pos: vec4<f32>,
    cam_forward: vec4<f32>,
    cam_right: vec4<f32>,
    cam_up: vec4<f32>,
    // tan(fov_y/2), width/height, width, height
    view: vec4<f32>,
    // light samples per pixel, pool size, environment width, environment height
    counts: vec4<u32>,
    // BSDF samples per pixel, the pass's first BSDF and first light sample index, 0
    bsdf_counts: vec4<u32>,
    // environment intensity, 0, 0, 0
    env_scale: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>) -> VsOut {
    var out: VsOut;
    out.clip = globals.view_proj * vec4<f32>(pos, 1.0);
    out.world_pos = pos;
    out.normal = normal;
    return out;
}

// PCG-style integer hash; `render::math::hash_u32` is the same function.
fn hash_u32(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// The tangent frame `render::math::tangent_frame` picks.
fn tangent_of(n: vec3<f32>) -> vec3<f32> {
    var helper = vec3<f32>(0.0, 1.0, 0.0);
    if (abs(n.y) >= 0.999) {
        helper = vec3<f32>(1.0, 0.0, 0.0);
    }
    return normalize(cross(helper, n));
}

fn to_local(w: vec3<f32>, t: vec3<f32>, b: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(w, t), dot(w, b), dot(w, n));
}
