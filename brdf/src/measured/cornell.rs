//! pbrt's "irregular isotropic" measured-BRDF text (the Cornell Program of Computer
//! Graphics measurements distributed with pbrt's scenes): `#` comments, the number of
//! wavelengths n, the n wavelengths in nm, then rows of `theta_i phi_i theta_o phi_o`
//! (radians) followed by n BRDF values (sr⁻¹). Spectra become linear sRGB through
//! [`super::spectral`].

use crate::error::{BrdfError, Result};
use crate::text::{Sample, SampleSet};

use super::spectral::SpectrumToRgb;

const FORMAT: &str = "pbrt irregular isotropic";

fn bad(at: impl Into<String>, message: impl Into<String>) -> BrdfError {
    BrdfError::Malformed {
        format: FORMAT,
        at: at.into(),
        message: message.into(),
    }
}

/// Numbers with the line each came from, comments removed.
fn tokens(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().flat_map(|(n, line)| {
        line.split('#')
            .next()
            .unwrap_or("")
            .split_ascii_whitespace()
            .map(move |t| (n + 1, t))
    })
}

/// True when the text's first number is a plausible wavelength count followed by that
/// many increasing wavelengths in 300–1000 nm.
pub fn sniff(text: &str) -> bool {
    let mut it = tokens(text).map(|(_, t)| t.parse::<f64>());
    let Some(Ok(n)) = it.next() else { return false };
    if !((1.0..=1000.0).contains(&n) && n.fract() == 0.0) {
        return false;
    }
    let wl: Vec<f64> = it.take(n as usize).map_while(|r| r.ok()).collect();
    wl.len() == n as usize
        && wl.windows(2).all(|w| w[1] > w[0])
        && wl.iter().all(|l| (300.0..=1000.0).contains(l))
}

/// Parses the file: samples with RGB converted from the spectra.
pub fn parse(text: &str) -> Result<SampleSet> {
    let mut it = tokens(text);
    let mut number = |what: &str| -> Result<Option<(usize, f64)>> {
        match it.next() {
            None => Ok(None),
            Some((line, t)) => t
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(|v| Some((line, v)))
                .ok_or_else(|| {
                    bad(
                        format!("line {line}"),
                        format!("{t:?} is not a number ({what})"),
                    )
                }),
        }
    };
    let (line, n) =
        number("the wavelength count")?.ok_or_else(|| BrdfError::Empty("no data".into()))?;
    if !((1.0..=1000.0).contains(&n) && n.fract() == 0.0) {
        return Err(bad(
            format!("line {line}"),
            format!("wavelength count {n}; expected an integer in 1..=1000"),
        ));
    }
    let n = n as usize;
    let mut wavelengths = Vec::with_capacity(n);
    for k in 0..n {
        let (line, w) = number("a wavelength")?
            .ok_or_else(|| bad("end of file", format!("only {k} of {n} wavelengths")))?;
        if !(300.0..=1000.0).contains(&w) {
            return Err(bad(
                format!("line {line}"),
                format!("wavelength {w} nm is outside 300–1000 nm"),
            ));
        }
        wavelengths.push(w);
    }
    let conv = SpectrumToRgb::new(&wavelengths).ok_or_else(|| {
        bad(
            "the wavelength list",
            "wavelengths must increase and overlap 380–730 nm",
        )
    })?;
    let mut samples = Vec::new();
    let mut spectrum = vec![0.0f64; n];
    while let Some((line, theta_i)) = number("theta_i")? {
        let mut angles = [theta_i, 0.0, 0.0, 0.0];
        for (k, name) in ["phi_i", "theta_o", "phi_o"].iter().enumerate() {
            angles[k + 1] = number(name)?
                .ok_or_else(|| {
                    bad(
                        format!("line {line}"),
                        format!("the row ends before {name}"),
                    )
                })?
                .1;
        }
        for (k, slot) in spectrum.iter_mut().enumerate() {
            let (l, v) = number("a BRDF value")?.ok_or_else(|| {
                bad(
                    format!("line {line}"),
                    format!("the row has {k} of {n} spectral values"),
                )
            })?;
            if v < 0.0 {
                return Err(bad(format!("line {l}"), format!("negative BRDF value {v}")));
            }
            *slot = v;
        }
        for (k, name) in ["theta_i", "theta_o"].iter().enumerate() {
            let t = angles[2 * k];
            if !(0.0..=std::f64::consts::FRAC_PI_2 + 1e-6).contains(&t) {
                return Err(bad(
                    format!("line {line}"),
                    format!("{name} = {t} rad is outside [0, π/2]"),
                ));
            }
        }
        samples.push(Sample {
            theta_in_rad: angles[0],
            phi_in_rad: angles[1],
            theta_out_rad: angles[2],
            phi_out_rad: angles[3],
            rgb: conv.rgb(&spectrum),
        });
    }
    if samples.is_empty() {
        return Err(BrdfError::Empty(
            "the file has wavelengths but no sample rows".into(),
        ));
    }
    Ok(SampleSet { samples })
}

/// Writes samples in this format with `wavelengths` and one spectrum per sample (used
/// by tests to build fixtures).
pub fn write(
    out: &mut impl std::io::Write,
    wavelengths: &[f64],
    rows: &[([f64; 4], Vec<f64>)],
) -> std::io::Result<()> {
    writeln!(out, "# num wls\n{}\n# wls", wavelengths.len())?;
    let wl: Vec<String> = wavelengths.iter().map(|w| format!("{w}")).collect();
    writeln!(
        out,
        "{}\n# theta i, phi i, theta s, phi_s, spectral sample values",
        wl.join(" ")
    )?;
    for (angles, spectrum) in rows {
        let values: Vec<String> = angles
            .iter()
            .chain(spectrum)
            .map(|v| format!("{v:.6}"))
            .collect();
        writeln!(out, "{}", values.join(" "))?;
    }
    Ok(())
}
