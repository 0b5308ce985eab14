// A measured MERL BRDF as the reference: `material_data` holds the R, G and B blocks of
// 90·90·180 BRDF values (sr⁻¹, unmeasured bins as 0), looked up at the nearest-below bin
// exactly as `brdf::merl::bin_of` does: i = ⌊sqrt(θ_h/(π/2))·90⌋, j = ⌊θ_d/(π/2)·90⌋,
// k = ⌊φ_d/π·180⌋ with φ_d folded into [0, π).

@group(1) @binding(0) var<storage, read> material_data: array<f32>;

const MERL_SAMPLES: u32 = 1458000u;
const MERL_PI: f32 = 3.14159265358979;

fn merl_theta_phi(w: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(atan2(length(w.xy), w.z), atan2(w.y, w.x));
}

fn specula_brdf(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    if (l.z <= 0.0 || v.z <= 0.0) {
        return vec3<f32>(0.0);
    }
    // Half vector and the difference vector d = R_y(−θ_h)·R_z(−φ_h)·l.
    let h = normalize(l + v);
    let th = merl_theta_phi(h);
    let cz = cos(-th.y);
    let sz = sin(-th.y);
    let l1 = vec3<f32>(cz * l.x - sz * l.y, sz * l.x + cz * l.y, l.z);
    let cy = cos(-th.x);
    let sy = sin(-th.x);
    let d = vec3<f32>(cy * l1.x + sy * l1.z, l1.y, -sy * l1.x + cy * l1.z);
    let td = merl_theta_phi(d);
    var phi_d = td.y;
    if (phi_d < 0.0) {
        phi_d = phi_d + MERL_PI;
    }
    let i = u32(clamp(floor(sqrt(max(th.x, 0.0) / (MERL_PI / 2.0)) * 90.0 + 1.0e-7), 0.0, 89.0));
    let j = u32(clamp(floor(max(td.x, 0.0) / (MERL_PI / 2.0) * 90.0 + 1.0e-7), 0.0, 89.0));
    let k = min(u32(floor(phi_d / MERL_PI * 180.0 + 1.0e-7)) % 180u, 179u);
    let idx = k + 180u * (j + 90u * i);
    return vec3<f32>(material_data[idx], material_data[idx + MERL_SAMPLES], material_data[idx + 2u * MERL_SAMPLES]);
}

fn specula_cos_weighted(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    return specula_brdf(l, v) * max(l.z, 0.0);
}
