//! One candidate of the search: the axis data a curve is fitted on, the degree splits
//! a budget allows, warm starts from finished neighbours, and the validated DCA fit of
//! one curve or surface (pole-free and P ≥ 0 on a 4× denser grid than it was fitted on).

use super::*;

pub(super) fn coefficient_count(c: &Candidate) -> u32 {
    match c.part {
        Part::Surface => (basis::count_2d(c.degrees.0) + basis::count_2d(c.degrees.1)) as u32,
        Part::RCurve | Part::SCurve => c.degrees.0 + c.degrees.1 + 2,
    }
}

/// The axis data of a channel's lobe and its σ(0, 0): the origin cluster's median, or,
/// when (0, 0) was not measured, the mean of the two axis clusters nearest to it. A
/// Lambertian base ρ_d·t (`diffuse_per_sr`) is taken off the data first; the DCA
/// weights still see the whole σ, which is what `Elog` compares.
pub(super) fn curve_inputs(
    ch: &ChannelData,
    c: usize,
    reparam: Reparam,
    objective: Objective,
    diffuse_per_sr: f64,
) -> Result<(CurveData, CurveData, f64)> {
    let base = |id: usize| {
        let cl = &ch.clusters[id];
        diffuse_sigma(diffuse_per_sr, cl.r, cl.s)
    };
    let axis = |ids: &[u32], coord: &dyn Fn(usize) -> f64| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut out = (Vec::new(), Vec::new(), Vec::new());
        for &id in ids {
            let id = id as usize;
            out.0.push(coord(id));
            out.1.push(ch.clusters[id].sigma - base(id));
            out.2.push(base(id));
        }
        out
    };
    let (rx, rf, rb) = axis(&ch.r_axis, &|id| ch.clusters[id].r);
    let (sx, sf, sb) = axis(&ch.s_axis, &|id| ch.clusters[id].s);
    for (name, xs) in [
        ("r axis (s = 0, mirror configurations)", &rx),
        ("s axis (r = 0, retro-reflection)", &sx),
    ] {
        if xs.len() < 2 {
            return Err(BrdfError::FitFailed {
                channel: CHANNEL_NAMES[c],
                message: format!(
                    "the curves form needs samples on the {name}; found {}. Use --form surface for such data",
                    xs.len()
                ),
            });
        }
    }
    // Both axes hold samples (checked above), so σ(0, 0) is defined.
    let f00 = lobe_sigma00(ch, diffuse_per_sr).unwrap_or(0.0);
    let any_signal = ch.clusters.iter().any(|k| k.sigma > 0.0);
    if f00 <= 0.0 && any_signal {
        return Err(BrdfError::FitFailed {
            channel: CHANNEL_NAMES[c],
            message: "sigma(0, 0) is 0 but the channel is not black: the curves form divides by sigma(0, 0). Use --form surface"
                .into(),
        });
    }
    Ok((
        CurveData::new(rx, rf, &rb, reparam, objective),
        CurveData::new(sx, sf, &sb, reparam, objective),
        f00,
    ))
}

/// σ(0, 0) of a channel's lobe over the base ρ_d: the origin cluster's median, or,
/// when (0, 0) was not measured, the mean of the first clusters of the two axes; `None`
/// when an axis is empty. Less the base, ρ_d·t, at those clusters.
pub(super) fn lobe_sigma00(ch: &ChannelData, diffuse_per_sr: f64) -> Option<f64> {
    let lobe = |id: u32| {
        let cl = &ch.clusters[id as usize];
        cl.sigma - diffuse_sigma(diffuse_per_sr, cl.r, cl.s)
    };
    match (ch.origin, ch.r_axis.first(), ch.s_axis.first()) {
        (Some(id), ..) => Some(lobe(id)),
        (None, Some(&r), Some(&s)) => Some((lobe(r) + lobe(s)) / 2.0),
        _ => None,
    }
}

/// The warm start of `job`: the better (lower L∞) of its finished neighbours
/// (m − 1, n) and (m, n − 1) of the same channel and part, with coefficients padded by
/// zeros (1-D: the top term; 2-D: the new graded terms, which come last).
pub(super) fn warm_start(finished: &[Candidate], job: &Job) -> Option<WarmStart> {
    let (m, n) = job.degrees;
    let neighbours = [(m.checked_sub(1), Some(n)), (Some(m), n.checked_sub(1))];
    let best = neighbours
        .iter()
        .filter_map(|&(a, b)| Some((a?, b?)))
        .filter_map(|deg| {
            finished.iter().find(|k| {
                k.channel == job.channel
                    && k.part == job.part
                    && k.degrees == deg
                    && k.outcome.is_some()
            })
        })
        .min_by(|a, b| {
            a.relative_linf
                .total_cmp(&b.relative_linf)
                .then(a.degrees.cmp(&b.degrees))
        })?;
    let outcome = best.outcome.as_ref()?;
    let (len_p, len_q) = match job.part {
        Part::Surface => (basis::count_2d(m), basis::count_2d(n)),
        Part::RCurve | Part::SCurve => (m as usize + 1, n as usize + 1),
    };
    let pad = |v: &[f64], len: usize| {
        let mut out = v.to_vec();
        out.resize(len, 0.0);
        out
    };
    Some(WarmStart {
        p: pad(&outcome.p, len_p),
        q: pad(&outcome.q, len_q),
        rows: outcome.rows.clone(),
    })
}

