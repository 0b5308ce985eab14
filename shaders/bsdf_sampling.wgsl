// Importance sampling of a Specula material (`render::sampling::BsdfSampler`): a
// tabulated θ_h distribution (256 bins uniform in u = sqrt(θ_h/(π/2))) mixed with a
// cosine lobe. The table is read through specula_sampling_cdf(k) (CDF at the upper edge
// of bin k − 1, 0 for k = 0) and specula_sampling_lobe_weight() (the cosine lobe's
// probability), which the including code defines. Directions are in the local frame,
// n = z.
//   specula_sample(v, u): u ∈ [0,1)³ → (l, 1), or w = 0 when l is below the surface;
//   specula_pdf(l, v): the solid-angle density of specula_sample at l.
// Estimate ∫ f·cos·L dω as specula_cos_weighted(l, v)·L(l)/specula_pdf(l, v).

const SPECULA_SAMPLING_PI: f32 = 3.14159265358979;
const SPECULA_SAMPLING_BINS: u32 = 256u;

// Direction to the light for view v from u ∈ [0,1)³; w = 0 when below the surface.
fn specula_sample(v: vec3<f32>, u: vec3<f32>) -> vec4<f32> {
    let w_d = specula_sampling_lobe_weight();
    if (u.x < w_d) {
        // Malley's method: p = cos θ / π.
        let r = sqrt(u.y);
        let phi = 2.0 * SPECULA_SAMPLING_PI * u.z;
        let l = vec3<f32>(r * cos(phi), r * sin(phi), sqrt(max(1.0 - u.y, 0.0)));
        return vec4<f32>(l, select(0.0, 1.0, l.z > 0.0));
    }
    var lo = 0u;
    var hi = SPECULA_SAMPLING_BINS;
    for (var step = 0u; step < 8u; step = step + 1u) {
        let mid = (lo + hi) / 2u;
        if (specula_sampling_cdf(mid) <= u.y) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let c0 = specula_sampling_cdf(lo);
    let c1 = specula_sampling_cdf(lo + 1u);
    var t = 0.5;
    if (c1 > c0) {
        t = clamp((u.y - c0) / (c1 - c0), 0.0, 1.0);
    }
    let uu = (f32(lo) + t) / f32(SPECULA_SAMPLING_BINS);
    // θ_h = (π/2)·u², φ_h uniform; l = 2(v·h)h − v.
    let theta_h = 0.5 * SPECULA_SAMPLING_PI * uu * uu;
    let phi_h = 2.0 * SPECULA_SAMPLING_PI * u.z;
    let st = sin(theta_h);
    let h = vec3<f32>(st * cos(phi_h), st * sin(phi_h), cos(theta_h));
    let vh = dot(v, h);
    if (vh <= 0.0) {
        return vec4<f32>(0.0);
    }
    let l = 2.0 * vh * h - v;
    return vec4<f32>(l, select(0.0, 1.0, l.z > 0.0));
}

// p(l) = w_d cos θ_l/π + (1 − w_d)·[m_k·256/(π u)]/(2π sin θ_h)/(4 v·h).
fn specula_pdf(l: vec3<f32>, v: vec3<f32>) -> f32 {
    if (l.z <= 0.0) {
        return 0.0;
    }
    let w_d = specula_sampling_lobe_weight();
    let diffuse = w_d * l.z / SPECULA_SAMPLING_PI;
    let hs = l + v;
    let len = length(hs);
    if (len <= 1e-12) {
        return diffuse;
    }
    let h = hs / len;
    let vh = dot(v, h);
    if (h.z <= 0.0 || vh <= 0.0) {
        return diffuse;
    }
    let theta_h = acos(min(h.z, 1.0));
    let uu = clamp(sqrt(theta_h / (0.5 * SPECULA_SAMPLING_PI)), 1e-4, 1.0);
    let k = min(u32(uu * f32(SPECULA_SAMPLING_BINS)), SPECULA_SAMPLING_BINS - 1u);
    let m = specula_sampling_cdf(k + 1u) - specula_sampling_cdf(k);
    let sin_theta_h = sin(0.5 * SPECULA_SAMPLING_PI * uu * uu);
    let p_h = m * f32(SPECULA_SAMPLING_BINS) / (SPECULA_SAMPLING_PI * uu) / (2.0 * SPECULA_SAMPLING_PI * sin_theta_h);
    return diffuse + (1.0 - w_d) * p_h / (4.0 * vh);
}
