//! Every measured-data format Specula reads, recognised from content: MERL `.binary`,
//! Specula's text samples, EPFL RGL `.bsdf` tensor files ([`rgl`]), pbrt/Cornell
//! "irregular isotropic" spectral text ([`cornell`]), ASTM E1392 ([`astm`]) and UTIA
//! binaries ([`utia`]). Each becomes a [`Measurement`]: a MERL grid (MERL itself, and RGL
//! evaluated by its reference loader at every MERL bin) or scattered samples (the rest),
//! which then go through the same projection, clustering, fitting and reporting.
//!
//! [`resample_to_merl`] puts scattered samples on the MERL grid (for `specula convert`,
//! and as a fitting option for dense scattered data).

pub mod astm;
pub mod cornell;
pub mod rgl;
pub mod rgl_write;
pub mod spectral;
pub mod utia;

use std::f64::consts::{FRAC_PI_2, PI};

use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;
use crate::measurement::Measurement;
use crate::merl::{self, MerlBrdf};
use crate::text::SampleSet;

/// A measurement format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    MerlBinary,
    TextSamples,
    RglBsdf,
    PbrtIrregularIsotropic,
    AstmE1392,
    Utia,
}

impl Format {
    /// The name stored in provenance and measurement records.
    pub fn name(self) -> &'static str {
        match self {
            Format::MerlBinary => "merl_binary",
            Format::TextSamples => "text_samples",
            Format::RglBsdf => "rgl_bsdf",
            Format::PbrtIrregularIsotropic => "pbrt_irregular_isotropic",
            Format::AstmE1392 => "astm_e1392",
            Format::Utia => "utia_binary",
        }
    }
}

/// The conversion a format's reader applies, by format name (for provenance).
pub fn conversion_of(format_name: &str) -> Option<String> {
    match format_name {
        "rgl_bsdf" => Some(rgl_conversion(ReadOptions::default().cutoff_deg)),
        "pbrt_irregular_isotropic" => Some(spectral::CONVERSION_NOTE.to_string()),
        _ => None,
    }
}

/// The marker every RGL conversion note starts with, which [`stale_import`] looks for.
fn rgl_import_marker() -> String {
    format!("rgl import v{}:", rgl::IMPORT_VERSION)
}

/// The conversion note of an RGL import: it starts with the import's version marker.
fn rgl_conversion(cutoff_deg: f64) -> String {
    format!(
        "{} fr = powitacq_rgb's value / cos θ_o (the value carries the foreshortening of ωo), \
at every MERL bin, made reciprocal (the mean over l and v swapped); θ beyond {cutoff_deg}° unmeasured",
        rgl_import_marker()
    )
}

/// Why something read by an earlier, wrong import must be redone, from its provenance's
/// `source_format` and `conversion`; `None` when the import is current. RGL imports
/// without the `rgl import v2` marker took fr·cos θ_o for fr (23–35 % dark on a
/// rendered sphere, against Mitsuba 3).
pub fn stale_import(source_format: &str, conversion: Option<&str>) -> Option<String> {
    if source_format != Format::RglBsdf.name() {
        return None;
    }
    let current = conversion.is_some_and(|c| c.starts_with(&rgl_import_marker()));
    (!current).then(|| {
        format!(
            "fitted from an RGL .bsdf read by an import before v{}, which took fr·cos θ_o for fr; refit it from its measurement",
            rgl::IMPORT_VERSION
        )
    })
}

/// What an unknown file is told.
pub const SUPPORTED: &str = "MERL .binary (header 90 90 180); Specula text samples (theta_in phi_in theta_out phi_out r g b); \
RGL .bsdf tensor files (isotropic RGB); pbrt/Cornell irregular isotropic spectral text; ASTM E1392 (NUM_POINTS, VARS); \
UTIA binaries (3 x 288 x 288 f64)";

/// Options of reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// RGL: configurations with θ_i or θ_o beyond this are marked unmeasured
    /// (the tensor extrapolates there).
    pub cutoff_deg: f64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { cutoff_deg: 85.0 }
    }
}