/// Curve splits within "at most `budget`" coefficients: m ≥ 1 (σ(0) > 0 = σ(1) needs a
/// non-constant numerator), m + n + 2 ≤ budget, and no more unknowns than samples.
pub(super) fn curve_splits(budget: u32, samples: usize) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for m in 1..=MAX_DEGREE {
        for n in 0..=MAX_DEGREE {
            if m + n + 2 <= budget && (m + n + 1) as usize <= samples {
                out.push((m, n));
            }
        }
    }
    out
}

/// Surface splits: M + N ≤ budget with M = (m+1)(m+2)/2, N = (n+1)(n+2)/2.
pub(super) fn surface_splits(budget: u32, samples: usize) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for m in 0..=MAX_DEGREE {
        for n in 0..=MAX_DEGREE {
            let total = basis::count_2d(m) + basis::count_2d(n);
            if total <= budget as usize && total <= samples + 1 {
                out.push((m, n));
            }
        }
    }
    out
}

/// Returns the check-set points where (p, q) fails validation.
type CheckFn<'a> = dyn Fn(&[f64], &[f64]) -> Vec<usize> + 'a;

/// Runs a DCA and validates the result on the dense check set; a failing result has
/// its failing points added to the domain set and is refitted, at most `REFINEMENTS` times.
pub(super) fn fit_validated(
    build: &dyn Fn(&[usize]) -> RationalProblem,
    check: &CheckFn<'_>,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Result<DcaOutcome> {
    let mut extra: Vec<usize> = Vec::new();
    for _ in 0..=REFINEMENTS {
        let problem = build(&extra);
        // A refined domain set invalidates the warm start only if it violates the new points.
        let outcome = dca::solve_from(&problem, settings, observer, warm)?;
        if outcome.p.iter().chain(&outcome.q).any(|v| !v.is_finite()) {
            return Err(BrdfError::Rejected("non-finite coefficients".into()));
        }
        let failing = check(&outcome.p, &outcome.q);
        if failing.is_empty() {
            return Ok(outcome);
        }
        extra.extend(failing);
        extra.sort_unstable();
        extra.dedup();
    }
    Err(BrdfError::Rejected(
        "a pole or a negative numerator remained after refining the domain set".into(),
    ))
}

// Validation on the dense check set: Q ≥ ε_Q/2 (no pole) and σ = P/Q ≥ −1e-6 in units
// of the data's maximum (the LP solvers' tolerance; σ ≥ 0 up to that).
pub(super) fn failing_points(p_at: &[f64], q_at: &[f64], eps_q: f64) -> Vec<usize> {
    let mut bad: Vec<usize> = (0..q_at.len())
        .filter(|&i| !(q_at[i] >= eps_q / 2.0 && p_at[i] >= -1e-6 * q_at[i] && p_at[i].is_finite()))
        .collect();
    bad.truncate(64);
    bad
}

