//! One form fitted to every channel (`fit_form`), in four stages: the plan (every degree
//! split of every part of every channel, `plan_jobs`), the candidate fits (level by level
//! in total degree, warm-started from finished neighbours, `fit_candidates`), the
//! selection per channel (by `Elog` under the render objective, by L∞ under the
//! thesis's, `select_channel`) and the report (`form_report`).

use super::*;

/// Fits one form (`opts.form`), choosing splits by `Elog` when `scorers` are given.
/// A curves fit puts its lobe over the Lambertian bases `diffuse` (ρ_d per channel, in
/// sr⁻¹; zeros for lobes alone), which the refinement on raw samples may move.
pub(super) fn fit_form(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    opts: &FitOptions,
    observer: &dyn FitObserver,
    diffuse: [f64; 3],
) -> Result<FitOutput> {
    fit_form_channels(data, scorers, opts, observer, diffuse, [true; 3])
}

/// A curves channel that was not fitted (σ = 0): what `fit_form_channels` puts in the
/// channels it was told to leave, for a caller that keeps only the others.
fn unfitted_curves(basis: Basis) -> ChannelSigma {
    let zero = Rational1 {
        basis,
        numerator: vec![0.0],
        denominator: vec![1.0],
        kappa: 1.0,
    };
    ChannelSigma::Curves {
        sigma00: 0.0,
        r_curve: zero.clone(),
        s_curve: zero,
        diffuse_per_sr: 0.0,
    }
}

/// What one form's fit works from, per channel.
struct FormFit<'a> {
    data: &'a IsfData,
    /// The selection samples' scorers (over the bases), under the render objective.
    scorers: Option<&'a [ChannelScorer]>,
    opts: &'a FitOptions,
    diffuse: [f64; 3],
    /// The boundary-curve data (curves form only).
    curves: Vec<[CurveData; 2]>,
    sigma00: [f64; 3],
    /// The largest cluster σ.
    channel_max: [f64; 3],
    /// The clusters each surface candidate is fitted on (surface form only).
    members: Vec<Vec<usize>>,
}

/// `fit_form` of the channels where `fitted` is true only (channels are fitted, selected
/// and scored independently, so each comes out as `fit_form` would give it); the others
/// hold `unfitted_curves` and an empty report. Curves form only, where a second variant
/// differs from the first in some channels (`base::fit_curves`).
pub(super) fn fit_form_channels(
    data: &IsfData,
    scorers: Option<&[ChannelScorer]>,
    opts: &FitOptions,
    observer: &dyn FitObserver,
    diffuse: [f64; 3],
    fitted: [bool; 3],
) -> Result<FitOutput> {
    debug_assert!(opts.form == Form::Curves || fitted == [true; 3]);
    // The scorers of a curves fit carry its bases, so that every score is of the sum.
    let based: Option<Vec<ChannelScorer>> = scorers
        .filter(|_| diffuse.iter().any(|&kd| kd != 0.0))
        .map(|all| {
            all.iter()
                .zip(diffuse)
                .map(|(s, kd)| s.with_diffuse(kd))
                .collect()
        });
    let scorers = based.as_deref().or(scorers);
    let started = Instant::now();
    let cancelled = std::sync::atomic::AtomicBool::new(false);
    let settings = DcaSettings {
        max_iterations: opts.max_iterations,
        tolerance: opts.tolerance,
        eps_q: opts.eps_q,
        deadline: Some(started + opts.time_budget),
        papamarkos: opts.papamarkos,
        backend: opts.backend,
    };
    let form = FormFit::new(data, scorers, opts, diffuse)?;
    let jobs = form.plan_jobs(fitted)?;
    let candidates = form.fit_candidates(&jobs, &settings, observer, &cancelled);
    let fit_ms = started.elapsed().as_secs_f64() * 1e3;

    let select_started = Instant::now();
    let (channels, chosen_parts) = form.select_channels(fitted, &candidates)?;
    let model = IsfModel::new(opts.form, opts.basis, opts.epsilon, channels);
    let select_ms = select_started.elapsed().as_secs_f64() * 1e3;

    let report_started = Instant::now();
    let mut curve_linf = [[0.0; 2]; 3];
    let channel_reports: Vec<ChannelReport> = (0..3)
        .map(|c| {
            let (report, linf) = channel_report(c, &model, &chosen_parts[c], &candidates);
            curve_linf[c] = linf;
            report
        })
        .collect();
    let stopped = if cancelled.load(std::sync::atomic::Ordering::Relaxed) {
        StopReason::Cancelled
    } else {
        channel_reports
            .iter()
            .map(|c| c.stopped_because)
            .find(|s| !s.is_converged())
            .unwrap_or(StopReason::Converged)
    };
    let clusters = cluster_summary(data, &form.channel_max);
    let report_ms = report_started.elapsed().as_secs_f64() * 1e3;
    let report = FitReport {
        form: opts.form,
        basis: opts.basis,
        coefficients: channel_reports.iter().map(|c| c.coefficients).sum(),
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        stopped_because: stopped,
        channels: channel_reports,
        stages: StageTimes {
            project_ms: 0.0,
            cluster_ms: 0.0,
            fit_ms,
            select_ms,
            correct_ms: 0.0,
            report_ms,
        },
        clusters,
        lp_backend: opts.backend.name().into(),
        lp_solves: candidates
            .iter()
            .filter_map(|k| k.outcome.as_ref())
            .map(|o| o.lp_solves)
            .sum(),
        elog: None,
        elog_floor: None,
        objective: None,
        form_note: None,
    };
    Ok(FitOutput {
        model,
        report,
        curve_linf,
    })
}