/// A measurement with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    pub data: Measurement,
    pub format: Format,
    /// A conversion applied on reading (spectral to RGB, tensor to MERL grid), for the
    /// provenance.
    pub conversion: Option<String>,
}

/// Recognises the format from the bytes, never from a file name.
pub fn sniff(bytes: &[u8]) -> Option<Format> {
    if rgl::sniff(bytes) {
        return Some(Format::RglBsdf);
    }
    if utia::sniff(bytes) && !merl_header(bytes) {
        return Some(Format::Utia);
    }
    if bytes[..bytes.len().min(12)].contains(&0) {
        // Binary: MERL is the only other binary format. A header of three plausible
        // dims is MERL's (bad dims are reported as MERL's); anything else is unknown.
        let plausible = bytes.len() >= 12
            && bytes[..12]
                .chunks(4)
                .all(|b| (1..=100_000).contains(&i32::from_le_bytes([b[0], b[1], b[2], b[3]])));
        return plausible.then_some(Format::MerlBinary);
    }
    let head = &bytes[..bytes.len().min(1 << 16)];
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        // A multi-byte character cut at the sniff boundary is still text.
        Err(e) if e.valid_up_to() + 4 >= head.len() => {
            std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or("")
        }
        Err(_) => return None,
    };
    if text.is_empty() || !text.chars().any(|c| c.is_ascii_digit()) {
        return None;
    }
    if astm::sniff(text) {
        Some(Format::AstmE1392)
    } else if cornell::sniff(text) {
        Some(Format::PbrtIrregularIsotropic)
    } else {
        Some(Format::TextSamples)
    }
}

fn merl_header(bytes: &[u8]) -> bool {
    bytes.len() >= 12 && bytes[..12] == [90, 0, 0, 0, 90, 0, 0, 0, 180, 0, 0, 0]
}

fn text_of(bytes: &[u8], format: Format) -> Result<&str> {
    std::str::from_utf8(bytes).map_err(|e| BrdfError::Malformed {
        format: format.name(),
        at: format!("byte {}", e.valid_up_to()),
        message: "not valid UTF-8 text".into(),
    })
}

/// Reads any supported format.
pub fn read(bytes: &[u8], options: ReadOptions) -> Result<Measured> {
    if bytes.is_empty() {
        return Err(BrdfError::Empty("the file is empty".into()));
    }
    let format = sniff(bytes).ok_or_else(|| {
        BrdfError::UnknownFormat(format!(
            "the content matches none of the supported formats: {SUPPORTED}"
        ))
    })?;
    let (data, conversion) = match format {
        Format::MerlBinary => (Measurement::Merl(MerlBrdf::read(bytes)?), None),
        Format::TextSamples => (Measurement::Samples(SampleSet::read(bytes)?), None),
        Format::RglBsdf => {
            let brdf = rgl::RglBrdf::parse(bytes)?;
            (
                Measurement::Merl(rgl_to_merl(&brdf, options.cutoff_deg)?),
                Some(rgl_conversion(options.cutoff_deg)),
            )
        }
        Format::PbrtIrregularIsotropic => (
            Measurement::Samples(cornell::parse(text_of(bytes, format)?)?),
            Some(spectral::CONVERSION_NOTE.to_string()),
        ),
        Format::AstmE1392 => (
            Measurement::Samples(astm::parse(text_of(bytes, format)?)?),
            None,
        ),
        Format::Utia => (Measurement::Samples(utia::parse(bytes)?), None),
    };
    check_channels(&data)?;
    Ok(Measured {
        data,
        format,
        conversion,
    })
}

/// The largest BRDF value a measurement may hold, in sr⁻¹. A perfect mirror seen
/// through a 0.01° aperture is about 1e7; beyond this the fit's sums of squares and
/// the f32 arithmetic of every shader overflow.
pub const MAX_RHO_SR: f64 = 1e8;

