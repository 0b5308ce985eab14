//! ASTM E1392 BRDF exports (`.astm`, as commercial goniophotometers and Disney's BRDF
//! Explorer write them): header lines `KEY value…` (at least `NUM_POINTS n` and `VARS`
//! naming the comma-separated columns, here `theta_i,phi_i,theta_s,phi_s,R,G,B` in
//! radians and sr⁻¹, in any order), then n comma-separated rows.

use std::io::Write;

use crate::error::{BrdfError, Result};
use crate::text::{Sample, SampleSet};

const FORMAT: &str = "ASTM E1392";

fn bad(at: impl Into<String>, message: impl Into<String>) -> BrdfError {
    BrdfError::Malformed {
        format: FORMAT,
        at: at.into(),
        message: message.into(),
    }
}

const COLUMNS: [&str; 7] = ["theta_i", "phi_i", "theta_s", "phi_s", "r", "g", "b"];

/// True when a header line names `NUM_POINTS` or `VARS`.
pub fn sniff(text: &str) -> bool {
    text.lines()
        .take(64)
        .any(|l| l.trim_start().starts_with("NUM_POINTS") || l.trim_start().starts_with("VARS"))
}

pub fn parse(text: &str) -> Result<SampleSet> {
    let mut num_points: Option<usize> = None;
    // Where each needed column is, and how many columns VARS names.
    let mut columns: Option<([usize; 7], usize)> = None;
    let mut samples = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line_no = n + 1;
        let at = format!("line {line_no}");
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let starts_numeric =
            line.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+' || c == '.');
        if !starts_numeric {
            let (key, value) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
            match key {
                "NUM_POINTS" => {
                    num_points =
                        Some(value.trim().parse().map_err(|_| {
                            bad(&at, format!("NUM_POINTS {value:?} is not a count"))
                        })?);
                }
                "VARS" => {
                    let names: Vec<String> = value
                        .split(',')
                        .map(|v| v.trim().to_ascii_lowercase())
                        .collect();
                    let mut idx = [0usize; 7];
                    for (k, want) in COLUMNS.iter().enumerate() {
                        idx[k] = names.iter().position(|n| n == want).ok_or_else(|| {
                            bad(
                                &at,
                                format!("VARS lacks {want} (needs {})", COLUMNS.join(",")),
                            )
                        })?;
                    }
                    columns = Some((idx, names.len()));
                }
                // Other header keys (SOURCE, FORMAT, …) are descriptive.
                _ => {}
            }
            continue;
        }
        let (idx, named) = columns.ok_or_else(|| bad(&at, "a data row before the VARS header"))?;
        // A row has the columns VARS names, no fewer and no more (a row of a million
        // columns is refused after VARS + 1 of them, unread beyond).
        let fields: Vec<&str> = line.split(',').map(str::trim).take(named + 1).collect();
        if fields.len() != named {
            let got = if fields.len() > named {
                format!("more than {named}")
            } else {
                fields.len().to_string()
            };
            return Err(bad(&at, format!("{got} columns; VARS names {named}")));
        }
        let mut v = [0.0f64; 7];
        for (k, &col) in idx.iter().enumerate() {
            v[k] = fields[col]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    bad(
                        &at,
                        format!("{} = {:?} is not a finite number", COLUMNS[k], fields[col]),
                    )
                })?;
        }
        for (k, name) in [(0, "theta_i"), (2, "theta_s")] {
            if !(0.0..=std::f64::consts::FRAC_PI_2 + 1e-6).contains(&v[k]) {
                return Err(bad(
                    &at,
                    format!("{name} = {} rad is outside [0, π/2]", v[k]),
                ));
            }
        }
        samples.push(Sample {
            theta_in_rad: v[0],
            phi_in_rad: v[1],
            theta_out_rad: v[2],
            phi_out_rad: v[3],
            rgb: [v[4], v[5], v[6]],
        });
    }
    let expected = num_points.ok_or_else(|| bad("the header", "no NUM_POINTS line"))?;
    if samples.len() != expected {
        return Err(bad(
            "end of file",
            format!(
                "NUM_POINTS says {expected} rows, the file has {}",
                samples.len()
            ),
        ));
    }
    if samples.is_empty() {
        return Err(BrdfError::Empty("NUM_POINTS is 0".into()));
    }
    Ok(SampleSet { samples })
}

pub fn write(out: &mut impl Write, set: &SampleSet) -> std::io::Result<()> {
    writeln!(out, "SOURCE specula")?;
    writeln!(out, "NUM_POINTS {}", set.samples.len())?;
    writeln!(out, "VARS theta_i,phi_i,theta_s,phi_s,R,G,B")?;
    for s in &set.samples {
        writeln!(
            out,
            "{},{},{},{},{},{},{}",
            s.theta_in_rad,
            s.phi_in_rad,
            s.theta_out_rad,
            s.phi_out_rad,
            s.rgb[0],
            s.rgb[1],
            s.rgb[2]
        )?;
    }
    Ok(())
}