/// What the clustering made of each channel, for the report.
fn cluster_summary(data: &IsfData, channel_max: &[f64; 3]) -> ClusterSummary {
    ClusterSummary {
        clusters: std::array::from_fn(|c| data.channels[c].clusters.len() as u64),
        r_axis: std::array::from_fn(|c| data.channels[c].r_axis.len() as u64),
        s_axis: std::array::from_fn(|c| data.channels[c].s_axis.len() as u64),
        valid_samples: std::array::from_fn(|c| data.channels[c].raw.sigma.len() as u64),
        median_spread: std::array::from_fn(|c| median_spread(&data.channels[c], channel_max[c])),
    }
}

impl FormFit<'_> {
    /// Each fitted channel's σ and the candidates it is made of (channels are
    /// independent: selected in parallel, then the first error fails the fit); the
    /// others hold `unfitted_curves`.
    fn select_channels(
        &self,
        fitted: [bool; 3],
        candidates: &[Candidate],
    ) -> Result<([ChannelSigma; 3], Vec<Vec<Candidate>>)> {
        let selected: Vec<Result<(ChannelSigma, Vec<Candidate>)>> = (0..3)
            .into_par_iter()
            .map(|c| {
                if fitted[c] {
                    self.select_channel(c, candidates)
                } else {
                    Ok((unfitted_curves(self.opts.basis), Vec::new()))
                }
            })
            .collect();
        let mut channels: Vec<ChannelSigma> = Vec::new();
        let mut chosen_parts: Vec<Vec<Candidate>> = Vec::new();
        for result in selected {
            let (sigma, parts) = result?;
            channels.push(sigma);
            chosen_parts.push(parts);
        }
        let channels: [ChannelSigma; 3] = channels
            .try_into()
            .map_err(|_| BrdfError::Lp("channel count".into()))?;
        Ok((channels, chosen_parts))
    }
}

