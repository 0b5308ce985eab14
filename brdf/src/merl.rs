//! The MERL-MIT `.binary` format (SPEC §2): a 12-byte header of three little-endian
//! `i32` dims (90, 90, 180) for (θ_h, θ_d, φ_d), then the R, G and B blocks of
//! 90·90·180 little-endian `f64`. Reading streams the blocks through a fixed buffer,
//! checks every value and the exact length; writing is its bit-exact inverse.

use std::f64::consts::{FRAC_PI_2, PI};
use std::io::{Read, Write};

use crate::error::{BrdfError, CHANNEL_NAMES, Result};
use crate::geometry::{HalfDiff, Vec3};

pub const THETA_H_RES: usize = 90;
pub const THETA_D_RES: usize = 90;
pub const PHI_D_RES: usize = 180;
/// Samples per channel.
pub const SAMPLES: usize = THETA_H_RES * THETA_D_RES * PHI_D_RES;
/// The exact size of a MERL file in bytes: 12 + 3·8·90·90·180 = 34,992,012.
pub const FILE_BYTES: u64 = 12 + 3 * 8 * SAMPLES as u64;
/// Stored value × scale = BRDF in sr⁻¹, per channel.
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];
/// The stored value MERL uses for unmeasured (below-horizon) bins.
pub const UNMEASURED: f64 = -1.0;

/// How `MerlBrdf::perturb` degrades a synthetic measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Perturbation {
    /// Fraction of measured bins marked unmeasured.
    pub missing: f64,
    /// Relative standard deviation of the multiplicative Gaussian noise.
    pub noise: f64,
    /// Fraction of bins turned into outliers (×10).
    pub outliers: f64,
    pub seed: u64,
}

/// A MERL measurement as stored: values before scaling, negative = unmeasured.
#[derive(Debug, Clone, PartialEq)]
pub struct MerlBrdf {
    /// `stored[c][index(i, j, k)]` for channel c in RGB order.
    pub stored: [Vec<f64>; 3],
}

/// Index of bin (θ_h index i, θ_d index j, φ_d index k): k + 180·(j + 90·i).
pub fn index(i: usize, j: usize, k: usize) -> usize {
    k + PHI_D_RES * (j + THETA_D_RES * i)
}

/// (i, j, k) of a flat index.
pub fn unindex(index: usize) -> (usize, usize, usize) {
    let k = index % PHI_D_RES;
    let j = (index / PHI_D_RES) % THETA_D_RES;
    let i = index / (PHI_D_RES * THETA_D_RES);
    (i, j, k)
}

/// θ_h of index i: (i/90)²·π/2 (square-root spacing).
pub fn theta_h_rad(i: usize) -> f64 {
    let x = i as f64 / THETA_H_RES as f64;
    x * x * FRAC_PI_2
}
/// θ_d of index j: j·π/180.
pub fn theta_d_rad(j: usize) -> f64 {
    j as f64 * (FRAC_PI_2 / THETA_D_RES as f64)
}
/// φ_d of index k: k·π/180.
pub fn phi_d_rad(k: usize) -> f64 {
    k as f64 * (PI / PHI_D_RES as f64)
}

/// The half/difference angles of bin (i, j, k).
pub fn bin_angles(i: usize, j: usize, k: usize) -> HalfDiff {
    HalfDiff {
        theta_h_rad: theta_h_rad(i),
        theta_d_rad: theta_d_rad(j),
        phi_d_rad: phi_d_rad(k),
    }
}

/// The directions of every bin from precomputed sines and cosines of the 90 θ_h, 90 θ_d
/// and 180 φ_d angles: the same numbers as `bin_angles(i, j, k).to_directions()`, bit for
/// bit (the same products in the same order), without four `sin_cos` per bin. Built once
/// per pass over a grid (1.46 M bins).
#[derive(Debug, Clone)]
pub struct BinDirections {
    theta_h: [(f64, f64); THETA_H_RES],
    theta_d: [(f64, f64); THETA_D_RES],
    phi_d: [(f64, f64); PHI_D_RES],
}

impl Default for BinDirections {
    fn default() -> Self {
        Self::new()
    }
}

impl BinDirections {
    pub fn new() -> BinDirections {
        BinDirections {
            theta_h: std::array::from_fn(|i| theta_h_rad(i).sin_cos()),
            theta_d: std::array::from_fn(|j| theta_d_rad(j).sin_cos()),
            phi_d: std::array::from_fn(|k| phi_d_rad(k).sin_cos()),
        }
    }

