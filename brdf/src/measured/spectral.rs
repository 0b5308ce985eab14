//! Spectral samples to linear sRGB: the CIE 1931 2° colour-matching functions and the
//! D65 illuminant at 10 nm from 380 to 730 nm (CIE 15 tables; beyond 730 nm the
//! weights are below 0.1 % of their peak and are taken as 0), linearly interpolated
//! at the data's wavelengths.
//!
//! A BRDF spectrum S(λ) becomes XYZ = Σ S·D65·(x̄, ȳ, z̄)·Δλ / Σ D65·ȳ·Δλ (the
//! reflectance seen under D65, so that a spectrally flat S maps to the white point) and
//! then linear sRGB with the sRGB (D65) matrix; negative (out-of-gamut) components are
//! clamped to 0.

/// (λ nm, x̄, ȳ, z̄, D65).
const TABLE: [(f64, f64, f64, f64, f64); 36] = [
    (380.0, 0.001368, 0.000039, 0.006450, 49.9755),
    (390.0, 0.004243, 0.000120, 0.020050, 54.6482),
    (400.0, 0.014310, 0.000396, 0.067850, 82.7549),
    (410.0, 0.043510, 0.001210, 0.207400, 91.4860),
    (420.0, 0.134380, 0.004000, 0.645600, 93.4318),
    (430.0, 0.283900, 0.011600, 1.385600, 86.6823),
    (440.0, 0.348280, 0.023000, 1.747060, 104.865),
    (450.0, 0.336200, 0.038000, 1.772110, 117.008),
    (460.0, 0.290800, 0.060000, 1.669200, 117.812),
    (470.0, 0.195360, 0.090980, 1.287640, 114.861),
    (480.0, 0.095640, 0.139020, 0.812950, 115.923),
    (490.0, 0.032010, 0.208020, 0.465180, 108.811),
    (500.0, 0.004900, 0.323000, 0.272000, 109.354),
    (510.0, 0.009300, 0.503000, 0.158200, 107.802),
    (520.0, 0.063270, 0.710000, 0.078250, 104.790),
    (530.0, 0.165500, 0.862000, 0.042160, 107.689),
    (540.0, 0.290400, 0.954000, 0.020300, 104.405),
    (550.0, 0.433450, 0.994950, 0.008750, 104.046),
    (560.0, 0.594500, 0.995000, 0.003900, 100.000),
    (570.0, 0.762100, 0.952000, 0.002100, 96.3342),
    (580.0, 0.916300, 0.870000, 0.001650, 95.7880),
    (590.0, 1.026300, 0.757000, 0.001100, 88.6856),
    (600.0, 1.062200, 0.631000, 0.000800, 90.0062),
    (610.0, 1.002600, 0.503000, 0.000340, 89.5991),
    (620.0, 0.854450, 0.381000, 0.000190, 87.6987),
    (630.0, 0.642400, 0.265000, 0.000050, 83.2886),
    (640.0, 0.447900, 0.175000, 0.000020, 83.6992),
    (650.0, 0.283500, 0.107000, 0.000000, 80.0268),
    (660.0, 0.164900, 0.061000, 0.000000, 80.2146),
    (670.0, 0.087400, 0.032000, 0.000000, 82.2778),
    (680.0, 0.046770, 0.017000, 0.000000, 78.2842),
    (690.0, 0.022700, 0.008210, 0.000000, 69.7213),
    (700.0, 0.011359, 0.004102, 0.000000, 71.6091),
    (710.0, 0.005790, 0.002091, 0.000000, 74.3490),
    (720.0, 0.002899, 0.001047, 0.000000, 61.6040),
    (730.0, 0.001440, 0.000520, 0.000000, 69.8856),
];

/// What the provenance records about the conversion.
pub const CONVERSION_NOTE: &str = "spectral to RGB: CIE 1931 2-degree colour-matching functions under D65, linear sRGB primaries, negatives clamped to 0";

