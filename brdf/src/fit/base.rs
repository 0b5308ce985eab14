//! The curves form's Lambertian base: whether each channel's lobe goes over a base
//! ρ_d·t, decided first on the axis data (`BaseChoice`) and, where that leaves it open, by
//! fitting both variants and keeping the one that renders better.

use super::*;
use crate::fidelity::Elog;

/// The curves form. Under the render objective each channel is either a lobe alone or
/// a lobe over a Lambertian base (`objective::diffuse_estimate`, refined on the raw
/// samples): a lobe alone is rank one in (u, s) and cannot hold both a diffuse floor and
/// a highlight, while a material without a diffuse part loses nothing by going without.
/// The axis data decide first (`BaseChoice::of`): a channel whose axis product renders
/// clearly better one way is fitted that way only, and the others both ways, keeping the
/// variant that renders better (`Elog` on `select`; channels are independent, Elog² being
/// a mean over them). All channels of one variant share one fit, so a material whose
/// channels are all decided takes one fit, not two. The note says which channels have a
/// base.
pub(super) fn fit_curves(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    select: &ElogSamples,
    opts: &FitOptions,
    observer: &dyn FitObserver,
) -> Result<(FitOutput, Option<String>)> {
    const NO_BASE: [f64; 3] = [0.0; 3];
    let estimate: [f64; 3] =
        std::array::from_fn(|c| objective::diffuse_estimate(&data.channels[c]));
    let Some(scorers) =
        scorers.filter(|_| opts.diffuse_base && estimate.iter().any(|&kd| kd > 0.0))
    else {
        return Ok((fit_form(data, scorers, opts, observer, NO_BASE)?, None));
    };
    let choice: [BaseChoice; 3] =
        std::array::from_fn(|c| BaseChoice::of(&data.channels[c], &scorers[c], estimate[c]));
    // Variant "plain": a base only where the axis data call for one; variant "based": a
    // base wherever one may help. They differ only in the undecided channels.
    let plain: [f64; 3] = std::array::from_fn(|c| {
        if choice[c] == BaseChoice::Base {
            estimate[c]
        } else {
            0.0
        }
    });
    let based: [f64; 3] = std::array::from_fn(|c| {
        if choice[c] == BaseChoice::LobeAlone {
            0.0
        } else {
            estimate[c]
        }
    });
    if plain == based {
        return fit_decided(data, scorers, opts, observer, plain);
    }
    // The two fits are independent: run side by side, each in parallel inside. The
    // second fits only the channels where the variants differ (those the axis data left
    // open): the others would come out exactly as in the first.
    let open: [bool; 3] = std::array::from_fn(|c| plain[c] != based[c]);
    let (first, second) = rayon::join(
        || fit_form(data, Some(scorers), opts, observer, plain),
        || fit_form_channels(data, Some(scorers), opts, observer, based, open),
    );
    let (first, second) = match (first, second) {
        (Ok(l), Ok(b)) => (l, b),
        (Ok(l), Err(_)) => return Ok((l, None)),
        (Err(_), Ok(b)) => {
            return Ok((
                b,
                Some("curves over a diffuse base: the lobes alone did not fit".into()),
            ));
        }
        (Err(e), Err(_)) => return Err(e),
    };
    let variants = Variants {
        choice,
        plain,
        based,
        open,
    };
    let (out, note) = variants.keep_better(select, first, second);
    Ok((out, Some(note)))
}

/// The channels with a base under `kd`, by name.
fn with_base(kd: &[f64; 3]) -> Vec<&'static str> {
    (0..3)
        .filter(|&c| kd[c] > 0.0)
        .map(|c| proto::Channel::ALL[c].name())
        .collect()
}

/// Every channel decided on the axis data: one fit with base `plain`, or lobes alone
/// when the based curves do not fit.
fn fit_decided(
    data: &IsfData,
    scorers: &[ChannelScorer],
    opts: &FitOptions,
    observer: &dyn FitObserver,
    plain: [f64; 3],
) -> Result<(FitOutput, Option<String>)> {
    const NO_BASE: [f64; 3] = [0.0; 3];
    match fit_form(data, Some(scorers), opts, observer, plain) {
        Ok(out) => {
            let names = with_base(&plain);
            let note = if names.is_empty() {
                "lobes alone: on the axis data, a diffuse base would not render better in any channel"
                    .to_string()
            } else {
                format!(
                    "curves over a diffuse base in {} (chosen on the axis data)",
                    names.join(", ")
                )
            };
            Ok((out, Some(note)))
        }
        Err(_) if plain != NO_BASE => Ok((
            fit_form(data, Some(scorers), opts, observer, NO_BASE)?,
            Some("lobes alone: the curves over a diffuse base did not fit".into()),
        )),
        Err(e) => Err(e),
    }
}

