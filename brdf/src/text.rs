//! The plain-text sample format: one sample a line, `theta_in phi_in theta_out phi_out
//! r g b` (radians; BRDF in sr⁻¹), `#` starts a comment, blank lines are ignored. A
//! negative channel value means "not measured" for that channel.

use std::f64::consts::FRAC_PI_2;
use std::io::{BufRead, Write};

use crate::error::{BrdfError, CHANNEL_NAMES, Result};
use crate::geometry::Vec3;

/// One scattered sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub theta_in_rad: f64,
    pub phi_in_rad: f64,
    pub theta_out_rad: f64,
    pub phi_out_rad: f64,
    /// BRDF in sr⁻¹; negative = unmeasured.
    pub rgb: [f64; 3],
}

impl Sample {
    pub fn dir_in(&self) -> Vec3 {
        Vec3::from_spherical(self.theta_in_rad, self.phi_in_rad)
    }
    pub fn dir_out(&self) -> Vec3 {
        Vec3::from_spherical(self.theta_out_rad, self.phi_out_rad)
    }
}

/// Scattered samples, as read from the text format.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SampleSet {
    pub samples: Vec<Sample>,
}

const FIELD_NAMES: [&str; 7] = ["theta_in", "phi_in", "theta_out", "phi_out", "r", "g", "b"];
// θ may sit a hair past π/2 after a round trip through text.
const THETA_SLACK: f64 = 1e-9;

impl SampleSet {
    /// Parses the text format line by line.
    pub fn read(reader: impl BufRead) -> Result<Self> {
        let mut samples = Vec::new();
        for (n, line) in reader.lines().enumerate() {
            let line_no = n + 1;
            let line = line.map_err(|e| match e.kind() {
                std::io::ErrorKind::InvalidData => BrdfError::TextSyntax {
                    line: line_no,
                    message: "not valid UTF-8 text".into(),
                },
                _ => BrdfError::io("reading text samples", e),
            })?;
            let content = line.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let mut values = [0.0f64; 7];
            let mut fields = content.split_ascii_whitespace();
            for (slot, name) in values.iter_mut().zip(FIELD_NAMES) {
                let field = fields.next().ok_or_else(|| BrdfError::TextSyntax {
                    line: line_no,
                    message: format!("expected 7 fields (theta_in phi_in theta_out phi_out r g b), missing {name}"),
                })?;
                *slot = field.parse::<f64>().map_err(|_| BrdfError::TextSyntax {
                    line: line_no,
                    message: format!("{name} is not a number: {field:?}"),
                })?;
                if !slot.is_finite() {
                    return Err(BrdfError::TextSyntax {
                        line: line_no,
                        message: format!("{name} is not finite: {field:?}"),
                    });
                }
            }
            if fields.next().is_some() {
                return Err(BrdfError::TextSyntax {
                    line: line_no,
                    message: "more than 7 fields".into(),
                });
            }
            for (value, name) in [(values[0], "theta_in"), (values[2], "theta_out")] {
                if !(-THETA_SLACK..=FRAC_PI_2 + THETA_SLACK).contains(&value) {
                    return Err(BrdfError::TextSyntax {
                        line: line_no,
                        message: format!("{name} = {value} rad is outside [0, pi/2]"),
                    });
                }
            }
            samples.push(Sample {
                theta_in_rad: values[0].clamp(0.0, FRAC_PI_2),
                phi_in_rad: values[1],
                theta_out_rad: values[2].clamp(0.0, FRAC_PI_2),
                phi_out_rad: values[3],
                rgb: [values[4], values[5], values[6]],
            });
        }
        if samples.is_empty() {
            return Err(BrdfError::Empty(
                "the text file holds no sample line".into(),
            ));
        }
        for c in 0..3 {
            if !samples.iter().any(|s| s.rgb[c] >= 0.0) {
                return Err(BrdfError::AllInvalid {
                    channel: CHANNEL_NAMES[c],
                });
            }
        }
        Ok(SampleSet { samples })
    }

    /// Writes the text format with full `f64` precision (round-trips exactly).
    pub fn write(&self, mut writer: impl Write) -> Result<()> {
        let io = |e| BrdfError::io("writing text samples", e);
        writeln!(
            writer,
            "# theta_in phi_in theta_out phi_out r g b (radians, sr^-1; negative = unmeasured)"
        )
        .map_err(io)?;
        for s in &self.samples {
            writeln!(
                writer,
                "{:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                s.theta_in_rad,
                s.phi_in_rad,
                s.theta_out_rad,
                s.phi_out_rad,
                s.rgb[0],
                s.rgb[1],
                s.rgb[2]
            )
            .map_err(io)?;
        }
        writer.flush().map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let set = SampleSet {
            samples: vec![
                Sample {
                    theta_in_rad: 0.1,
                    phi_in_rad: 0.0,
                    theta_out_rad: 0.3,
                    phi_out_rad: 3.0,
                    rgb: [0.1, 0.2, 1.0 / 3.0],
                },
                Sample {
                    theta_in_rad: 1.2,
                    phi_in_rad: -1.0,
                    theta_out_rad: FRAC_PI_2,
                    phi_out_rad: 0.5,
                    rgb: [-1.0, 2.0, 1e-300],
                },
            ],
        };
        let mut out = Vec::new();
        set.write(&mut out).expect("write");
        assert_eq!(SampleSet::read(out.as_slice()).expect("read"), set);
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            ("# c\n0.1 0 0.2 0 1 1 1\n0.1 0 0.2 0 1 1\n", 3, "missing b"),
            ("0.1 0 0.2 0 1 x 1\n", 1, "g is not a number"),
            ("0.1 0 0.2 0 1 NaN 1\n", 1, "not finite"),
            ("0.1 0 2.2 0 1 1 1\n", 1, "outside"),
            ("0.1 0 0.2 0 1 1 1 1\n", 1, "more than 7"),
        ];
        for (text, line, needle) in cases {
            match SampleSet::read(text.as_bytes()) {
                Err(BrdfError::TextSyntax { line: l, message }) => {
                    assert_eq!(l, line, "{text}");
                    assert!(message.contains(needle), "{message}");
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        assert!(matches!(
            SampleSet::read("# only\n".as_bytes()),
            Err(BrdfError::Empty(_))
        ));
        assert!(matches!(
            SampleSet::read("0.1 0 0.2 0 1 -1 1\n".as_bytes()),
            Err(BrdfError::AllInvalid { channel: "green" })
        ));
    }
}
