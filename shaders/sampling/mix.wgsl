// Importance sampling of a Specula material (`render::sampling::BsdfSampler`): a cosine
// lobe of probability specula_sampling_lobe_weight() mixed with the material's specular
// lobe, which draws a half vector h (one of shaders/sampling/{table,ggx,beckmann,phong}.wgsl,
// appended: specula_lobe_sample_h(v, u) and specula_lobe_pdf(v, h, v·h)). The including
// code defines the accessors specula_sampling_lobe_weight() and specula_sampling_shape()
// (the lobe's α, m or exponent), and specula_sampling_cdf(k) for the table lobe.
// Directions are in the local frame, n = z.
//   specula_sample(v, u): u ∈ [0,1)³ → (l, 1), or w = 0 when l is below the surface;
//   specula_pdf(l, v): the solid-angle density of specula_sample at l.
// Estimate ∫ f·cos·L dω as specula_cos_weighted(l, v)·L(l)/specula_pdf(l, v).

const SPECULA_SAMPLING_PI: f32 = 3.14159265358979;

// Direction to the light for view v from u ∈ [0,1)³ (u.x picks the lobe); w = 0 when
// below the surface.
fn specula_sample(v: vec3<f32>, u: vec3<f32>) -> vec4<f32> {
    if (u.x < specula_sampling_lobe_weight()) {
        // Malley's method: p = cos θ / π.
        let r = sqrt(u.y);
        let phi = 2.0 * SPECULA_SAMPLING_PI * u.z;
        let l = vec3<f32>(r * cos(phi), r * sin(phi), sqrt(max(1.0 - u.y, 0.0)));
        return vec4<f32>(l, select(0.0, 1.0, l.z > 0.0));
    }
    if (v.z <= 0.0) {
        return vec4<f32>(0.0);
    }
    // l = 2(v·h)h − v, the mirror of v about the sampled half vector.
    let h = specula_lobe_sample_h(v, u.yz);
    let vh = dot(v, h);
    if (vh <= 0.0) {
        return vec4<f32>(0.0);
    }
    let l = 2.0 * vh * h - v;
    return vec4<f32>(l, select(0.0, 1.0, l.z > 0.0));
}

// p(l) = w_d cos θ_l/π + (1 − w_d)·p_lobe(l), h = (l + v)/|l + v|.
fn specula_pdf(l: vec3<f32>, v: vec3<f32>) -> f32 {
    if (l.z <= 0.0) {
        return 0.0;
    }
    let w_d = specula_sampling_lobe_weight();
    let diffuse = w_d * l.z / SPECULA_SAMPLING_PI;
    let hs = l + v;
    let len = length(hs);
    if (len <= 1e-12 || v.z <= 0.0) {
        return diffuse;
    }
    let h = hs / len;
    let vh = dot(v, h);
    if (h.z <= 0.0 || vh <= 0.0) {
        return diffuse;
    }
    return diffuse + (1.0 - w_d) * specula_lobe_pdf(v, h, vh);
}