/// Every value must be at most [`MAX_RHO_SR`] (the first one beyond is named with its
/// place), and every channel must hold at least one measured value.
fn check_channels(m: &Measurement) -> Result<()> {
    let too_large = |value: f64, channel: usize, at: String| BrdfError::ValueOutOfRange {
        value,
        limit: MAX_RHO_SR,
        channel: crate::error::CHANNEL_NAMES[channel],
        at,
    };
    // One pass over the values (no directions needed): the first value beyond the limit,
    // channel by channel, and whether each channel holds a measured value at all.
    let mut any = [false; 3];
    match m {
        Measurement::Merl(grid) => {
            for c in 0..3 {
                for idx in 0..merl::SAMPLES {
                    let Some(v) = grid.value(c, idx) else {
                        continue;
                    };
                    any[c] = true;
                    if v > MAX_RHO_SR {
                        let (i, j, k) = merl::unindex(idx);
                        return Err(too_large(
                            v,
                            c,
                            format!(
                                "MERL bin {idx} (theta_h index {i}, theta_d index {j}, phi_d index {k})"
                            ),
                        ));
                    }
                }
            }
        }
        Measurement::Samples(set) => {
            for (n, sample) in set.samples.iter().enumerate() {
                if let Some(c) = (0..3).find(|&c| sample.rgb[c] > MAX_RHO_SR) {
                    return Err(too_large(
                        sample.rgb[c],
                        c,
                        format!("sample {} (in file order)", n + 1),
                    ));
                }
                for c in 0..3 {
                    any[c] |= sample.rgb[c] >= 0.0;
                }
            }
        }
    }
    match any.iter().position(|a| !a) {
        Some(c) => Err(BrdfError::AllInvalid {
            channel: crate::error::CHANNEL_NAMES[c],
        }),
        None => Ok(()),
    }
}

/// The RGL BRDF at every MERL bin (rayon), unmeasured beyond the cut-off angle, made
/// symmetric under φ_d → π − φ_d ([`MerlBrdf::symmetrize`]): the RGL model is not
/// exactly reciprocal (paper's bins k and 180 − k differ by 17 % in the median), and the
/// MERL lookup's fold showed that as a seam across rendered spheres, along the plane of
/// l and v.
pub fn rgl_to_merl(brdf: &rgl::RglBrdf, cutoff_deg: f64) -> Result<MerlBrdf> {
    if !(cutoff_deg.is_finite() && cutoff_deg > 0.0 && cutoff_deg <= 90.0) {
        return Err(BrdfError::param(
            "cutoff",
            format!("{cutoff_deg}° must be in (0, 90]"),
        ));
    }
    let cos_cut = cutoff_deg.to_radians().cos();
    let eval = |l: Vec3, v: Vec3| {
        if l.z < cos_cut || v.z < cos_cut {
            [-1.0; 3]
        } else {
            brdf.eval(l, v)
        }
    };
    let mut merl = MerlBrdf::tabulate(eval);
    merl.symmetrize();
    // Bin k = 0 (φ_d = 0) has no partner bin: its mirrored reciprocal is φ_d = π, which
    // the table folds onto itself. That configuration is the same pair with l and v
    // swapped, so the bin takes the mean of both, as its neighbours do.
    for i in 0..merl::THETA_H_RES {
        for j in 0..merl::THETA_D_RES {
            let idx = merl::index(i, j, 0);
            if merl.value(0, idx).is_none() {
                continue;
            }
            let (l, v) = merl::bin_angles(i, j, 0).to_directions();
            let (a, b) = (eval(l, v), eval(v, l));
            merl.set(idx, std::array::from_fn(|c| 0.5 * (a[c] + b[c])));
        }
    }
    Ok(merl)
}

/// pbrt's remapping of an isotropic configuration to a point of R³ where nearby points
/// have similar BRDF values: (sin θ_i sin θ_o, Δφ/π, cos θ_i cos θ_o), Δφ folded into
/// [0, π] by reciprocity and isotropy.
fn remap(l: Vec3, v: Vec3) -> [f64; 3] {
    let (ti, pi) = l.to_spherical();
    let (to, po) = v.to_spherical();
    let mut dphi = (pi - po).abs() % (2.0 * PI);
    if dphi > PI {
        dphi = 2.0 * PI - dphi;
    }
    [ti.sin() * to.sin(), dphi / PI, ti.cos() * to.cos()]
}