/// D65-weighted (x̄, ȳ, z̄) at λ, linearly interpolated; 0 outside the table.
fn weights_at(lambda_nm: f64) -> [f64; 3] {
    let first = TABLE[0].0;
    let last = TABLE[TABLE.len() - 1].0;
    if !(first..=last).contains(&lambda_nm) {
        return [0.0; 3];
    }
    let k = (((lambda_nm - first) / 10.0) as usize).min(TABLE.len() - 2);
    let (a, b) = (TABLE[k], TABLE[k + 1]);
    let t = (lambda_nm - a.0) / (b.0 - a.0);
    let mix = |x: f64, y: f64| x + (y - x) * t;
    let d65 = mix(a.4, b.4);
    [
        mix(a.1, b.1) * d65,
        mix(a.2, b.2) * d65,
        mix(a.3, b.3) * d65,
    ]
}

/// Per-wavelength weights (already divided by the normaliser) that turn a spectrum
/// sampled at `wavelengths_nm` into XYZ.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumToRgb {
    xyz_weights: Vec<[f64; 3]>,
}

impl SpectrumToRgb {
    /// `wavelengths_nm` must be increasing; the trapezoid rule gives each its Δλ.
    pub fn new(wavelengths_nm: &[f64]) -> Option<SpectrumToRgb> {
        let n = wavelengths_nm.len();
        if n == 0
            || wavelengths_nm
                .windows(2)
                .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return None;
        }
        let delta = |i: usize| -> f64 {
            if n == 1 {
                return 1.0;
            }
            let lo = if i == 0 {
                wavelengths_nm[0]
            } else {
                0.5 * (wavelengths_nm[i - 1] + wavelengths_nm[i])
            };
            let hi = if i == n - 1 {
                wavelengths_nm[n - 1]
            } else {
                0.5 * (wavelengths_nm[i] + wavelengths_nm[i + 1])
            };
            hi - lo
        };
        let raw: Vec<[f64; 3]> = (0..n)
            .map(|i| weights_at(wavelengths_nm[i]).map(|w| w * delta(i)))
            .collect();
        let y_total: f64 = raw.iter().map(|w| w[1]).sum();
        if y_total <= 0.0 {
            return None;
        }
        Some(SpectrumToRgb {
            xyz_weights: raw.into_iter().map(|w| w.map(|v| v / y_total)).collect(),
        })
    }

    /// Linear sRGB of one spectrum (same length as the wavelengths).
    pub fn rgb(&self, spectrum: &[f64]) -> [f64; 3] {
        let mut xyz = [0.0f64; 3];
        for (w, s) in self.xyz_weights.iter().zip(spectrum) {
            for c in 0..3 {
                xyz[c] += w[c] * s;
            }
        }
        let [x, y, z] = xyz;
        [
            (3.240_454_2 * x - 1.537_138_5 * y - 0.498_531_4 * z).max(0.0),
            (-0.969_266_0 * x + 1.876_010_8 * y + 0.041_556_0 * z).max(0.0),
            (0.055_643_4 * x - 0.204_025_9 * y + 1.057_225_2 * z).max(0.0),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_spectrum_stays_grey_and_y_is_normalised() {
        let wl: Vec<f64> = (0..31).map(|k| 400.0 + 10.0 * k as f64).collect();
        let conv = SpectrumToRgb::new(&wl).expect("valid");
        let rgb = conv.rgb(&[0.5; 31]);
        for c in rgb {
            assert!((c - 0.5).abs() < 0.01, "{rgb:?}");
        }
        // A spectrum peaked in the blue is blue.
        let blue: Vec<f64> = wl
            .iter()
            .map(|l| if *l < 480.0 { 1.0 } else { 0.0 })
            .collect();
        let b = conv.rgb(&blue);
        assert!(b[2] > 3.0 * b[0] && b[2] > 3.0 * b[1], "{b:?}");
        assert!(SpectrumToRgb::new(&[500.0, 400.0]).is_none());
    }
}