impl<'a> FormFit<'a> {
    /// The per-channel inputs: the curves' data and σ(0, 0) (curves form), the largest
    /// σ, and the clusters a surface is fitted on: the render objective fits a large
    /// surface on representative clusters (and measures it on all of them); the
    /// thesis's L∞ needs every cluster.
    fn new(
        data: &'a IsfData,
        scorers: Option<&'a [ChannelScorer]>,
        opts: &'a FitOptions,
        diffuse: [f64; 3],
    ) -> Result<FormFit<'a>> {
        let mut curves: Vec<[CurveData; 2]> = Vec::new();
        let mut sigma00 = [0.0; 3];
        let mut channel_max = [0.0f64; 3];
        for (c, ch) in data.channels.iter().enumerate() {
            channel_max[c] = ch.clusters.iter().fold(0.0f64, |a, k| a.max(k.sigma));
            if opts.form == Form::Curves {
                let (r_data, s_data, f00) =
                    curve_inputs(ch, c, opts.reparametrization, opts.objective, diffuse[c])?;
                sigma00[c] = f00;
                curves.push([r_data, s_data]);
            }
        }
        let members: Vec<Vec<usize>> = match opts.form {
            Form::Curves => vec![Vec::new(); 3],
            Form::Surface | Form::Bezier | Form::Analytic => data
                .channels
                .par_iter()
                .map(|ch| match opts.objective {
                    Objective::Render => objective::representative_clusters(ch),
                    Objective::Absolute => (0..ch.clusters.len()).collect(),
                })
                .collect(),
        };
        Ok(FormFit {
            data,
            scorers,
            opts,
            diffuse,
            curves,
            sigma00,
            channel_max,
            members,
        })
    }

    /// Every degree split of every part of the `fitted` channels; an error if a channel
    /// has too few clusters for any.
    fn plan_jobs(&self, fitted: [bool; 3]) -> Result<Vec<Job>> {
        let opts = self.opts;
        let mut jobs = Vec::new();
        for c in (0..3).filter(|&c| fitted[c]) {
            let before = jobs.len();
            match opts.form {
                Form::Curves => {
                    for (part, cd) in [
                        (Part::RCurve, &self.curves[c][0]),
                        (Part::SCurve, &self.curves[c][1]),
                    ] {
                        for (m, n) in curve_splits(opts.coefficients, cd.x.len()) {
                            jobs.push(Job {
                                channel: c,
                                part,
                                degrees: (m, n),
                            });
                        }
                    }
                }
                // `validate` refuses `Bezier` and `Analytic`; they never get here.
                Form::Surface | Form::Bezier | Form::Analytic => {
                    // The render objective fits the small splits by the DCA (large ones
                    // take seconds of LPs each) and reaches larger degrees by
                    // Gauss–Newton from the best of them (`gauss_newton::climb_surface`).
                    let dca_budget = match opts.objective {
                        Objective::Render => opts.coefficients.min(SURFACE_DCA_BUDGET),
                        Objective::Absolute => opts.coefficients,
                    };
                    let clusters = self.data.channels[c].clusters.len();
                    for (m, n) in surface_splits(dca_budget, clusters) {
                        jobs.push(Job {
                            channel: c,
                            part: Part::Surface,
                            degrees: (m, n),
                        });
                    }
                }
            }
            if jobs.len() == before {
                return Err(BrdfError::FitFailed {
                    channel: CHANNEL_NAMES[c],
                    message: format!(
                        "too few clusters for any degree split of {} coefficients",
                        opts.coefficients
                    ),
                });
            }
        }
        Ok(jobs)
    }

    /// Fits every job. Splits are fitted level by level in total degree m + n. Within a
    /// level every split of every part of every channel runs in parallel; each starts
    /// from the better of its finished neighbours (m − 1, n) and (m, n − 1), padded with
    /// a zero top coefficient, which is a feasible iterate of the larger class
    /// (hierarchical bases).
    fn fit_candidates(
        &self,
        jobs: &[Job],
        settings: &DcaSettings,
        observer: &dyn FitObserver,
        cancelled: &std::sync::atomic::AtomicBool,
    ) -> Vec<Candidate> {
        let opts = self.opts;
        let hierarchical = opts.warm_start && opts.basis != Basis::Bernstein;
        let max_level = jobs
            .iter()
            .map(|j| j.degrees.0 + j.degrees.1)
            .max()
            .unwrap_or(0);
        let mut candidates: Vec<Candidate> = Vec::with_capacity(jobs.len());
        for level in 0..=max_level {
            let level_jobs: Vec<&Job> = jobs
                .iter()
                .filter(|j| j.degrees.0 + j.degrees.1 == level)
                .collect();
            let finished = &candidates;
            let results: Vec<Candidate> = level_jobs
                .par_iter()
                .map(|job| {
                    let adapter = Adapter {
                        inner: observer,
                        channel: job.channel,
                        part: job.part,
                        degrees: job.degrees,
                        cancelled,
                    };
                    let warm = hierarchical.then(|| warm_start(finished, job)).flatten();
                    self.fit_job(job, settings, &adapter, warm.as_ref())
                })
                .collect();
            candidates.extend(results);
        }
        candidates
    }

    fn fit_job(
        &self,
        job: &Job,
        settings: &DcaSettings,
        adapter: &Adapter<'_>,
        warm: Option<&WarmStart>,
    ) -> Candidate {
        let (c, opts) = (job.channel, self.opts);
        match job.part {
            Part::RCurve | Part::SCurve => fit_curve(
                job,
                &self.curves[c][usize::from(job.part == Part::SCurve)],
                self.sigma00[c],
                opts.basis,
                settings,
                adapter,
                warm,
            ),
            Part::Surface => fit_surface(
                job,
                &self.data.channels[c],
                &self.members[c],
                opts.objective,
                self.channel_max[c],
                opts.basis,
                settings,
                adapter,
                warm,
            ),
        }
    }

    /// Channel `c`'s model and the candidates it is made of.
    fn select_channel(
        &self,
        c: usize,
        candidates: &[Candidate],
    ) -> Result<(ChannelSigma, Vec<Candidate>)> {
        let mine: Vec<&Candidate> = candidates
            .iter()
            .filter(|k| k.channel == c && k.sigma.is_some())
            .collect();
        let reasons: Vec<String> = candidates
            .iter()
            .filter(|k| k.channel == c)
            .filter_map(|k| {
                k.rejected
                    .as_ref()
                    .map(|r| format!("{:?} {:?}: {r}", k.part, k.degrees))
            })
            .take(3)
            .collect();
        let fail = |what: &str| BrdfError::FitFailed {
            channel: CHANNEL_NAMES[c],
            message: format!(
                "no {what} candidate passed validation ({})",
                reasons.join("; ")
            ),
        };
        match (self.opts.form, self.scorers) {
            // `validate` refuses `Bezier` and `Analytic`; they never get here.
            (Form::Surface | Form::Bezier | Form::Analytic, Some(scorers)) => self
                .select_surface_render(&scorers[c], &mine)
                .ok_or_else(|| fail("surface")),
            (Form::Surface | Form::Bezier | Form::Analytic, None) => {
                select_surface_linf(&mine).ok_or_else(|| fail("surface"))
            }
            (Form::Curves, _) => self.select_curves_channel(c, &mine, &fail),
        }
    }

    /// The render objective's surface: the candidates scored by `Elog`, the best few
    /// polished on the raw samples (a refit is kept only when it helps), the best after
    /// polishing climbing to the budget.
    fn select_surface_render(
        &self,
        scorer: &ChannelScorer,
        mine: &[&Candidate],
    ) -> Option<(ChannelSigma, Vec<Candidate>)> {
        let opts = self.opts;
        let mut scored: Vec<(f64, &Candidate)> = mine
            .par_iter()
            .filter_map(|k| match &k.sigma {
                Some(CandidateModel::Surface(rat)) => {
                    Some((scorer.mean_sq(&|i| rat.eval(scorer.r[i], scorer.s[i])), *k))
                }
                _ => None,
            })
            .collect();
        scored.sort_by(|a, b| by_score(a.0, a.1, b.0, b.1));
        let polished: Vec<(f64, &Candidate, Rational2)> = scored
            .iter()
            .take(SURFACE_POLISHED)
            .filter_map(|&(_, k)| match &k.sigma {
                Some(CandidateModel::Surface(rat)) => {
                    let (rat, e) = gauss_newton::refine_surface(scorer, rat.clone(), opts.eps_q);
                    Some((e, k, rat))
                }
                _ => None,
            })
            .collect();
        let (e, best, rat) = polished
            .into_iter()
            .min_by(|a, b| by_score(a.0, a.1, b.0, b.1))?;
        // Degrees beyond those the DCA fitted are reached by Gauss–Newton alone, one
        // degree at a time from the best polished surface (zero-padded, so each climb
        // starts from the same function), within the budget.
        let (rat, _) =
            gauss_newton::climb_surface(scorer, rat, e, opts.coefficients as usize, opts.eps_q);
        let mut chosen = best.clone();
        chosen.degrees = (rat.num_degree, rat.den_degree);
        Some((ChannelSigma::Surface(rat), vec![chosen]))
    }

    /// A curves channel: the (r, s) pair chosen by `Elog` and polished (render
    /// objective), or by the thesis's rule within the budget.
    fn select_curves_channel(
        &self,
        c: usize,
        mine: &[&Candidate],
        fail: &dyn Fn(&str) -> BrdfError,
    ) -> Result<(ChannelSigma, Vec<Candidate>)> {
        let of_part = |part: Part| -> Vec<&Candidate> {
            mine.iter().copied().filter(|k| k.part == part).collect()
        };
        let (rs, ss) = (of_part(Part::RCurve), of_part(Part::SCurve));
        if rs.is_empty() {
            return Err(fail("r-curve"));
        }
        if ss.is_empty() {
            return Err(fail("s-curve"));
        }
        let sigma00 = self.sigma00[c];
        let (r_best, s_best, r, s, kd) = match self.scorers {
            Some(scorers) => {
                let pairs = select_curves_render(&scorers[c], sigma00, &rs, &ss);
                polish_pairs(
                    &scorers[c],
                    sigma00,
                    &pairs,
                    self.data.exact_grid,
                    self.opts.eps_q,
                )
                .ok_or_else(|| fail("curve"))?
            }
            None => {
                let (r_best, s_best) = select_curves(
                    &self.data.channels[c],
                    sigma00,
                    &rs,
                    &ss,
                    self.opts.coefficients,
                );
                let (r, s) = curves_of(r_best, s_best).ok_or_else(|| fail("curve"))?;
                (r_best, s_best, r, s, self.diffuse[c])
            }
        };
        Ok((
            ChannelSigma::Curves {
                sigma00,
                r_curve: r,
                s_curve: s,
                diffuse_per_sr: kd,
            },
            vec![s_best.clone(), r_best.clone()],
        ))
    }
}