    /// (l, v) of bin (i, j, k), as `HalfDiff::to_directions`: h = (sin θ_h, 0, cos θ_h),
    /// d = sph(θ_d, φ_d), l = R_y(θ_h)·d, v = 2(l·h)h − l.
    pub fn get(&self, i: usize, j: usize, k: usize) -> (Vec3, Vec3) {
        let (sh, ch) = self.theta_h[i];
        let (sd, cd) = self.theta_d[j];
        let (sp, cp) = self.phi_d[k];
        // from_spherical(θ_h, 0) multiplies by sin 0 = 0 and cos 0 = 1.
        let h = Vec3::new(sh * 1.0, sh * 0.0, ch);
        let d = Vec3::new(sd * cp, sd * sp, cd);
        let dir_in = Vec3::new(ch * d.x + sh * d.z, d.y, -sh * d.x + ch * d.z);
        let dir_out = h * (2.0 * dir_in.dot(h)) - dir_in;
        (dir_in, dir_out)
    }

    /// (l, v) of the bin at flat index `idx`.
    pub fn of_index(&self, idx: usize) -> (Vec3, Vec3) {
        let (i, j, k) = unindex(idx);
        self.get(i, j, k)
    }
}

// A configuration computed from a bin's own angles lands a hair below its bin edge
// in floating point; this nudge keeps the bin → directions → bin round trip exact.
const INDEX_NUDGE: f64 = 1e-7;

/// The bin of an arbitrary configuration (MERL's nearest-below lookup):
/// i = ⌊sqrt(θ_h/(π/2))·90⌋, j = ⌊θ_d/(π/2)·90⌋, k = ⌊φ_d/π·180⌋ with φ_d folded
/// into [0, π) by reciprocity; each clamped to its range.
pub fn bin_of(hd: HalfDiff) -> (usize, usize, usize) {
    let i = ((hd.theta_h_rad.max(0.0) / FRAC_PI_2).sqrt() * THETA_H_RES as f64 + INDEX_NUDGE)
        .floor()
        .clamp(0.0, (THETA_H_RES - 1) as f64) as usize;
    let j = (hd.theta_d_rad.max(0.0) / FRAC_PI_2 * THETA_D_RES as f64 + INDEX_NUDGE)
        .floor()
        .clamp(0.0, (THETA_D_RES - 1) as f64) as usize;
    let mut phi = hd.phi_d_rad;
    if phi < 0.0 {
        phi += PI;
    }
    let k = (phi / PI * PHI_D_RES as f64 + INDEX_NUDGE)
        .floor()
        .rem_euclid(PHI_D_RES as f64) as usize;
    (i, j, k.min(PHI_D_RES - 1))
}

/// The eight grid nodes around a configuration and their trilinear weights. MERL's
/// values sit at the lower edges of its bins (θ_h = (i/90)²·π/2, θ_d = j°, φ_d = k°),
/// so with continuous indices t = (sqrt(θ_h/(π/2))·90, θ_d/(π/2)·90, φ_d/π·180) the
/// neighbours are ⌊t⌋ and ⌊t⌋ + 1 with weights 1 − frac(t) and frac(t). θ_h and θ_d hold
/// their last node beyond it; φ_d is periodic in π (reciprocity), so node 180 is node 0.
pub fn trilinear_nodes(hd: HalfDiff) -> [(usize, f64); 8] {
    let axis = |t: f64, n: usize, periodic: bool| -> [(usize, f64); 2] {
        let t = t.max(0.0);
        let i0 = t.floor();
        let f = t - i0;
        let i0 = i0 as usize;
        if periodic {
            [(i0 % n, 1.0 - f), ((i0 + 1) % n, f)]
        } else if i0 >= n - 1 {
            [(n - 1, 1.0), (n - 1, 0.0)]
        } else {
            [(i0, 1.0 - f), (i0 + 1, f)]
        }
    };
    let mut phi = hd.phi_d_rad;
    if phi < 0.0 {
        phi += PI;
    }
    let ti = axis(
        (hd.theta_h_rad.max(0.0) / FRAC_PI_2).sqrt() * THETA_H_RES as f64,
        THETA_H_RES,
        false,
    );
    let tj = axis(
        hd.theta_d_rad / FRAC_PI_2 * THETA_D_RES as f64,
        THETA_D_RES,
        false,
    );
    let tk = axis(phi / PI * PHI_D_RES as f64, PHI_D_RES, true);
    let mut nodes = [(0usize, 0.0f64); 8];
    for (n, node) in nodes.iter_mut().enumerate() {
        let (i, wi) = ti[n >> 2];
        let (j, wj) = tj[(n >> 1) & 1];
        let (k, wk) = tk[n & 1];
        *node = (index(i, j, k), wi * wj * wk);
    }
    nodes
}

