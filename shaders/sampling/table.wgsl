// The table lobe (`render::sampling::Lobe::Table`): θ_h from the material's own
// tabulated distribution, 256 bins uniform in u = sqrt(θ_h/(π/2)), read through
// specula_sampling_cdf(k) (the CDF at the upper edge of bin k − 1, 0 for k = 0); φ_h
// uniform. Within a bin u is uniform, so p(θ_h) = m_k·256/(π u) and
// p(h) = p(θ_h)/(2π sin θ_h).

const SPECULA_SAMPLING_BINS: u32 = 256u;

fn specula_lobe_sample_h(v: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    var lo = 0u;
    var hi = SPECULA_SAMPLING_BINS;
    for (var step = 0u; step < 8u; step = step + 1u) {
        let mid = (lo + hi) / 2u;
        if (specula_sampling_cdf(mid) <= u.x) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let c0 = specula_sampling_cdf(lo);
    let c1 = specula_sampling_cdf(lo + 1u);
    var t = 0.5;
    if (c1 > c0) {
        t = clamp((u.x - c0) / (c1 - c0), 0.0, 1.0);
    }
    let uu = (f32(lo) + t) / f32(SPECULA_SAMPLING_BINS);
    // θ_h = (π/2)·u².
    let theta_h = 0.5 * SPECULA_SAMPLING_PI * uu * uu;
    let phi_h = 2.0 * SPECULA_SAMPLING_PI * u.y;
    let st = sin(theta_h);
    return vec3<f32>(st * cos(phi_h), st * sin(phi_h), cos(theta_h));
}

// p(l) = [m_k·256/(π u)]/(2π sin θ_h)/(4 v·h).
fn specula_lobe_pdf(v: vec3<f32>, h: vec3<f32>, vh: f32) -> f32 {
    let theta_h = acos(min(h.z, 1.0));
    let uu = clamp(sqrt(theta_h / (0.5 * SPECULA_SAMPLING_PI)), 1e-4, 1.0);
    let k = min(u32(uu * f32(SPECULA_SAMPLING_BINS)), SPECULA_SAMPLING_BINS - 1u);
    let m = specula_sampling_cdf(k + 1u) - specula_sampling_cdf(k);
    let sin_theta_h = sin(0.5 * SPECULA_SAMPLING_PI * uu * uu);
    let p_h = m * f32(SPECULA_SAMPLING_BINS) / (SPECULA_SAMPLING_PI * uu) / (2.0 * SPECULA_SAMPLING_PI * sin_theta_h);
    return p_h / (4.0 * vh);
}