/// Lower score first, then fewer coefficients, then lower degrees.
fn by_score(ea: f64, a: &Candidate, eb: f64, b: &Candidate) -> std::cmp::Ordering {
    ea.total_cmp(&eb)
        .then(coefficient_count(a).cmp(&coefficient_count(b)))
        .then(a.degrees.cmp(&b.degrees))
}

/// The thesis's surface: the lowest relative L∞.
fn select_surface_linf(mine: &[&Candidate]) -> Option<(ChannelSigma, Vec<Candidate>)> {
    let best = mine
        .iter()
        .min_by(|a, b| by_score(a.relative_linf, a, b.relative_linf, b))?;
    let Some(CandidateModel::Surface(rat)) = &best.sigma else {
        return None;
    };
    Some((ChannelSigma::Surface(rat.clone()), vec![(*best).clone()]))
}

/// Channel `c`'s report (errors left at zero: `measure_errors` fills them from the
/// model `fit_scored` returns) and its curves' relative L∞ ([r, s]; zeros for a
/// surface).
fn channel_report(
    c: usize,
    model: &IsfModel,
    parts: &[Candidate],
    candidates: &[Candidate],
) -> (ChannelReport, [f64; 2]) {
    let mut degrees = ChannelDegrees {
        surface: None,
        r_curve: None,
        s_curve: None,
    };
    for part in parts {
        let pair = Some(DegreePair {
            numerator: part.degrees.0,
            denominator: part.degrees.1,
        });
        match part.part {
            Part::Surface => degrees.surface = pair,
            Part::RCurve => degrees.r_curve = pair,
            Part::SCurve => degrees.s_curve = pair,
        }
    }
    let (mut kappa, mut curve_errors, mut curve_linf) = (None, None, [0.0; 2]);
    if let ChannelSigma::Curves {
        r_curve, s_curve, ..
    } = &model.channels[c]
    {
        let linf = |p: Part| {
            parts
                .iter()
                .find(|k| k.part == p)
                .map_or(0.0, |k| k.relative_linf)
        };
        let (r_linf, s_linf) = (linf(Part::RCurve), linf(Part::SCurve));
        curve_linf = [r_linf, s_linf];
        curve_errors = Some(CurveErrors {
            r_curve: r_linf,
            s_curve: s_linf,
        });
        kappa = Some(CurveKappa {
            r_curve: r_curve.kappa,
            s_curve: s_curve.kappa,
        });
    }
    let outcomes: Vec<&DcaOutcome> = parts.iter().filter_map(|p| p.outcome.as_ref()).collect();
    let stopped = outcomes
        .iter()
        .map(|o| o.stopped_because)
        .find(|s| !s.is_converged())
        .unwrap_or(
            if outcomes
                .iter()
                .all(|o| o.stopped_because == StopReason::Exact)
            {
                StopReason::Exact
            } else {
                StopReason::Converged
            },
        );
    let all_mine = candidates.iter().filter(|k| k.channel == c);
    let report = ChannelReport {
        channel: proto::Channel::ALL[c],
        // The SPEC §7 errors are measured once, of the model `fit_scored` returns
        // (`measure_errors`): a form fitted here may be dropped or corrected.
        e2: 0.0,
        einf: 0.0,
        e2_raw: 0.0,
        einf_raw: 0.0,
        relative_linf: 0.0,
        elog: None,
        elog_floor: None,
        curve_linf: curve_errors,
        degrees,
        coefficients: model.channels[c].coefficient_count() as u32,
        iterations: outcomes.iter().map(|o| o.iterations).sum(),
        stopped_because: stopped,
        delta_history: outcomes
            .iter()
            .flat_map(|o| o.history.iter().copied())
            .collect(),
        candidates_fitted: all_mine.clone().count() as u32,
        candidates_rejected: all_mine.clone().filter(|k| k.sigma.is_none()).count() as u32,
        rejections: all_mine
            .filter_map(|k| {
                k.rejected
                    .as_ref()
                    .map(|r| format!("{:?} {}/{}: {r}", k.part, k.degrees.0, k.degrees.1))
            })
            .take(MAX_REJECTIONS_REPORTED)
            .collect(),
        kappa,
    };
    (report, curve_linf)
}

