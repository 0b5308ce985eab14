// The table lobe: theta_h from this material's tabulated distribution
// SPECULA_SAMPLING_CDF (256 bins uniform in u = sqrt(theta_h / (pi/2))), phi_h uniform.

VEC3 specula_lobe_sample_h(VEC3 v, VEC2 u) {
    uint lo = 0u;
    uint hi = 256u;
    for (uint step = 0u; step < 8u; step = step + 1u) {
        uint mid = (lo + hi) / 2u;
        if (SPECULA_SAMPLING_CDF[mid] <= u.x) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    float c0 = SPECULA_SAMPLING_CDF[lo];
    float c1 = SPECULA_SAMPLING_CDF[lo + 1u];
    float t = 0.5;
    if (c1 > c0) {
        t = clamp((u.x - c0) / (c1 - c0), 0.0, 1.0);
    }
    float uu = (float(lo) + t) / 256.0;
    // theta_h = (pi/2) u^2.
    float theta_h = 0.5 * SPECULA_SAMPLING_PI * uu * uu;
    float phi_h = 2.0 * SPECULA_SAMPLING_PI * u.y;
    float st = sin(theta_h);
    return VEC3(st * cos(phi_h), st * sin(phi_h), cos(theta_h));
}

// p(l) = [m_k 256/(pi u)] / (2 pi sin(theta_h)) / (4 v.h).
float specula_lobe_pdf(VEC3 v, VEC3 h, float vh) {
    float theta_h = acos(min(h.z, 1.0));
    float uu = clamp(sqrt(theta_h / (0.5 * SPECULA_SAMPLING_PI)), 1e-4, 1.0);
    uint k = min(uint(uu * 256.0), 255u);
    float m = SPECULA_SAMPLING_CDF[k + 1u] - SPECULA_SAMPLING_CDF[k];
    float sin_theta_h = sin(0.5 * SPECULA_SAMPLING_PI * uu * uu);
    float p_h = m * 256.0 / (SPECULA_SAMPLING_PI * uu) / (2.0 * SPECULA_SAMPLING_PI * sin_theta_h);
    return p_h / (4.0 * vh);
}
