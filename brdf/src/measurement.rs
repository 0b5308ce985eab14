//! A measurement of either supported kind, recognised from its content (not its
//! extension), with a summary for `specula inspect`.

use std::io::Read;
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
pub const SUPPORTED_FORMATS: &str = crate::measured::SUPPORTED;

impl Measurement {
    /// Reads a measurement of any supported format (`crate::measured`), sniffing it from
    /// its content.
    pub fn read(mut reader: impl Read) -> Result<Self> {
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .map_err(|e| BrdfError::io("reading a measurement", e))?;
        Ok(crate::measured::read(&bytes, Default::default())?.data)
    }

    /// Reads a measurement file.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path)
            .map_err(|e| BrdfError::io(format!("opening {}", path.display()), e))?;
        Self::read(file)
    }

    /// `merl_binary` (a MERL grid) or `text_samples` (scattered samples): the data's
    /// shape. The file's format is `crate::measured::Measured::format`.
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
                let dirs = merl::BinDirections::new();
                for idx in 0..merl::SAMPLES {
                    let (l, v) = dirs.of_index(idx);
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
