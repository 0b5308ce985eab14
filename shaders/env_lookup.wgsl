// The environment map and its lookup, shared by the visible background and the
// environment light: the texel holding direction d, nearest, as
// `render::env::EnvMap::texel_of` finds it (u = φ/2π with φ = atan2(z, x) in [0, 2π),
// v = θ/π from +y). rgb: radiance; a: the texel's sampling density p(u, v).
@group(0) @binding(3) var env_map: texture_2d<f32>;

const ENV_PI: f32 = 3.14159265358979;

fn env_texel(d: vec3<f32>) -> vec4<f32> {
    var phi = atan2(d.z, d.x);
    if (phi < 0.0) {
        phi = phi + 2.0 * ENV_PI;
    }
    let theta = acos(clamp(d.y, -1.0, 1.0));
    let u = min(phi / (2.0 * ENV_PI), 0.999999);
    let v = min(theta / ENV_PI, 0.999999);
    let w = globals.counts.z;
    let h = globals.counts.w;
    let i = min(u32(u * f32(w)), w - 1u);
    let j = min(u32(v * f32(h)), h - 1u);
    return textureLoad(env_map, vec2<u32>(i, j), 0);
}
