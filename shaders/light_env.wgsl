// Environment light by multiple importance sampling (after `shaders/env_lookup.wgsl`) (`render::cpu::env_mis` is the same
// estimator in Rust): `globals.counts.x` light samples from a pool of
// `globals.counts.y` importance-sampled directions (each pixel starts at a hashed offset,
// `render::env::pool_index`), and `globals.bsdf_counts.x` directions drawn from the
// material's lobe by `specula_sample` (`shaders/sampling/mix.wgsl` and the lobe's file, appended).
// Each sample is weighted by the power heuristic,
//   w_a/(n_a p_a) = 1/(n_a p_a (1 + (n_b p_b / n_a p_a)²)).
// The BSDF and light sequences start at `globals.bsdf_counts.y` and `.z`, so that
// progressive passes continue them.
struct EnvSample {
    // xyz: direction (world), w: its solid-angle pdf
    dir_pdf: vec4<f32>,
    // rgb: intensity · radiance
    radiance: vec4<f32>,
};

@group(0) @binding(2) var<storage, read> env_samples: array<EnvSample>;

// The material's sampling table: params.x = cosine-lobe probability w_d, params.y the
// specular lobe's parameter (α, m or e; `render::sampling::Lobe::shape`); cdf holds the
// upper edges c_1 … c_256 of the θ_h bins, u = sqrt(θ_h / (π/2)) uniform per bin.
struct BsdfTable {
    params: vec4<f32>,
    cdf: array<vec4<f32>, 64>,
};

@group(1) @binding(4) var<uniform> bsdf_table: BsdfTable;

// The accessors `shaders/sampling/` reads its table and parameters through.
fn specula_sampling_cdf(k: u32) -> f32 {
    if (k == 0u) {
        return 0.0;
    }
    return bsdf_table.cdf[(k - 1u) / 4u][(k - 1u) % 4u];
}

fn specula_sampling_lobe_weight() -> f32 {
    return bsdf_table.params.x;
}

fn specula_sampling_shape() -> f32 {
    return bsdf_table.params.y;
}

// Pixel (x, y)'s k-th random triple: R₃ rotated by a hashed offset, in 32-bit fixed
// point (`render::sampling::pixel_random`).
fn pixel_random(pixel: vec2<u32>, k: u32) -> vec3<f32> {
    let seed = hash_u32((pixel.x * 19349663u) ^ (pixel.y * 83492791u) ^ 0x9e3779b9u);
    let o1 = hash_u32(seed);
    let o2 = hash_u32(o1);
    let bits = vec3<u32>(seed + k * 3518319155u, o1 + k * 2882110345u, o2 + k * 2360945575u);
    return vec3<f32>(bits >> vec3<u32>(8u)) * (1.0 / 16777216.0);
}

fn mis_weight_over_pdf(n_a: f32, p_a: f32, n_b: f32, p_b: f32) -> f32 {
    let a = n_a * p_a;
    if (a <= 0.0) {
        return 0.0;
    }
    let r = n_b * p_b / a;
    return 1.0 / (a * (1.0 + r * r));
}

fn light_env(pixel: vec2<u32>, t: vec3<f32>, b: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let n_l = globals.counts.x;
    let n_b = globals.bsdf_counts.x;
    let pool = globals.counts.y;
    let bsdf_first = globals.bsdf_counts.y;
    let light_first = globals.bsdf_counts.z;
    let offset = hash_u32((pixel.x * 73856093u) ^ (pixel.y * 19349663u));
    var sum = vec3<f32>(0.0);
    for (var k = 0u; k < n_l; k = k + 1u) {
        let s = env_samples[(offset + (light_first + k) * 2654435761u) % pool];
        let l = to_local(s.dir_pdf.xyz, t, b, n);
        if (l.z > 0.0) {
            var p_b = 0.0;
            if (n_b > 0u) {
                p_b = specula_pdf(l, v);
            }
            let w = mis_weight_over_pdf(f32(n_l), s.dir_pdf.w, f32(n_b), p_b);
            sum = sum + specula_cos_weighted(l, v) * (s.radiance.rgb * w);
        }
    }
    for (var k = 0u; k < n_b; k = k + 1u) {
        let s = specula_sample(v, pixel_random(pixel, bsdf_first + k));
        if (s.w == 0.0) {
            continue;
        }
        let l = s.xyz;
        let d = normalize(t * l.x + b * l.y + n * l.z);
        let texel = env_texel(d);
        let sin_theta = max(sqrt(max(1.0 - d.y * d.y, 0.0)), 1e-6);
        let p_l = texel.a / (2.0 * ENV_PI * ENV_PI * sin_theta);
        let w = mis_weight_over_pdf(f32(n_b), specula_pdf(l, v), f32(n_l), p_l);
        sum = sum + specula_cos_weighted(l, v) * (texel.rgb * globals.env_scale.x * w);
    }
    return sum;
}
