// Importance sampling of this material (Specula's `render::sampling::BsdfSampler`): a
// cosine lobe of probability SPECULA_SAMPLING_LOBE_WEIGHT mixed with the material's
// specular lobe, which draws a half vector h (specula_lobe_sample_h and specula_lobe_pdf,
// above). Directions are in the local frame, n = z.
//   specula_sample(v, u): u in [0,1)^3 -> (l, 1), or w = 0 when l is below the surface;
//   specula_pdf(l, v): the solid-angle density of specula_sample at l.
// Estimate the integral of f cos L as specula_cos_weighted(l, v) * L(l) / specula_pdf(l, v).

VEC4 specula_sample(VEC3 v, VEC3 u) {
    if (u.x < SPECULA_SAMPLING_LOBE_WEIGHT) {
        // Malley's method: p = cos(theta) / pi.
        float r = sqrt(u.y);
        float phi = 2.0 * SPECULA_SAMPLING_PI * u.z;
        VEC3 l = VEC3(r * cos(phi), r * sin(phi), sqrt(max(1.0 - u.y, 0.0)));
        return VEC4(l, (l.z > 0.0) ? 1.0 : 0.0);
    }
    if (v.z <= 0.0) {
        return VEC4(0.0, 0.0, 0.0, 0.0);
    }
    // l = 2 (v.h) h - v, the mirror of v about the sampled half vector.
    VEC3 h = specula_lobe_sample_h(v, VEC2(u.y, u.z));
    float vh = dot(v, h);
    if (vh <= 0.0) {
        return VEC4(0.0, 0.0, 0.0, 0.0);
    }
    VEC3 l = 2.0 * vh * h - v;
    return VEC4(l, (l.z > 0.0) ? 1.0 : 0.0);
}

// p(l) = w_d cos(theta_l)/pi + (1 - w_d) p_lobe(l), h = (l + v)/|l + v|.
float specula_pdf(VEC3 l, VEC3 v) {
    if (l.z <= 0.0) {
        return 0.0;
    }
    float w_d = SPECULA_SAMPLING_LOBE_WEIGHT;
    float diffuse = w_d * l.z / SPECULA_SAMPLING_PI;
    VEC3 hs = l + v;
    float len = length(hs);
    if (len <= 1e-12 || v.z <= 0.0) {
        return diffuse;
    }
    VEC3 h = hs / len;
    float vh = dot(v, h);
    if (h.z <= 0.0 || vh <= 0.0) {
        return diffuse;
    }
    return diffuse + (1.0 - w_d) * specula_lobe_pdf(v, h, vh);
}
