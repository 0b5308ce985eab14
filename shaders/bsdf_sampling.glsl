// Importance sampling of this material (Specula's `render::sampling::BsdfSampler`): a
// tabulated θ_h distribution (256 bins uniform in u = sqrt(θ_h/(π/2))) mixed with a
// cosine lobe of probability SPECULA_SAMPLING_LOBE_WEIGHT. Directions are in the local
// frame, n = z.
//   specula_sample(v, u): u in [0,1)^3 -> (l, 1), or w = 0 when l is below the surface;
//   specula_pdf(l, v): the solid-angle density of specula_sample at l.
// Estimate the integral of f cos L as specula_cos_weighted(l, v) * L(l) / specula_pdf(l, v).

VEC4 specula_sample(VEC3 v, VEC3 u) {
    float w_d = SPECULA_SAMPLING_LOBE_WEIGHT;
    if (u.x < w_d) {
        // Malley's method: p = cos(theta) / pi.
        float r = sqrt(u.y);
        float phi = 2.0 * SPECULA_SAMPLING_PI * u.z;
        VEC3 l = VEC3(r * cos(phi), r * sin(phi), sqrt(max(1.0 - u.y, 0.0)));
        return VEC4(l, (l.z > 0.0) ? 1.0 : 0.0);
    }
    uint lo = 0u;
    uint hi = 256u;
    for (uint step = 0u; step < 8u; step = step + 1u) {
        uint mid = (lo + hi) / 2u;
        if (SPECULA_SAMPLING_CDF[mid] <= u.y) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    float c0 = SPECULA_SAMPLING_CDF[lo];
    float c1 = SPECULA_SAMPLING_CDF[lo + 1u];
    float t = 0.5;
    if (c1 > c0) {
        t = clamp((u.y - c0) / (c1 - c0), 0.0, 1.0);
    }
    float uu = (float(lo) + t) / 256.0;
    // theta_h = (pi/2) u^2, phi_h uniform; l = 2 (v.h) h - v.
    float theta_h = 0.5 * SPECULA_SAMPLING_PI * uu * uu;
    float phi_h = 2.0 * SPECULA_SAMPLING_PI * u.z;
    float st = sin(theta_h);
    VEC3 h = VEC3(st * cos(phi_h), st * sin(phi_h), cos(theta_h));
    float vh = dot(v, h);
    if (vh <= 0.0) {
        return VEC4(0.0, 0.0, 0.0, 0.0);
    }
    VEC3 l = 2.0 * vh * h - v;
    return VEC4(l, (l.z > 0.0) ? 1.0 : 0.0);
}

// p(l) = w_d cos(theta_l)/pi + (1 - w_d) [m_k 256/(pi u)] / (2 pi sin(theta_h)) / (4 v.h).
float specula_pdf(VEC3 l, VEC3 v) {
    if (l.z <= 0.0) {
        return 0.0;
    }
    float w_d = SPECULA_SAMPLING_LOBE_WEIGHT;
    float diffuse = w_d * l.z / SPECULA_SAMPLING_PI;
    VEC3 hs = l + v;
    float len = length(hs);
    if (len <= 1e-12) {
        return diffuse;
    }
    VEC3 h = hs / len;
    float vh = dot(v, h);
    if (h.z <= 0.0 || vh <= 0.0) {
        return diffuse;
    }
    float theta_h = acos(min(h.z, 1.0));
    float uu = clamp(sqrt(theta_h / (0.5 * SPECULA_SAMPLING_PI)), 1e-4, 1.0);
    uint k = min(uint(uu * 256.0), 255u);
    float m = SPECULA_SAMPLING_CDF[k + 1u] - SPECULA_SAMPLING_CDF[k];
    float sin_theta_h = sin(0.5 * SPECULA_SAMPLING_PI * uu * uu);
    float p_h = m * 256.0 / (SPECULA_SAMPLING_PI * uu) / (2.0 * SPECULA_SAMPLING_PI * sin_theta_h);
    return diffuse + (1.0 - w_d) * p_h / (4.0 * vh);
}
