//! Choosing the fitted curve pair of a channel: by `Elog` on raw samples for the render
//! objective (coordinate descent from the best curves by their own L∞), or by the thesis's
//! rules for the absolute objective.

use super::*;

/// The render objective's pairs: every fitted r- and s-curve is evaluated at the
/// scorer's samples, and the pair is chosen by coordinate descent on `Elog`, from the
/// curves that are best by their own (weighted) L∞. Returned first, then its runners-up
/// (the next r-curve for its s-curve, the next s-curve for its r-curve), for the polish
/// to try.
pub(super) fn select_curves_render<'a>(
    scorer: &ChannelScorer,
    sigma00: f64,
    rs: &[&'a Candidate],
    ss: &[&'a Candidate],
) -> Vec<(&'a Candidate, &'a Candidate)> {
    let values = |cands: &[&'a Candidate], x: &[f64]| -> Vec<Vec<f64>> {
        cands
            .par_iter()
            .map(|k| match &k.sigma {
                Some(CandidateModel::Curve(c)) => x.iter().map(|&x| c.eval(x)).collect(),
                _ => vec![f64::NAN; x.len()],
            })
            .collect()
    };
    let (r_values, s_values) = (values(rs, &scorer.u), values(ss, &scorer.s));
    let best_own = |cands: &[&'a Candidate]| {
        (0..cands.len())
            .min_by(|&a, &b| {
                cands[a]
                    .relative_linf
                    .total_cmp(&cands[b].relative_linf)
                    .then(cands[a].degrees.cmp(&cands[b].degrees))
            })
            .unwrap_or(0)
    };
    let inv00 = if sigma00 > 0.0 { 1.0 / sigma00 } else { 0.0 };
    let ((i, j), _) = objective::descend_pair(
        scorer,
        &r_values,
        &s_values,
        inv00,
        (best_own(rs), best_own(ss)),
    );
    // The runners-up: the next r-curve for the chosen s-curve, and the next s-curve for
    // the chosen r-curve (a polish may take either further than the pair it beat).
    let runner_up = |scores: Vec<f64>, chosen: usize| {
        scores
            .into_iter()
            .enumerate()
            .filter(|&(k, v)| k != chosen && v.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(k, _)| k)
    };
    let r_scores: Vec<f64> = r_values
        .par_iter()
        .map(|rv| scorer.mean_sq_product(rv, &s_values[j], inv00))
        .collect();
    let s_scores: Vec<f64> = s_values
        .par_iter()
        .map(|sv| scorer.mean_sq_product(&r_values[i], sv, inv00))
        .collect();
    let mut pairs = vec![(rs[i], ss[j])];
    if let Some(k) = runner_up(r_scores, i) {
        pairs.push((rs[k], ss[j]));
    }
    if let Some(k) = runner_up(s_scores, j) {
        pairs.push((rs[i], ss[k]));
    }
    pairs
}

/// Picks the r- and s-curve pair whose reconstructed surface has the lowest L∞ over the
/// cluster medians. The pairs judged are those among, for every budget level b ≤ the
/// budget, the `TOP_PER_BUDGET` best curves of at most b coefficients by their own L∞;
/// a larger budget therefore judges a superset and never picks a worse material.
pub(super) fn select_curves<'a>(
    ch: &ChannelData,
    sigma00: f64,
    rs: &[&'a Candidate],
    ss: &[&'a Candidate],
    budget: u32,
) -> (&'a Candidate, &'a Candidate) {
    let (r_list, s_list) = (shortlist(rs, budget), shortlist(ss, budget));
    let (r_curves, s_curves): (Vec<Rational1>, Vec<Rational1>) = (
        r_list.iter().map(|k| curve_of(k)).collect(),
        s_list.iter().map(|k| curve_of(k)).collect(),
    );
    let u: Vec<f64> = ch.clusters.iter().map(|p| contract(p.r, p.s)).collect();
    let inv00 = if sigma00 > 0.0 { 1.0 / sigma00 } else { 0.0 };
    // Exact branch and bound: the error of a pair over a subset of the clusters is a
    // lower bound of its error over all of them. Bound every pair on a subset (the
    // largest σ, where specular errors live, plus an even spread), then evaluate pairs
    // in order of their bound until the bound exceeds the best full error found.
    let n = ch.clusters.len();
    let by_sigma = top_k(n, 1024, |k| ch.clusters[k].sigma);
    let all: Vec<usize> = (0..n).collect();
    let mut r_full: Vec<Option<Vec<f64>>> = vec![None; r_list.len()];
    let mut s_full: Vec<Option<Vec<f64>>> = vec![None; s_list.len()];
    // The reference pair (best curves by their own L∞): its worst clusters are where
    // the separable reconstruction fails, for every pair alike, so they tighten the bounds.
    let (ri, si) = (
        (0..r_list.len())
            .min_by(|&a, &b| r_list[a].relative_linf.total_cmp(&r_list[b].relative_linf))
            .unwrap_or(0),
        (0..s_list.len())
            .min_by(|&a, &b| s_list[a].relative_linf.total_cmp(&s_list[b].relative_linf))
            .unwrap_or(0),
    );
    let rv = r_full[ri].insert(eval_at(&r_curves[ri], &all, &|k| u[k]));
    let sv = s_full[si].insert(eval_at(&s_curves[si], &all, &|k| ch.clusters[k].s));
    let by_error = top_k(n, 2048, |k| {
        (sv[k] * rv[k] * inv00 - ch.clusters[k].sigma).abs()
    });
    let mut subset: Vec<usize> = by_sigma
        .into_iter()
        .chain(by_error)
        .chain(spread_indices(n, 1024))
        .collect();
    subset.sort_unstable();
    subset.dedup();
    let r_sub: Vec<Vec<f64>> = r_curves
        .par_iter()
        .map(|c| eval_at(c, &subset, &|k| u[k]))
        .collect();
    let s_sub: Vec<Vec<f64>> = s_curves
        .par_iter()
        .map(|c| eval_at(c, &subset, &|k| ch.clusters[k].s))
        .collect();
    let pair_error = |rv: &[f64], sv: &[f64], idx: &[usize]| -> f64 {
        idx.iter()
            .enumerate()
            .map(|(t, &k)| (sv[t] * rv[t] * inv00 - ch.clusters[k].sigma).abs())
            .fold(0.0f64, f64::max)
    };
    let mut bounds: Vec<(f64, u32, usize, usize)> = Vec::new();
    for i in 0..r_list.len() {
        for j in 0..s_list.len() {
            let lb = pair_error(&r_sub[i], &s_sub[j], &subset);
            bounds.push((
                lb,
                coefficient_count(r_list[i]) + coefficient_count(s_list[j]),
                i,
                j,
            ));
        }
    }
    let order = |a: &(f64, u32, usize, usize), b: &(f64, u32, usize, usize)| {
        a.0.total_cmp(&b.0)
            .then(a.1.cmp(&b.1))
            .then((a.2, a.3).cmp(&(b.2, b.3)))
    };
    bounds.sort_by(order);
    let mut best: Option<(f64, u32, usize, usize)> = None;
    for &(lb, coeffs, i, j) in &bounds {
        if best.is_some_and(|b| lb > b.0) {
            break;
        }
        if r_full[i].is_none() {
            r_full[i] = Some(eval_at(&r_curves[i], &all, &|k| u[k]));
        }
        if s_full[j].is_none() {
            s_full[j] = Some(eval_at(&s_curves[j], &all, &|k| ch.clusters[k].s));
        }
        let (Some(rv), Some(sv)) = (&r_full[i], &s_full[j]) else {
            continue;
        };
        let err = pair_error(rv, sv, &all);
        let cand = (err, coeffs, i, j);
        if best.is_none_or(|b| order(&cand, &b).is_lt()) {
            best = Some(cand);
        }
    }
    let best = best.unwrap_or((0.0, 0, 0, 0));
    (r_list[best.2], s_list[best.3])
}

/// For every budget level b ≤ `budget`, the `TOP_PER_BUDGET` best curves of at most b
/// coefficients by their own L∞; each degree pair once, by degrees.
fn shortlist<'a>(cands: &[&'a Candidate], budget: u32) -> Vec<&'a Candidate> {
    let mut picked: Vec<&'a Candidate> = Vec::new();
    for b in 3..=budget {
        let mut level: Vec<&'a Candidate> = cands
            .iter()
            .copied()
            .filter(|k| coefficient_count(k) <= b)
            .collect();
        level.sort_by(|a, b| {
            a.relative_linf
                .total_cmp(&b.relative_linf)
                .then(a.degrees.cmp(&b.degrees))
        });
        for k in level.into_iter().take(TOP_PER_BUDGET) {
            if !picked.iter().any(|p| p.degrees == k.degrees) {
                picked.push(k);
            }
        }
    }
    picked.sort_by_key(|k| k.degrees);
    picked
}

/// A candidate's curve, or the zero curve for one without a model.
fn curve_of(k: &Candidate) -> Rational1 {
    match &k.sigma {
        Some(CandidateModel::Curve(c)) => c.clone(),
        _ => Rational1 {
            basis: Basis::Chebyshev,
            numerator: vec![0.0],
            denominator: vec![1.0],
            kappa: 1.0,
        },
    }
}

/// `c` at x(k) for each index k, in parallel.
fn eval_at(c: &Rational1, idx: &[usize], x: &(dyn Fn(usize) -> f64 + Sync)) -> Vec<f64> {
    idx.par_iter()
        .with_min_len(4096)
        .map(|&k| c.eval(x(k)))
        .collect()
}

/// The indices of the `k` largest `key`s (ties by index), in no particular order: a
/// partial selection, linear in `n`.
pub(super) fn top_k(n: usize, k: usize, key: impl Fn(usize) -> f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if n > k {
        idx.select_nth_unstable_by(k, |&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
        idx.truncate(k);
    }
    idx
}

pub(super) fn spread_indices(len: usize, want: usize) -> impl Iterator<Item = usize> {
    let step = (len / want.max(1)).max(1);
    (0..len).step_by(step)
}