pub(super) fn fit_curve(
    job: &Job,
    cd: &CurveData,
    f00: f64,
    basis: Basis,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Candidate {
    let mut cand = Candidate::unfitted(job);
    let (m, n) = job.degrees;
    if cd.scale <= 0.0 {
        // A black curve: P ≡ 0, Q ≡ 1 is exact.
        let q_one = RationalProblem::new_1d(basis, (m, n), &[], &[], &[]).q_one;
        cand.sigma = Some(CandidateModel::Curve(Rational1 {
            basis,
            numerator: vec![0.0; m as usize + 1],
            denominator: q_one,
            kappa: 1.0,
        }));
        cand.relative_linf = 0.0;
        return cand;
    }
    let xp: Vec<f64> = cd.x.iter().map(|&x| homography(x, cd.kappa)).collect();
    let values: Vec<f64> = cd.sigma.iter().map(|v| v / cd.scale).collect();
    let f00n = f00 / cd.scale;
    let domain = grid_1d(DOMAIN_1D);
    let check_grid = grid_1d(CHECK_1D);
    let build = |extra: &[usize]| {
        let mut dom = domain.clone();
        dom.extend(extra.iter().map(|&i| check_grid[i]));
        let mut problem = RationalProblem::new_1d(basis, (m, n), &xp, &values, &dom);
        // σ(0) = σ(0,0): P(0) − σ00·Q(0) = 0;  σ(1) = 0: P(1) = 0.
        let (mut phi0, mut psi0) = (vec![0.0; m as usize + 1], vec![0.0; n as usize + 1]);
        basis::eval_1d(basis, m, 0.0, &mut phi0);
        basis::eval_1d(basis, n, 0.0, &mut psi0);
        let mut row0 = phi0;
        row0.extend(psi0.iter().map(|v| -f00n * v));
        problem.equalities.push((row0, 0.0));
        let mut phi1 = vec![0.0; m as usize + 1];
        basis::eval_1d(basis, m, 1.0, &mut phi1);
        phi1.extend(std::iter::repeat_n(0.0, n as usize + 1));
        problem.equalities.push((phi1, 0.0));
        problem.weights = cd.weights.clone();
        problem
    };
    let check = |p: &[f64], q: &[f64]| {
        let rat = Rational1 {
            basis,
            numerator: p.to_vec(),
            denominator: q.to_vec(),
            kappa: 1.0,
        };
        let (p_at, q_at): (Vec<f64>, Vec<f64>) = check_grid.iter().map(|&x| rat.parts(x)).unzip();
        failing_points(&p_at, &q_at, settings.eps_q)
    };
    match fit_validated(&build, &check, settings, observer, warm) {
        Ok(outcome) => {
            cand.relative_linf = outcome.delta;
            cand.sigma = Some(CandidateModel::Curve(Rational1 {
                basis,
                numerator: outcome.p.iter().map(|v| v * cd.scale).collect(),
                denominator: outcome.q.clone(),
                kappa: cd.kappa,
            }));
            cand.outcome = Some(outcome);
        }
        Err(e) => cand.rejected = Some(e.to_string()),
    }
    cand
}

#[allow(clippy::too_many_arguments)]
pub(super) fn fit_surface(
    job: &Job,
    ch: &ChannelData,
    members: &[usize],
    objective: Objective,
    scale: f64,
    basis: Basis,
    settings: &DcaSettings,
    observer: &dyn DcaObserver,
    warm: Option<&WarmStart>,
) -> Candidate {
    let mut cand = Candidate::unfitted(job);
    let (m, n) = job.degrees;
    let q_one = RationalProblem::new_2d(basis, (m, n), &[], &[], &[]).q_one;
    if scale <= 0.0 {
        cand.sigma = Some(CandidateModel::Surface(Rational2 {
            basis,
            num_degree: m,
            den_degree: n,
            numerator: vec![0.0; basis::count_2d(m)],
            denominator: q_one,
        }));
        cand.relative_linf = 0.0;
        return cand;
    }
    let pts: Vec<[f64; 2]> = members
        .iter()
        .map(|&i| [ch.clusters[i].r, ch.clusters[i].s])
        .collect();
    let values: Vec<f64> = members
        .iter()
        .map(|&i| ch.clusters[i].sigma / scale)
        .collect();
    let weights: Vec<f64> = match objective {
        Objective::Render => members
            .iter()
            .map(|&i| {
                let k = &ch.clusters[i];
                objective::render_weight(1.0 - k.r - k.s, k.sigma, scale)
            })
            .collect(),
        Objective::Absolute => Vec::new(),
    };
    let domain = grid_triangle(DOMAIN_2D_STEPS);
    let check_grid = grid_triangle(CHECK_2D_STEPS);
    let build = |extra: &[usize]| {
        let mut dom = domain.clone();
        dom.extend(extra.iter().map(|&i| check_grid[i]));
        let mut problem = RationalProblem::new_2d(basis, (m, n), &pts, &values, &dom);
        problem.weights = weights.clone();
        problem
    };
    let check = |p: &[f64], q: &[f64]| {
        let rat = Rational2 {
            basis,
            num_degree: m,
            den_degree: n,
            numerator: p.to_vec(),
            denominator: q.to_vec(),
        };
        let (p_at, q_at): (Vec<f64>, Vec<f64>) =
            check_grid.iter().map(|pt| rat.parts(pt[0], pt[1])).unzip();
        failing_points(&p_at, &q_at, settings.eps_q)
    };
    match fit_validated(&build, &check, settings, observer, warm) {
        Ok(outcome) => {
            cand.relative_linf = outcome.delta;
            cand.sigma = Some(CandidateModel::Surface(Rational2 {
                basis,
                num_degree: m,
                den_degree: n,
                numerator: outcome.p.iter().map(|v| v * scale).collect(),
                denominator: outcome.q.clone(),
            }));
            cand.outcome = Some(outcome);
        }
        Err(e) => cand.rejected = Some(e.to_string()),
    }
    cand
}
