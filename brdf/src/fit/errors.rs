//! The SPEC §7 errors of a fitted model against its data: E₂ and E∞ over cluster
//! medians and over raw samples, and a stored material's errors re-measured.

use super::*;

/// SPEC §7 errors of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    pub e2: f64,
    pub einf: f64,
    pub e2_raw: f64,
    pub einf_raw: f64,
    pub relative_linf: f64,
}

/// E₂ = mean (σ − σ̂)²/mean σ², E∞ = max (σ − σ̂)²/mean σ², over cluster medians and
/// over raw samples; plus max|σ − σ̂|/max σ over the medians.
pub fn channel_errors(
    ch: &ChannelData,
    exact_grid: bool,
    sigma: &(dyn Fn(f64, f64) -> f64 + Sync),
) -> Errors {
    let predicted: Vec<f64> = ch.clusters.par_iter().map(|k| sigma(k.r, k.s)).collect();
    // The ratios are scale-free: work in units of the largest |σ| so that squares of
    // huge (but finite) measurements cannot overflow.
    let unit = ch
        .clusters
        .iter()
        .map(|k| k.sigma.abs())
        .chain(ch.raw.sigma.iter().map(|v| v.abs()))
        .fold(0.0f64, f64::max);
    let unit = if unit > 0.0 && unit.is_finite() {
        1.0 / unit
    } else {
        1.0
    };
    let ratio = |sum_sq: f64, max_sq: f64, norm: f64, n: usize| -> (f64, f64) {
        if norm <= 0.0 {
            return (
                if sum_sq > 0.0 { f64::INFINITY } else { 0.0 },
                if max_sq > 0.0 { f64::INFINITY } else { 0.0 },
            );
        }
        (sum_sq / n as f64 / norm, max_sq / norm)
    };
    let (mut sum_sq, mut max_sq, mut sum_ref, mut max_abs, mut max_ref) =
        (0.0, 0.0f64, 0.0, 0.0f64, 0.0f64);
    for (k, p) in ch.clusters.iter().zip(&predicted) {
        let (v, d) = (k.sigma * unit, (k.sigma - p) * unit);
        sum_sq += d * d;
        max_sq = max_sq.max(d * d);
        sum_ref += v * v;
        max_abs = max_abs.max(d.abs());
        max_ref = max_ref.max(v.abs());
    }
    let n = ch.clusters.len().max(1);
    let (e2, einf) = ratio(sum_sq, max_sq, sum_ref / n as f64, n);
    let raw_pred: Vec<f64> = if exact_grid {
        ch.raw
            .cluster
            .iter()
            .map(|&id| predicted[id as usize])
            .collect()
    } else {
        ch.raw
            .r
            .par_iter()
            .zip(&ch.raw.s)
            .map(|(&r, &s)| sigma(r, s))
            .collect()
    };
    let (mut rs, mut rm, mut rr) = (0.0, 0.0f64, 0.0);
    for (v, p) in ch.raw.sigma.iter().zip(&raw_pred) {
        let (v, d) = (v * unit, (v - p) * unit);
        rs += d * d;
        rm = rm.max(d * d);
        rr += v * v;
    }
    let nr = ch.raw.sigma.len().max(1);
    let (e2_raw, einf_raw) = ratio(rs, rm, rr / nr as f64, nr);
    let relative_linf = if max_ref > 0.0 {
        max_abs / max_ref
    } else if max_abs > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    Errors {
        e2,
        einf,
        e2_raw,
        einf_raw,
        relative_linf,
    }
}

pub(super) fn median_spread(ch: &ChannelData, scale: f64) -> f64 {
    if ch.clusters.is_empty() || scale <= 0.0 {
        return 0.0;
    }
    let mut spreads: Vec<f64> = ch.clusters.iter().map(|k| k.spread / scale).collect();
    spreads.sort_by(f64::total_cmp);
    spreads[spreads.len() / 2]
}

/// Fills in the SPEC §7 errors and the coefficient counts of every channel of the model
/// a fit returns, corrections included (channels in parallel); the time goes to the
/// report stage.
pub(super) fn measure_errors(data: &IsfData, out: &mut FitOutput) {
    let started = Instant::now();
    let model = &out.model;
    let errors: Vec<Errors> = (0..3)
        .into_par_iter()
        .map(|c| {
            let sigma = |r: f64, s: f64| model.channel_sigma(c, r, s);
            channel_errors(&data.channels[c], data.exact_grid, &sigma)
        })
        .collect();
    for (c, errs) in errors.into_iter().enumerate() {
        let ch = &mut out.report.channels[c];
        (ch.e2, ch.einf, ch.e2_raw, ch.einf_raw, ch.relative_linf) = (
            errs.e2,
            errs.einf,
            errs.e2_raw,
            errs.einf_raw,
            errs.relative_linf,
        );
        ch.coefficients = out.model.coefficient_count(c) as u32;
    }
    out.report.coefficients = out.report.channels.iter().map(|c| c.coefficients).sum();
    out.report.stages.report_ms += started.elapsed().as_secs_f64() * 1e3;
}

/// The errors of SPEC §7 of any ISF model (an edited one included) against a
/// measurement, per channel: what a stored edit reports in place of its fit's errors.
pub fn model_errors(model: &IsfModel, m: &Measurement) -> Result<Vec<proto::ChannelErrors>> {
    let data = IsfData::from_measurement(m, ClusterSettings::default())?;
    let samples = ElogSamples::from_measurement(m);
    let (elog, floor) = (samples.elog_of_model(model), samples.floor());
    Ok((0..3)
        .into_par_iter()
        .map(|c| {
            let e = channel_errors(&data.channels[c], data.exact_grid, &|r, s| {
                model.channel_sigma(c, r, s)
            });
            proto::ChannelErrors {
                channel: proto::Channel::ALL[c],
                e2: e.e2,
                einf: e.einf,
                e2_raw: e.e2_raw,
                einf_raw: e.einf_raw,
                elog: Some(elog.channels[c]),
                elog_floor: Some(floor.channels[c]),
            }
        })
        .collect())
}

/// `doc` with its errors measured again against `m`: SPEC §7 and Elog per channel for
/// an ISF document ([`model_errors`]), the raw-sample errors and Elog for an analytic
/// one ([`crate::analytic_fit::analytic_errors`]). What an edited document reports, and
/// what a document stored before Elog existed is measured with.
pub fn remeasure(doc: &mut proto::MaterialDocument, m: &Measurement) -> Result<()> {
    match doc {
        proto::MaterialDocument::Isf(d) => {
            let model = IsfModel::from_material(d)?;
            d.provenance.errors = model_errors(&model, m)?;
        }
        proto::MaterialDocument::Analytic(a) => {
            let terms = crate::analytic_fit::models_of(a)?;
            a.provenance.errors = crate::analytic_fit::analytic_errors(&terms, m)?;
        }
    }
    Ok(())
}