impl MerlBrdf {
    /// The measured BRDF at (l, v), interpolated trilinearly over the MERL grid
    /// ([`trilinear_nodes`]); unmeasured nodes are left out and the weights of the others
    /// renormalised, and a configuration with no measured node gives 0.
    pub fn eval_trilinear(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        let nodes = trilinear_nodes(HalfDiff::from_directions(dir_in, dir_out));
        std::array::from_fn(|c| {
            let (mut sum, mut weight) = (0.0, 0.0);
            for (idx, w) in nodes {
                if let Some(v) = self.value(c, idx)
                    && w > 0.0
                {
                    sum += w * v;
                    weight += w;
                }
            }
            if weight > 0.0 { sum / weight } else { 0.0 }
        })
    }

    /// Makes bins k and 180 − k of every (θ_h, θ_d) row equal, their mean (or the
    /// measured one). A lookup folds φ_d ∈ [−π, 0) onto φ_d + π, which assumes
    /// reciprocity; with isotropy (f(φ_d) = f(−φ_d)) that makes φ_d and π − φ_d the same
    /// configuration. A table filled from an evaluator that is not exactly reciprocal and
    /// mirror-symmetric (a measured model such as RGL's) otherwise jumps where a render
    /// crosses φ_d = 0: a straight seam along the plane of l and v.
    pub fn symmetrize(&mut self) {
        for block in &mut self.stored {
            for row in block.chunks_exact_mut(PHI_D_RES) {
                for k in 1..PHI_D_RES / 2 {
                    let (a, b) = (row[k], row[PHI_D_RES - k]);
                    let v = match (a >= 0.0, b >= 0.0) {
                        (true, true) => 0.5 * (a + b),
                        (true, false) => a,
                        (false, true) => b,
                        (false, false) => continue,
                    };
                    row[k] = v;
                    row[PHI_D_RES - k] = v;
                }
            }
        }
    }

    /// A measurement with every bin unmeasured.
    pub fn unmeasured() -> Self {
        MerlBrdf {
            stored: std::array::from_fn(|_| vec![UNMEASURED; SAMPLES]),
        }
    }

    /// Tabulates `f(l, v)` (BRDF in sr⁻¹, RGB) on the MERL grid. Bins whose l or v is
    /// at or below the horizon are written as unmeasured, as MERL does.
    pub fn tabulate(f: impl Fn(Vec3, Vec3) -> [f64; 3] + Sync) -> Self {
        use rayon::prelude::*;
        let mut merl = MerlBrdf::unmeasured();
        let dirs = BinDirections::new();
        let rows: Vec<Vec<[f64; 3]>> = (0..THETA_H_RES * THETA_D_RES)
            .into_par_iter()
            .map(|ij| {
                let (i, j) = (ij / THETA_D_RES, ij % THETA_D_RES);
                (0..PHI_D_RES)
                    .map(|k| {
                        let (l, v) = dirs.get(i, j, k);
                        if l.z <= 0.0 || v.z <= 0.0 {
                            return [UNMEASURED; 3];
                        }
                        let rho = f(l, v);
                        std::array::from_fn(|c| rho[c] / SCALE[c])
                    })
                    .collect()
            })
            .collect();
        for (ij, row) in rows.into_iter().enumerate() {
            for (k, value) in row.into_iter().enumerate() {
                let idx = ij * PHI_D_RES + k;
                for c in 0..3 {
                    merl.stored[c][idx] = value[c];
                }
            }
        }
        merl
    }

