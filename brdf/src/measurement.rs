//! A measurement of either supported kind, recognised from its content (not its
//! extension), with a summary for `specula inspect`.

use std::io::{BufReader, Read};
use std::path::Path;

use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;
use crate::merl::{self, MerlBrdf};
use crate::text::SampleSet;

/// A measured isotropic BRDF.
#[derive(Debug, Clone, PartialEq)]
pub enum Measurement {
    Merl(MerlBrdf),
    Samples(SampleSet),
}

/// The formats `Measurement::read` recognises.
pub const SUPPORTED_FORMATS: &str =
    "MERL .binary (header 90 90 180), text samples (theta_in phi_in theta_out phi_out r g b)";

impl Measurement {
    /// Reads a measurement, sniffing its format from the first bytes.
    pub fn read(reader: impl Read) -> Result<Self> {
        let mut reader = BufReader::with_capacity(1 << 16, reader);
        let head = std::io::BufRead::fill_buf(&mut reader)
            .map_err(|e| BrdfError::io("reading a measurement", e))?;
        if head.is_empty() {
            return Err(BrdfError::Empty("the file is empty".into()));
        }
        if looks_like_merl(head) {
            return Ok(Measurement::Merl(MerlBrdf::read(reader)?));
        }
        if looks_like_text(head) {
            return Ok(Measurement::Samples(SampleSet::read(reader)?));
        }
        Err(BrdfError::UnknownFormat(format!(
            "the content is neither of the supported formats: {SUPPORTED_FORMATS}"
        )))
    }

    /// Reads a measurement file.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path)
            .map_err(|e| BrdfError::io(format!("opening {}", path.display()), e))?;
        Self::read(file)
    }

    /// `merl_binary` or `text_samples`.
    pub fn format_name(&self) -> &'static str {
        match self {
            Measurement::Merl(_) => "merl_binary",
            Measurement::Samples(_) => "text_samples",
        }
    }

    /// Calls `f(l, v, rgb)` for every configuration; a negative channel is unmeasured.
    pub fn for_each_sample(&self, mut f: impl FnMut(Vec3, Vec3, [f64; 3])) {
        match self {
            Measurement::Merl(m) => {
                for idx in 0..merl::SAMPLES {
                    let (i, j, k) = merl::unindex(idx);
                    let (l, v) = merl::bin_angles(i, j, k).to_directions();
                    let rgb = std::array::from_fn(|c| m.value(c, idx).unwrap_or(-1.0));
                    f(l, v, rgb);
                }
            }
            Measurement::Samples(set) => {
                for s in &set.samples {
                    f(s.dir_in(), s.dir_out(), s.rgb);
                }
            }
        }
    }
}

// MERL starts with binary i32 dims, so NUL bytes appear in its first 12 bytes; text
// never holds NUL. A binary file with other dims is still read as MERL so that the user
// hears about the dims, not about an unknown format.
fn looks_like_merl(head: &[u8]) -> bool {
    head[..head.len().min(12)].contains(&0)
}

fn looks_like_text(head: &[u8]) -> bool {
    let sniff = &head[..head.len().min(4096)];
    sniff
        .iter()
        .all(|&b| b == b'\n' || b == b'\r' || b == b'\t' || (0x20..0x7f).contains(&b) || b >= 0x80)
        && sniff.iter().any(|b| b.is_ascii_digit() || *b == b'#')
        && !sniff.contains(&0)
}