/// The two variants of a curves fit: the axis data's choice per channel, the bases of
/// the "plain" and "based" variants, and the channels where they differ.
struct Variants {
    choice: [BaseChoice; 3],
    plain: [f64; 3],
    based: [f64; 3],
    open: [bool; 3],
}

impl Variants {
    /// Per open channel, the variant that renders better (Elog on the selection
    /// samples), merged into the first fit; and the note that says which was kept.
    fn keep_better(
        &self,
        select: &ElogSamples,
        first: FitOutput,
        second: FitOutput,
    ) -> (FitOutput, String) {
        let el = select.elog_of_model(&first.model);
        // The second variant's channels that were not open are the first's.
        let fitted = select.elog_of_model(&second.model);
        let eb = Elog::from_channels(std::array::from_fn(|c| {
            if self.open[c] {
                fitted.channels[c]
            } else {
                el.channels[c]
            }
        }));
        let take: [bool; 3] = std::array::from_fn(|c| {
            self.choice[c] == BaseChoice::Either && eb.channels[c] < el.channels[c]
        });
        let mut out = first;
        for c in (0..3).filter(|&c| take[c]) {
            out.model.channels[c] = second.model.channels[c].clone();
            out.report.channels[c] = second.report.channels[c].clone();
            out.curve_linf[c] = second.curve_linf[c];
        }
        out.report.coefficients = out.report.channels.iter().map(|c| c.coefficients).sum();
        out.report.lp_solves += second.report.lp_solves;
        out.report.stages.fit_ms += second.report.stages.fit_ms;
        out.report.stages.select_ms += second.report.stages.select_ms;
        out.report.stages.report_ms += second.report.stages.report_ms;
        if second.report.stopped_because == StopReason::Cancelled {
            out.report.stopped_because = StopReason::Cancelled;
        }
        let kept: [f64; 3] = std::array::from_fn(|c| {
            if take[c] {
                self.based[c]
            } else {
                self.plain[c]
            }
        });
        let names = with_base(&kept);
        // Channels are scored apart, so the kept mix's Elog follows from theirs.
        let kept_elog = Elog::from_channels(std::array::from_fn(|c| {
            if take[c] {
                eb.channels[c]
            } else {
                el.channels[c]
            }
        }));
        let note = if names.is_empty() {
            format!(
                "lobes alone (Elog {:.4}) render better than lobes over a diffuse base (Elog {:.4})",
                el.overall, eb.overall
            )
        } else {
            format!(
                "curves over a diffuse base in {} (Elog {:.4}; {:.4} without it in the channels the axis data left open)",
                names.join(", "),
                kept_elog.overall,
                el.overall
            )
        };
        (out, note)
    }
}

/// Whether a channel's curves go over a Lambertian base, as the axis data suggest
/// (`axis_product_score`: the curves form read off the axes, with and
/// without the base, scored by `Elog` on the selection samples). Measured on the
/// fidelity suite (docs/benchmarks.md): where the base's axis product was worse by more
/// than 5 %, the fitted base was worse too (by 2–3×, paper); where it was better by 4× or
/// more, the fitted base was better by 3× or more (plastics, GGX with a diffuse term);
/// between the two, either may win, and both are fitted, unless the base is too faint
/// to matter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BaseChoice {
    LobeAlone,
    Base,
    Either,
}

impl BaseChoice {
    /// Above this ratio of the two axis scores (RMS, base over none) the base is left out.
    const WORSE: f64 = 1.05;
    /// Below this ratio the lobe alone is not fitted.
    const BETTER: f64 = 0.25;
    /// A base whose largest effect on ln(1 + ρ cosθ_i) is below this share of the axis
    /// product's RMS error is left out (the colour-changing coating: ρ_d ≈ 1e-3 sr⁻¹
    /// under an error of 0.08, and the fitted base changed Elog by 0.3 %).
    const NEGLIGIBLE: f64 = 0.05;