/// Runners-up are first polished on every [`SCREEN_STEP`]-th selection sample.
const SCREEN_STEP: usize = 4;

/// The render objective's polish of a curves channel: the chosen pair (`pairs[0]`) one
/// curve at a time, then, on a measurement grid (`exact_grid`), both together
/// (`joint`), on the scorer's samples. Its runners-up, which scored worse as the DCA
/// left them, may end better after a joint polish: each is polished on a quarter of the
/// samples first, and only one that beats the chosen pair there is polished on all of
/// them. The lowest Elog wins. Scattered samples leave wide gaps between them, where a
/// joint step is free to bend both curves (an edit's Bézier conversion then cannot
/// follow them): there the pair is polished one curve at a time only.
fn polish_pairs<'a>(
    scorer: &ChannelScorer,
    sigma00: f64,
    pairs: &[(&'a Candidate, &'a Candidate)],
    exact_grid: bool,
    eps_q: f64,
) -> Option<(&'a Candidate, &'a Candidate, Rational1, Rational1, f64)> {
    let &(r_best, s_best) = pairs.first()?;
    let (r, s) = curves_of(r_best, s_best)?;
    let (r, s, kd, _) = gauss_newton::refine(scorer, sigma00, r, s, eps_q);
    if !exact_grid {
        return Some((r_best, s_best, r, s, kd));
    }
    let (r, s, kd, e) = joint::polish(&scorer.with_diffuse(kd), sigma00, r, s, eps_q);
    let mut kept = (e, r_best, s_best, r, s, kd);
    let screen = scorer.every(SCREEN_STEP);
    let chosen_on_screen = screen.mean_sq_curves(&kept.3, &kept.4, sigma00, kept.5);
    for &(r_pick, s_pick) in &pairs[1..] {
        let Some((r, s)) = curves_of(r_pick, s_pick) else {
            continue;
        };
        let (r, s, kd, e_screen) = joint::polish(&screen, sigma00, r, s, eps_q);
        if e_screen >= chosen_on_screen {
            continue;
        }
        let (r, s, kd, e) = joint::polish(&scorer.with_diffuse(kd), sigma00, r, s, eps_q);
        if e < kept.0 {
            kept = (e, r_pick, s_pick, r, s, kd);
        }
    }
    let (_, r_best, s_best, r, s, kd) = kept;
    Some((r_best, s_best, r, s, kd))
}

/// The fitted curves of an (r-curve, s-curve) candidate pair.
fn curves_of(r: &Candidate, s: &Candidate) -> Option<(Rational1, Rational1)> {
    match (&r.sigma, &s.sigma) {
        (Some(CandidateModel::Curve(r)), Some(CandidateModel::Curve(s))) => {
            Some((r.clone(), s.clone()))
        }
        _ => None,
    }
}
