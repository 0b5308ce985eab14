// Environment light: `globals.counts.x` samples per pixel out of a pool of
// `globals.counts.y` importance-sampled directions, each weighted L/(pdf·spp). The
// pixel's starting offset is hashed from its coordinates (`render::env::pool_index`).
struct EnvSample {
    dir_world: vec4<f32>,
    weight_rgb: vec4<f32>,
};

@group(0) @binding(2) var<storage, read> env_samples: array<EnvSample>;

fn light_env(pixel: vec2<u32>, t: vec3<f32>, b: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let spp = globals.counts.x;
    let pool = globals.counts.y;
    let offset = hash_u32((pixel.x * 73856093u) ^ (pixel.y * 19349663u));
    var sum = vec3<f32>(0.0);
    for (var k = 0u; k < spp; k = k + 1u) {
        let s = env_samples[(offset + k * 2654435761u) % pool];
        let l = to_local(s.dir_world.xyz, t, b, n);
        if (l.z > 0.0) {
            sum = sum + specula_cos_weighted(l, v) * s.weight_rgb.rgb;
        }
    }
    return sum;
}