    fn of(ch: &ChannelData, scorer: &ChannelScorer, diffuse_per_sr: f64) -> BaseChoice {
        if diffuse_per_sr <= 0.0 {
            return BaseChoice::LobeAlone;
        }
        let without = axis_product_score(ch, scorer, 0.0).sqrt();
        // ln(1 + ρ_d·t·cosθ_i) ≤ ln(1 + ρ_d): a base that cannot move any sample's log
        // by a twentieth of the error already there cannot change what renders better.
        if without.is_finite() && diffuse_per_sr.ln_1p() < Self::NEGLIGIBLE * without {
            return BaseChoice::LobeAlone;
        }
        let with = axis_product_score(ch, scorer, diffuse_per_sr).sqrt();
        match (without.is_finite(), with.is_finite()) {
            (true, false) => BaseChoice::LobeAlone,
            (false, true) => BaseChoice::Base,
            (false, false) => BaseChoice::Either,
            (true, true) if with > Self::WORSE * without => BaseChoice::LobeAlone,
            (true, true) if with < Self::BETTER * without => BaseChoice::Base,
            (true, true) => BaseChoice::Either,
        }
    }
}

/// The curves form read straight off the data: the lobe σ̂ = σ_s(s)·σ_r(u)/σ(0, 0) with
/// σ_r and σ_s the axis clusters less the base ρ_d·t, linearly interpolated (no rational
/// fit), over the base, scored on `scorer` (mean square, as `mean_sq`). What a curves fit
/// over the base `diffuse_per_sr` can reach before it refines on the raw samples; it
/// decides cheaply whether a variant is worth fitting at all.
fn axis_product_score(ch: &ChannelData, scorer: &ChannelScorer, diffuse_per_sr: f64) -> f64 {
    let lobe = |id: u32| {
        let cl = &ch.clusters[id as usize];
        (cl.sigma - diffuse_sigma(diffuse_per_sr, cl.r, cl.s)).max(0.0)
    };
    let axis = |ids: &[u32], coord: &dyn Fn(usize) -> f64| {
        let mut pts: Vec<(f64, f64)> = ids
            .iter()
            .map(|&id| (coord(id as usize), lobe(id)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let r_axis = axis(&ch.r_axis, &|id| ch.clusters[id].r);
    let s_axis = axis(&ch.s_axis, &|id| ch.clusters[id].s);
    let sigma00 = lobe_sigma00(ch, diffuse_per_sr).unwrap_or(0.0);
    if r_axis.len() < 2 || s_axis.len() < 2 || sigma00 <= 0.0 {
        return f64::INFINITY;
    }
    let at = |pts: &[(f64, f64)], x: f64| -> f64 {
        let i = pts.partition_point(|p| p.0 < x);
        match i {
            0 => pts[0].1,
            i if i == pts.len() => pts[i - 1].1,
            i => {
                let ((x0, y0), (x1, y1)) = (pts[i - 1], pts[i]);
                if x1 > x0 {
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
                } else {
                    y1
                }
            }
        }
    };
    let a: Vec<f64> = scorer.u.iter().map(|&u| at(&r_axis, u)).collect();
    let b: Vec<f64> = scorer.s.iter().map(|&s| at(&s_axis, s)).collect();
    scorer.mean_sq_over(&|k| a[k] * b[k] / sigma00, diffuse_per_sr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::Basis;
    use crate::merl::MerlBrdf;
    use crate::model::Rational1;

    /// Per channel: the clusters and the selection scorer of a curves material.
    fn channels_of(model: &IsfModel) -> (IsfData, Vec<ChannelScorer>) {
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval_brdf(l, v)));
        let data = IsfData::from_measurement(&m, ClusterSettings::default()).expect("clusters");
        let select = ElogSamples::from_measurement(&m).subsample_of(SELECTION_SAMPLES, 1);
        let scorers = (0..3)
            .map(|c| ChannelScorer::new(&select, c, model.epsilon))
            .collect();
        (data, scorers)
    }

    fn curves(r_den: f64, s_den: f64, diffuse_per_sr: f64) -> IsfModel {
        let curve = |den: f64| Rational1 {
            basis: Basis::Monomial,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0, den],
            kappa: 1.0,
        };
        let channel = ChannelSigma::Curves {
            sigma00: 0.5,
            r_curve: curve(r_den),
            s_curve: curve(s_den),
            diffuse_per_sr,
        };
        IsfModel::new(
            Form::Curves,
            Basis::Monomial,
            0.01,
            [channel.clone(), channel.clone(), channel],
        )
    }

    /// Channel `c`'s base estimate, the RMS axis scores without and with it, and the
    /// choice they make.
    fn axis_scores(
        data: &IsfData,
        scorers: &[ChannelScorer],
        c: usize,
    ) -> (f64, f64, f64, BaseChoice) {
        let (ch, scorer) = (&data.channels[c], &scorers[c]);
        let kd = objective::diffuse_estimate(ch);
        (
            kd,
            axis_product_score(ch, scorer, 0.0).sqrt(),
            axis_product_score(ch, scorer, kd).sqrt(),
            BaseChoice::of(ch, scorer, kd),
        )
    }

    #[test]
    fn a_product_of_the_axes_keeps_its_lobe_alone() {
        // σ = σ_s(s)·σ_r(u)/σ(0, 0) exactly, and no curve is the base's own (1 − u) or
        // (1 − s): taking a base off the axes breaks the product, so the axis data say
        // no base, and the fit keeps the exact lobe.
        let (data, scorers) = channels_of(&curves(4.0, 40.0, 0.0));
        for c in 0..3 {
            let (kd, without, with, choice) = axis_scores(&data, &scorers, c);
            assert!(kd > 0.0, "the low quantile of σ/t is positive here");
            assert!(without < with, "{without} against {with}");
            assert_eq!(choice, BaseChoice::LobeAlone);
        }
    }

    #[test]
    fn a_lobe_over_a_base_is_fitted_with_one() {
        // The same lobe over ρ_d = 0.1 sr⁻¹: the axis product less the estimated base
        // renders far better than the axes alone, and only the based variant is fitted
        // (the whole fit of such a material: tests/fidelity.rs).
        let (data, scorers) = channels_of(&curves(4.0, 40.0, 0.1));
        for c in 0..3 {
            let (_, without, with, choice) = axis_scores(&data, &scorers, c);
            assert!(
                with < BaseChoice::BETTER * without,
                "{with} against {without}"
            );
            assert_eq!(choice, BaseChoice::Base);
        }
    }

    #[test]
    fn a_base_too_faint_to_show_is_left_out() {
        let (data, scorers) = channels_of(&curves(4.0, 40.0, 0.1));
        let without = axis_product_score(&data.channels[0], &scorers[0], 0.0).sqrt();
        let faint = 0.5 * BaseChoice::NEGLIGIBLE * without;
        assert_eq!(
            BaseChoice::of(&data.channels[0], &scorers[0], faint),
            BaseChoice::LobeAlone
        );
        assert_eq!(
            BaseChoice::of(&data.channels[0], &scorers[0], 0.0),
            BaseChoice::LobeAlone
        );
    }
}

#[cfg(test)]
mod channel_subset_tests {
    use super::*;
    use crate::merl::MerlBrdf;
    use crate::model::Rational1;

    #[test]
    fn a_channel_fitted_alone_comes_out_as_in_the_fit_of_all_three() {
        // Three different channels (a lobe over three bases): fitting only the middle
        // one must give exactly its model and report from the fit of all three, which
        // is what lets the second base variant skip the channels the axis data decided.
        let curve = |den: f64| Rational1 {
            basis: Basis::Monomial,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0, den],
            kappa: 1.0,
        };
        let channel = |kd: f64| ChannelSigma::Curves {
            sigma00: 0.5,
            r_curve: curve(4.0),
            s_curve: curve(40.0),
            diffuse_per_sr: kd,
        };
        let model = IsfModel::new(
            Form::Curves,
            Basis::Monomial,
            0.01,
            [channel(0.02), channel(0.1), channel(0.3)],
        );
        let m = Measurement::Merl(MerlBrdf::tabulate(|l, v| model.eval_brdf(l, v)));
        let data = IsfData::from_measurement(&m, ClusterSettings::default()).expect("clusters");
        let select = ElogSamples::from_measurement(&m).subsample_of(SELECTION_SAMPLES, 1);
        let scorers: Vec<ChannelScorer> = (0..3)
            .map(|c| ChannelScorer::new(&select, c, model.epsilon))
            .collect();
        let opts = FitOptions {
            coefficients: 4,
            ..FitOptions::default()
        };
        let kd = std::array::from_fn(|c| objective::diffuse_estimate(&data.channels[c]));
        let all = fit_form(&data, Some(&scorers), &opts, &no_observer, kd).expect("all");
        let one = fit_form_channels(
            &data,
            Some(&scorers),
            &opts,
            &no_observer,
            kd,
            [false, true, false],
        )
        .expect("one");
        assert_eq!(one.model.channels[1], all.model.channels[1]);
        // The same report but for the DCA's clock readings.
        let untimed = |report: &ChannelReport| {
            let mut report = report.clone();
            report
                .delta_history
                .iter_mut()
                .for_each(|r| r.elapsed_ms = 0.0);
            report
        };
        assert_eq!(
            untimed(&one.report.channels[1]),
            untimed(&all.report.channels[1])
        );
        assert_eq!(one.curve_linf[1], all.curve_linf[1]);
        assert_eq!(
            one.report.channels[0].candidates_fitted, 0,
            "channel 0 was left"
        );
        assert!(one.report.lp_solves < all.report.lp_solves);
    }
}