/// Any measurement as a MERL grid: a grid as it is, scattered samples by
/// [`resample_to_merl`] with the resampling `radius` (0.1 is `specula convert`'s default).
pub fn merl_grid(m: Measurement, radius: f64) -> MerlBrdf {
    match m {
        Measurement::Merl(grid) => grid,
        Measurement::Samples(set) => resample_to_merl(&set, radius),
    }
}

/// The resampling radius exports use for scattered samples (`specula convert`'s).
pub const EXPORT_RESAMPLE_RADIUS: f64 = 0.1;

/// Scattered samples on the MERL grid: each bin takes the Gaussian-weighted mean
/// (weight e^(−100 d²), as pbrt's irregular-isotropic lookup) of the samples within
/// `radius` of it in the remapped space; bins with none stay unmeasured.
pub fn resample_to_merl(set: &SampleSet, radius: f64) -> MerlBrdf {
    use rayon::prelude::*;
    // A uniform grid over the remapped unit cube.
    let cells = ((1.0 / radius).floor() as usize).clamp(1, 64);
    let cell_of = |p: [f64; 3]| -> [usize; 3] {
        p.map(|x| ((x.clamp(0.0, 1.0) * cells as f64) as usize).min(cells - 1))
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); cells * cells * cells];
    let points: Vec<[f64; 3]> = set
        .samples
        .iter()
        .map(|s| remap(s.dir_in(), s.dir_out()))
        .collect();
    for (k, p) in points.iter().enumerate() {
        let [a, b, c] = cell_of(*p);
        grid[(a * cells + b) * cells + c].push(k as u32);
    }
    let r2 = radius * radius;
    let values: Vec<[f64; 3]> = (0..merl::SAMPLES)
        .into_par_iter()
        .map(|idx| {
            let (i, j, k) = merl::unindex(idx);
            let (l, v) = merl::bin_angles(i, j, k).to_directions();
            if l.z <= 0.0 || v.z <= 0.0 {
                return [-1.0; 3];
            }
            let q = remap(l, v);
            let [a, b, c] = cell_of(q);
            let mut sum = [0.0f64; 3];
            let mut weight = [0.0f64; 3];
            for da in a.saturating_sub(1)..=(a + 1).min(cells - 1) {
                for db in b.saturating_sub(1)..=(b + 1).min(cells - 1) {
                    for dc in c.saturating_sub(1)..=(c + 1).min(cells - 1) {
                        for &s in &grid[(da * cells + db) * cells + dc] {
                            let p = points[s as usize];
                            let d2 = (0..3).map(|x| (p[x] - q[x]).powi(2)).sum::<f64>();
                            if d2 > r2 {
                                continue;
                            }
                            let w = (-100.0 * d2).exp();
                            for ch in 0..3 {
                                let val = set.samples[s as usize].rgb[ch];
                                if val >= 0.0 {
                                    sum[ch] += w * val;
                                    weight[ch] += w;
                                }
                            }
                        }
                    }
                }
            }
            std::array::from_fn(|ch| {
                if weight[ch] > 0.0 {
                    sum[ch] / weight[ch]
                } else {
                    -1.0
                }
            })
        })
        .collect();
    let mut out = MerlBrdf::unmeasured();
    for (idx, rgb) in values.into_iter().enumerate() {
        out.set(idx, rgb);
    }
    out
}

/// A MERL grid as scattered samples (its measured bins), for writing text formats.
pub fn merl_to_samples(m: &MerlBrdf) -> SampleSet {
    let mut samples = Vec::new();
    for idx in 0..merl::SAMPLES {
        let values: [Option<f64>; 3] = std::array::from_fn(|c| m.value(c, idx));
        if values.iter().all(Option::is_none) {
            continue;
        }
        let (i, j, k) = merl::unindex(idx);
        let (l, v) = merl::bin_angles(i, j, k).to_directions();
        let (ti, pi) = l.to_spherical();
        let (to, po) = v.to_spherical();
        if ti > FRAC_PI_2 || to > FRAC_PI_2 {
            continue;
        }
        samples.push(crate::text::Sample {
            theta_in_rad: ti,
            phi_in_rad: pi,
            theta_out_rad: to,
            phi_out_rad: po,
            rgb: values.map(|v| v.unwrap_or(-1.0)),
        });
    }
    SampleSet { samples }
}
