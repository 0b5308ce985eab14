// A sketched highlight (SPEC §9), term for term what `brdf::highlight` evaluates.
// `HL_KEYS` (1 when every key holds the same configuration, else 3) is prepended.
// material_data[0] = (kd, specular_scale); [1] = control points per key (n, t, b);
// [2] = 1 for a polar layer, 0 for a cartesian one, per key.
// `hl_curves`: one row per key, texel k = (θ_k, R_k, left tangent, right tangent).
// `hl_layers`: one array layer per key, texel = (colour rgb, intensity).

@group(1) @binding(0) var<uniform> material_data: array<vec4<f32>, 3>;
@group(1) @binding(1) var hl_curves: texture_2d<f32>;
@group(1) @binding(2) var hl_layers: texture_2d_array<f32>;
// u repeats (polar layers wrap in θ), v clamps to the edge; Cartesian layers clamp u
// themselves (one sampler per texture, as GL requires).
@group(1) @binding(3) var hl_sampler: sampler;

const HL_TAU: f32 = 6.28318530717959;

// R(θ) of one key: periodic cubic Hermite between neighbouring control points.
fn hl_radius(key: u32, theta: f32) -> f32 {
    let n = u32(material_data[1u][key]);
    let t = theta - HL_TAU * floor(theta / HL_TAU);
    var i = n - 1u;
    for (var k = 0u; k < n; k = k + 1u) {
        if (textureLoad(hl_curves, vec2<i32>(i32(k), i32(key)), 0).x <= t) {
            i = k;
        } else {
            break;
        }
    }
    let j = (i + 1u) % n;
    let a = textureLoad(hl_curves, vec2<i32>(i32(i), i32(key)), 0);
    let b = textureLoad(hl_curves, vec2<i32>(i32(j), i32(key)), 0);
    var h = b.x - a.x;
    if (h <= 0.0) { h = h + HL_TAU; }
    var d = t - a.x;
    if (d < 0.0) { d = d + HL_TAU; }
    let s = clamp(d / h, 0.0, 1.0);
    let s2 = s * s;
    let s3 = s2 * s;
    // h00 R_i + h·h10 m_i⁺ + h01 R_j + h·h11 m_j⁻ (tangents are dR/dθ).
    let r = (2.0 * s3 - 3.0 * s2 + 1.0) * a.y + h * (s3 - 2.0 * s2 + s) * a.w
        + (-2.0 * s3 + 3.0 * s2) * b.y + h * (s3 - s2) * b.z;
    return max(r, 1.0e-4);
}

// colour × intensity of one key's layers at (d, θ), filtered bilinearly.
fn hl_layer(key: u32, d: f32, theta: f32) -> vec3<f32> {
    var c: vec4<f32>;
    if (material_data[2u][key] > 0.5) {
        // Polar: u = θ/2π wraps, v = d.
        let u = (theta - HL_TAU * floor(theta / HL_TAU)) / HL_TAU;
        c = textureSampleLevel(hl_layers, hl_sampler, vec2<f32>(u, d), i32(key), 0.0);
    } else {
        // Cartesian: d(cos θ, sin θ) from [−1, 1]² onto [0, 1]².
        let uv = (d * vec2<f32>(cos(theta), sin(theta)) + 1.0) * 0.5;
        // Clamp-to-edge in u: between the centres of the first and last texels.
        let half_texel = 0.5 / f32(textureDimensions(hl_layers).x);
        let u = clamp(uv.x, half_texel, 1.0 - half_texel);
        c = textureSampleLevel(hl_layers, hl_sampler, vec2<f32>(u, uv.y), i32(key), 0.0);
    }
    return c.rgb * c.a;
}

fn specula_brdf(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    if (l.z <= 0.0 || v.z <= 0.0) { return vec3<f32>(0.0); }
    let rho_d = material_data[0u].xyz / 3.14159265358979;
    // The sketching plane: r = 2(n·l)n − l, x = normalize(t × r), y = r × x.
    let r = vec3<f32>(-l.x, -l.y, l.z);
    var x = cross(vec3<f32>(1.0, 0.0, 0.0), r);
    if (length(x) < 1.0e-6) {
        x = cross(vec3<f32>(0.0, 1.0, 0.0), r);
    }
    x = normalize(x);
    let y = cross(r, x);
    if (dot(v, r) <= 0.0) { return rho_d; }
    let px = dot(v, x);
    let py = dot(v, y);
    let rho = sqrt(px * px + py * py);
    let theta = atan2(py, px);
    // Key weights (l_z², l_x², l_y²): smooth over the hemisphere, summing to 1.
    var w = vec3<f32>(1.0, 0.0, 0.0);
    if (HL_KEYS > 1u) {
        w = vec3<f32>(l.z * l.z, l.x * l.x, l.y * l.y) / dot(l, l);
    }
    var radius = 0.0;
    for (var k = 0u; k < HL_KEYS; k = k + 1u) {
        if (w[k] > 0.0) { radius = radius + w[k] * hl_radius(k, theta); }
    }
    let d = rho / max(radius, 1.0e-4);
    if (d >= 1.0) { return rho_d; }
    var c = vec3<f32>(0.0);
    for (var k = 0u; k < HL_KEYS; k = k + 1u) {
        if (w[k] > 0.0) { c = c + w[k] * hl_layer(k, d, theta); }
    }
    return rho_d + material_data[0u].w * c;
}

fn specula_cos_weighted(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    return specula_brdf(l, v) * max(l.z, 0.0);
}