    /// Degrades a synthetic measurement the way real ones are degraded, reproducibly
    /// from `p.seed`: a fraction of measured bins becomes unmeasured, every value gets
    /// multiplicative Gaussian noise (one draw per channel), and a fraction of bins
    /// becomes outliers at 10× their value.
    pub fn perturb(&mut self, p: Perturbation) {
        let mut rng = crate::rng::SplitMix64::new(p.seed);
        for idx in 0..SAMPLES {
            let missing = rng.uniform() < p.missing;
            let outlier = rng.uniform() < p.outliers;
            let noise: [f64; 3] = std::array::from_fn(|_| rng.normal());
            for (c, block) in self.stored.iter_mut().enumerate() {
                let v = &mut block[idx];
                if *v < 0.0 {
                    continue;
                }
                *v = if missing {
                    UNMEASURED
                } else {
                    (*v * (1.0 + p.noise * noise[c])).max(0.0) * if outlier { 10.0 } else { 1.0 }
                };
            }
        }
    }

    /// Sets bin `idx` from BRDF values (sr⁻¹); a negative value marks the channel
    /// unmeasured.
    pub fn set(&mut self, idx: usize, rgb: [f64; 3]) {
        for (c, v) in rgb.into_iter().enumerate() {
            self.stored[c][idx] = if v < 0.0 { UNMEASURED } else { v / SCALE[c] };
        }
    }

    /// BRDF (sr⁻¹) of bin `idx`, channel `c`, or `None` when unmeasured.
    pub fn value(&self, c: usize, idx: usize) -> Option<f64> {
        let stored = self.stored[c][idx];
        (stored >= 0.0).then(|| stored * SCALE[c])
    }

    /// The measured BRDF at (l, v) by nearest-below bin lookup; unmeasured bins give 0.
    pub fn eval(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        let (i, j, k) = bin_of(HalfDiff::from_directions(dir_in, dir_out));
        let idx = index(i, j, k);
        std::array::from_fn(|c| self.value(c, idx).unwrap_or(0.0))
    }

    /// Reads a MERL file from any reader, streaming it through a fixed buffer.
    /// Errors: wrong dims, truncation, trailing bytes, NaN/inf, all-unmeasured channel.
    pub fn read(mut reader: impl Read) -> Result<Self> {
        let mut header = [0u8; 12];
        let got = read_full(&mut reader, &mut header)?;
        if got < header.len() {
            return Err(BrdfError::MerlTruncated {
                expected_bytes: FILE_BYTES,
                found_bytes: got as u64,
                channel: "header",
            });
        }
        let dim =
            |o: usize| i32::from_le_bytes([header[o], header[o + 1], header[o + 2], header[o + 3]]);
        let dims = (dim(0), dim(4), dim(8));
        if dims != (THETA_H_RES as i32, THETA_D_RES as i32, PHI_D_RES as i32) {
            return Err(BrdfError::MerlDims(dims.0, dims.1, dims.2));
        }
        let mut stored: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(SAMPLES));
        let mut buffer = vec![0u8; 8 * 8192];
        let mut consumed = 12u64;
        for (c, block) in stored.iter_mut().enumerate() {
            while block.len() < SAMPLES {
                let want = ((SAMPLES - block.len()) * 8).min(buffer.len());
                let got = read_full(&mut reader, &mut buffer[..want])?;
                let whole = got / 8 * 8;
                for chunk in buffer[..whole].chunks_exact(8) {
                    let value = f64::from_le_bytes(chunk.try_into().unwrap_or([0; 8]));
                    if !value.is_finite() {
                        let index = block.len();
                        let (i, j, k) = unindex(index);
                        return Err(BrdfError::MerlNonFinite {
                            value,
                            channel: CHANNEL_NAMES[c],
                            index,
                            i,
                            j,
                            k,
                            offset: consumed,
                        });
                    }
                    block.push(value);
                    consumed += 8;
                }
                if got < want {
                    return Err(BrdfError::MerlTruncated {
                        expected_bytes: FILE_BYTES,
                        found_bytes: consumed + (got - whole) as u64,
                        channel: CHANNEL_NAMES[c],
                    });
                }
            }
        }
        let mut probe = [0u8; 1];
        if read_full(&mut reader, &mut probe)? != 0 {
            return Err(BrdfError::MerlTrailing {
                expected_bytes: FILE_BYTES,
            });
        }
        for (c, block) in stored.iter().enumerate() {
            if !block.iter().any(|&v| v >= 0.0) {
                return Err(BrdfError::AllInvalid {
                    channel: CHANNEL_NAMES[c],
                });
            }
        }
        Ok(MerlBrdf { stored })
    }

    /// Writes the file bit-exactly (header, then R, G, B blocks).
    pub fn write(&self, mut writer: impl Write) -> Result<()> {
        let io = |e| BrdfError::io("writing a MERL file", e);
        let mut header = Vec::with_capacity(12);
        for d in [THETA_H_RES, THETA_D_RES, PHI_D_RES] {
            header.extend_from_slice(&(d as i32).to_le_bytes());
        }
        writer.write_all(&header).map_err(io)?;
        let mut buffer = Vec::with_capacity(8 * 8192);
        for block in &self.stored {
            for chunk in block.chunks(8192) {
                buffer.clear();
                for v in chunk {
                    buffer.extend_from_slice(&v.to_le_bytes());
                }
                writer.write_all(&buffer).map_err(io)?;
            }
        }
        writer.flush().map_err(io)
    }
}

