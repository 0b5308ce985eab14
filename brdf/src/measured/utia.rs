//! UTIA BRDF database binaries (Filip & Vávra 2014, http://btf.utia.cas.cz): 3 planes
//! (R, G, B) × 288 incident × 288 outgoing directions of little-endian f64. A direction
//! index is 48·iθ + iφ with θ = 15°·iθ (iθ = 0..6) and φ = 7.5°·iφ (iφ = 0..48); value
//! (plane p, in i, out o) sits at p·288² + 288·i + o. The data are read as scattered
//! samples, so isotropy is assumed by the ISF projection, not checked.

use std::io::Write;

use crate::error::{BrdfError, Result};
use crate::text::{Sample, SampleSet};

const FORMAT: &str = "UTIA";
pub const N_THETA: usize = 6;
pub const N_PHI: usize = 48;
pub const N_DIR: usize = N_THETA * N_PHI;
/// 3 · 288 · 288 · 8.
pub const FILE_BYTES: usize = 3 * N_DIR * N_DIR * 8;

/// (θ, φ) in radians of direction index `d`.
pub fn direction(d: usize) -> (f64, f64) {
    let (it, ip) = (d / N_PHI, d % N_PHI);
    (
        (15.0 * it as f64).to_radians(),
        (7.5 * ip as f64).to_radians(),
    )
}

/// UTIA files have one exact size.
pub fn sniff(bytes: &[u8]) -> bool {
    bytes.len() == FILE_BYTES
}

pub fn parse(bytes: &[u8]) -> Result<SampleSet> {
    if bytes.len() != FILE_BYTES {
        return Err(BrdfError::Malformed {
            format: FORMAT,
            at: "the file size".into(),
            message: format!(
                "{} bytes; a UTIA file is exactly {FILE_BYTES} (3 × 288 × 288 f64)",
                bytes.len()
            ),
        });
    }
    let value = |plane: usize, i: usize, o: usize| -> Result<f64> {
        let k = plane * N_DIR * N_DIR + N_DIR * i + o;
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[8 * k..8 * k + 8]);
        let v = f64::from_le_bytes(b);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(BrdfError::Malformed {
                format: FORMAT,
                at: format!("value {k} (plane {plane}, in {i}, out {o}, byte {})", 8 * k),
                message: format!("{v} is not finite"),
            })
        }
    };
    let mut samples = Vec::with_capacity(N_DIR * N_DIR);
    for i in 0..N_DIR {
        let (ti, pi) = direction(i);
        for o in 0..N_DIR {
            let (to, po) = direction(o);
            samples.push(Sample {
                theta_in_rad: ti,
                phi_in_rad: pi,
                theta_out_rad: to,
                phi_out_rad: po,
                rgb: [value(0, i, o)?, value(1, i, o)?, value(2, i, o)?],
            });
        }
    }
    Ok(SampleSet { samples })
}

/// Writes a UTIA file from `f(θi, φi, θo, φo) → rgb` (fixtures).
pub fn write(
    out: &mut impl Write,
    f: impl Fn(f64, f64, f64, f64) -> [f64; 3],
) -> std::io::Result<()> {
    let mut planes = vec![0.0f64; 3 * N_DIR * N_DIR];
    for i in 0..N_DIR {
        let (ti, pi) = direction(i);
        for o in 0..N_DIR {
            let (to, po) = direction(o);
            let rgb = f(ti, pi, to, po);
            for p in 0..3 {
                planes[p * N_DIR * N_DIR + N_DIR * i + o] = rgb[p];
            }
        }
    }
    for v in planes {
        out.write_all(&v.to_le_bytes())?;
    }
    Ok(())
}