/// Reads until `buf` is full or the reader ends; returns the bytes read.
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match reader.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(BrdfError::io("reading a MERL file", e)),
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    /// At a node the interpolation is the node's value; between nodes it is linear in
    /// the continuous indices (a table linear in them is reproduced exactly); across the
    /// φ_d fold it is continuous; unmeasured neighbours are skipped.
    #[test]
    fn trilinear_lookup_interpolates_the_grid() {
        // A table linear in (i, j) and periodic-linear-free in k: value = 1 + i + 2j.
        let mut m = MerlBrdf::unmeasured();
        for i in 0..THETA_H_RES {
            for j in 0..THETA_D_RES {
                for k in 0..PHI_D_RES {
                    let v = 1.0 + i as f64 + 2.0 * j as f64;
                    m.set(index(i, j, k), [v * SCALE[0], v * SCALE[1], v * SCALE[2]]);
                }
            }
        }
        let at = |m: &MerlBrdf, ti: f64, tj: f64, tk: f64| {
            let hd = HalfDiff {
                theta_h_rad: (ti / THETA_H_RES as f64).powi(2) * FRAC_PI_2,
                theta_d_rad: tj / THETA_D_RES as f64 * FRAC_PI_2,
                phi_d_rad: tk / PHI_D_RES as f64 * PI,
            };
            let (l, v) = hd.to_directions();
            m.eval_trilinear(l, v)[0] / SCALE[0]
        };
        for (ti, tj, tk) in [(10.0, 20.0, 30.0), (10.25, 20.5, 30.75), (40.6, 3.3, 179.5)] {
            let expected = 1.0 + ti + 2.0 * tj;
            let got = at(&m, ti, tj, tk);
            assert!(
                (got - expected).abs() < 1e-6 * expected,
                "{ti} {tj} {tk}: {got} vs {expected}"
            );
        }
        // Unmeasured neighbours are skipped, not read as zero.
        for k in 0..PHI_D_RES {
            m.set(index(11, 20, k), [-1.0; 3]);
        }
        let got = at(&m, 10.5, 20.0, 30.0);
        assert!((got - (1.0 + 10.0 + 40.0)).abs() < 1e-6 * got, "{got}");
        // φ_d wraps: a value that depends on k only is continuous across 179 → 0.
        let mut p = MerlBrdf::unmeasured();
        for idx in 0..SAMPLES {
            let (_, _, k) = unindex(idx);
            let v = if k == 0 {
                2.0
            } else if k == 179 {
                1.0
            } else {
                1.5
            };
            p.set(idx, [v * SCALE[0], v * SCALE[1], v * SCALE[2]]);
        }
        let hd = HalfDiff {
            theta_h_rad: 0.3,
            theta_d_rad: 0.4,
            phi_d_rad: 179.5 / 180.0 * PI,
        };
        let (l, v) = hd.to_directions();
        let mid = p.eval_trilinear(l, v)[0] / SCALE[0];
        assert!((mid - 1.5).abs() < 1e-6, "{mid}");
    }

    use super::*;

    fn bytes_of(m: &MerlBrdf) -> Vec<u8> {
        let mut out = Vec::new();
        m.write(&mut out).expect("write to memory");
        out
    }

    fn sample() -> MerlBrdf {
        MerlBrdf::tabulate(|l, v| {
            let h = (l + v).normalized();
            [0.1 + h.z, 0.2 * l.z, 0.05 + v.z * l.z]
        })
    }

    #[test]
    fn bin_directions_equal_to_directions_bit_for_bit() {
        let dirs = BinDirections::new();
        for idx in (0..SAMPLES).step_by(7) {
            let (i, j, k) = unindex(idx);
            let (l, v) = bin_angles(i, j, k).to_directions();
            let (l2, v2) = dirs.get(i, j, k);
            for (a, b) in [
                (l.x, l2.x),
                (l.y, l2.y),
                (l.z, l2.z),
                (v.x, v2.x),
                (v.y, v2.y),
                (v.z, v2.z),
            ] {
                assert_eq!(a.to_bits(), b.to_bits(), "bin ({i}, {j}, {k})");
            }
        }
    }

    #[test]
    fn bin_round_trip_is_exact() {
        for i in 0..THETA_H_RES {
            // θ_d = 0 (l = v) leaves φ_d undefined: every k of j = 0 is the same configuration.
            for j in (1..THETA_D_RES).step_by(7) {
                for k in (0..PHI_D_RES).step_by(11) {
                    let (l, v) = bin_angles(i, j, k).to_directions();
                    assert_eq!(
                        bin_of(HalfDiff::from_directions(l, v)),
                        (i, j, k),
                        "{i} {j} {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn write_read_is_bit_exact() {
        let m = sample();
        let bytes = bytes_of(&m);
        assert_eq!(bytes.len() as u64, FILE_BYTES);
        let back = MerlBrdf::read(bytes.as_slice()).expect("valid file");
        for c in 0..3 {
            assert!(
                m.stored[c]
                    .iter()
                    .zip(&back.stored[c])
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        assert_eq!(bytes_of(&back), bytes);
    }

    #[test]
    fn rejects_bad_files() {
        let bytes = bytes_of(&sample());
        let err = MerlBrdf::read(&bytes[..bytes.len() - 3]).expect_err("must be rejected");
        assert!(
            matches!(
                err,
                BrdfError::MerlTruncated {
                    channel: "blue",
                    ..
                }
            ),
            "{err}"
        );
        let err = MerlBrdf::read(&bytes[..5]).expect_err("must be rejected");
        assert!(
            matches!(
                err,
                BrdfError::MerlTruncated {
                    channel: "header",
                    ..
                }
            ),
            "{err}"
        );
        let mut long = bytes.clone();
        long.push(0);
        assert!(matches!(
            MerlBrdf::read(long.as_slice()),
            Err(BrdfError::MerlTrailing { .. })
        ));
        let mut dims = bytes.clone();
        dims[0] = 91;
        assert!(matches!(
            MerlBrdf::read(dims.as_slice()),
            Err(BrdfError::MerlDims(91, 90, 180))
        ));
        let mut nan = bytes.clone();
        let offset = 12 + 8 * (SAMPLES + index(3, 4, 5));
        nan[offset..offset + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        match MerlBrdf::read(nan.as_slice()) {
            Err(BrdfError::MerlNonFinite {
                channel,
                i,
                j,
                k,
                offset: at,
                ..
            }) => {
                assert_eq!((channel, i, j, k, at), ("green", 3, 4, 5, offset as u64));
            }
            other => panic!("expected a NaN error, got {other:?}"),
        }
        let invalid = bytes_of(&MerlBrdf::unmeasured());
        assert!(matches!(
            MerlBrdf::read(invalid.as_slice()),
            Err(BrdfError::AllInvalid { channel: "red" })
        ));
    }

    #[test]
    fn perturbation_is_reproducible_and_drops_the_asked_fraction() {
        let clean = sample();
        let p = Perturbation {
            missing: 0.3,
            noise: 0.05,
            outliers: 0.0,
            seed: 9,
        };
        let (mut a, mut b) = (clean.clone(), clean.clone());
        a.perturb(p);
        b.perturb(p);
        assert_eq!(a, b);
        let measured = clean.stored[0].iter().filter(|v| **v >= 0.0).count() as f64;
        let kept = a.stored[0].iter().filter(|v| **v >= 0.0).count() as f64;
        assert!((kept / measured - 0.7).abs() < 0.01, "{}", kept / measured);
    }

    #[test]
    fn below_horizon_bins_are_unmeasured() {
        let m = sample();
        let (l, v) = bin_angles(80, 80, 0).to_directions();
        assert!(l.z <= 0.0 || v.z <= 0.0);
        assert_eq!(m.value(0, index(80, 80, 0)), None);
        assert!(m.value(0, index(0, 0, 0)).is_some());
    }
}
