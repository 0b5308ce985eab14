//! The last step of a render-objective fit: per channel, a log-polynomial correction
//! exp(S(u, w)) over the fitted form (`crate::correction`), fitted by Gauss–Newton on
//! `Elog` and kept only where it renders better on samples it was not fitted on.
//!
//! The boundary-curves lobe is rank one; what is left of a real measurement after it
//! is smooth and a few per cent (on RGL paper, |S| < 0.2 over the whole domain), and
//! it is what keeps the fit above the (r, s) floor. S is linear in its coefficients a,
//! so each step is a small dense least-squares problem:
//!
//!   e_k(a) = ln(1 + f_k·σ_k·e^{S_k}) − ln(1 + ρ_k cosθ_i),  S_k = A_k·a,
//!   ∂e_k/∂a = x_k/(1 + x_k)·A_k,  x_k = f_k·σ_k·e^{S_k},
//!
//! minimised with mean_k e_k² + λ·mean_g S(g)², where the second sum runs over a
//! grid of the whole (u, w) square and λ is the uncorrected mean square: where the
//! data are, they decide; where they are not (the grazing corner that `Elog` leaves
//! out), S stays near 0 and the form is left as it is.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use std::time::Instant;

use super::FitOutput;
use super::objective::ChannelScorer;
use crate::basis::{self, Basis, terms_2d};
use crate::correction::{LogCorrection, S_MAX, coordinates};
use crate::error::CHANNEL_NAMES;
use crate::model::IsfModel;

/// Degrees tried, highest first: the first that passes the held-out check is kept.
pub(crate) const DEGREES: [u32; 2] = [8, 4];
/// Points per side of the (u, w) grid that holds S near 0 away from the data.
const GRID: usize = 33;
/// λ in units of the uncorrected mean square.
const REGULARIZATION: f64 = 1.0;
/// Gauss–Newton steps at most; S starts at 0 and is small, so a few suffice.
const MAX_STEPS: usize = 8;
/// A step that gains less than this share of the objective ends the fit.
const MIN_STEP_GAIN: f64 = 1e-4;
/// The held-out `Elog` must drop by at least this share for the correction to be kept.
pub(crate) const MIN_GAIN: f64 = 0.01;

/// A kept correction and the held-out `Elog` of its channel before and after it.
#[derive(Debug, Clone)]
pub(crate) struct Corrected {
    pub correction: LogCorrection,
    pub elog_before: f64,
    pub elog_after: f64,
}

/// One channel's samples, ready for the correction: the scorer (the factor f_k that
/// turns σ into ρ cosθ_i, and the target), the form's σ_k, and per sample the basis
/// row T_a(2u − 1)·T_b(2w − 1) of every term, in `terms_2d` order.
struct Samples<'a> {
    scorer: &'a ChannelScorer,
    sigma: &'a [f64],
    rows: Vec<f64>,
    terms: usize,
}

impl<'a> Samples<'a> {
    fn new(scorer: &'a ChannelScorer, sigma: &'a [f64], degree: u32) -> Samples<'a> {
        let terms = terms_2d(degree).len();
        let mut rows = vec![0.0; scorer.len() * terms];
        for (k, row) in rows.chunks_exact_mut(terms).enumerate() {
            let (u, w) = coordinates(scorer.r[k], scorer.s[k]);
            basis::eval_2d(Basis::Chebyshev, degree, u, w, row);
        }
        Samples {
            scorer,
            sigma,
            rows,
            terms,
        }
    }

    fn len(&self) -> usize {
        self.sigma.len()
    }

    fn row(&self, k: usize) -> &[f64] {
        &self.rows[k * self.terms..(k + 1) * self.terms]
    }

    /// x_k = f_k·σ_k·exp(clamp S_k) and whether S_k is inside the clamp (else its
    /// derivative is 0).
    fn x_at(&self, k: usize, a: &[f64]) -> (f64, bool) {
        let e: f64 = self.row(k).iter().zip(a).map(|(b, c)| b * c).sum();
        let inside = e.abs() < S_MAX;
        (
            self.scorer.factor_at(k) * self.sigma[k] * e.clamp(-S_MAX, S_MAX).exp(),
            inside,
        )
    }

    /// mean_k e_k² at coefficients `a`.
    fn mean_sq(&self, a: &[f64]) -> f64 {
        if self.len() == 0 {
            return 0.0;
        }
        let sum: f64 = (0..self.len())
            .map(|k| {
                let d = self.x_at(k, a).0.ln_1p() - self.scorer.target_at(k);
                d * d
            })
            .sum();
        sum / self.len() as f64
    }
}

/// mean_g S(g)² over the grid is aᵀ·G·a; G = mean_g B_g B_gᵀ.
fn grid_gram(degree: u32) -> DMatrix<f64> {
    let m = terms_2d(degree).len();
    let mut gram = DMatrix::<f64>::zeros(m, m);
    let mut row = vec![0.0; m];
    for i in 0..GRID {
        for j in 0..GRID {
            let (u, w) = (i as f64 / (GRID - 1) as f64, j as f64 / (GRID - 1) as f64);
            basis::eval_2d(Basis::Chebyshev, degree, u, w, &mut row);
            for p in 0..m {
                for q in 0..m {
                    gram[(p, q)] += row[p] * row[q];
                }
            }
        }
    }
    gram / (GRID * GRID) as f64
}

/// Fits S of `degree` to `fit` by damped Gauss–Newton from S = 0; the coefficients.
fn fit_exponent(data: &Samples, gram: &DMatrix<f64>, lambda: f64) -> Option<Vec<f64>> {
    let m = data.terms;
    let n = data.len() as f64;
    let objective = |a: &[f64]| {
        let av = DVector::from_column_slice(a);
        data.mean_sq(a) + lambda * (av.transpose() * gram * &av)[(0, 0)]
    };
    let mut a = vec![0.0; m];
    let mut current = objective(&a);
    for _ in 0..MAX_STEPS {
        // Normal equations (JᵀJ/n + λG) δ = −(Jᵀe/n + λG a), upper triangle first.
        let mut normal = vec![0.0; m * m];
        let mut gradient = vec![0.0; m];
        for k in 0..data.len() {
            let (x, inside) = data.x_at(k, &a);
            if !inside || x <= 0.0 {
                continue;
            }
            let g = x / (1.0 + x);
            let e = x.ln_1p() - data.scorer.target_at(k);
            let row = data.row(k);
            for p in 0..m {
                let gp = g * row[p];
                gradient[p] += gp * e;
                let line = &mut normal[p * m..(p + 1) * m];
                for (q, slot) in line.iter_mut().enumerate().skip(p) {
                    *slot += gp * g * row[q];
                }
            }
        }
        let av = DVector::from_column_slice(&a);
        let reg_gradient = gram * &av * lambda;
        let mut h = DMatrix::<f64>::zeros(m, m);
        let mut rhs = DVector::<f64>::zeros(m);
        for p in 0..m {
            for q in p..m {
                let v = normal[p * m + q] / n + lambda * gram[(p, q)];
                h[(p, q)] = v;
                h[(q, p)] = v;
            }
            // A tiny ridge keeps the system definite when λ is 0-like.
            h[(p, p)] += 1e-12;
            rhs[p] = -(gradient[p] / n + reg_gradient[p]);
        }
        let delta = h.cholesky()?.solve(&rhs);
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..8 {
            let trial: Vec<f64> = a
                .iter()
                .zip(delta.iter())
                .map(|(x, d)| x + step * d)
                .collect();
            let value = objective(&trial);
            if value.is_finite() && value < current {
                accepted = Some((trial, value));
                break;
            }
            step *= 0.5;
        }
        let Some((trial, value)) = accepted else {
            break;
        };
        let gain = current - value;
        a = trial;
        current = value;
        if gain < MIN_STEP_GAIN * current {
            break;
        }
    }
    a.iter().any(|v| *v != 0.0).then_some(a)
}

/// The correction of channel `c` of `model`, fitted on `fit` and checked on
/// `held_out` (disjoint samples): the first of [`DEGREES`] whose held-out `Elog` is at
/// least [`MIN_GAIN`] below the form's alone, or `None`.
pub(crate) fn fit_channel(
    model: &IsfModel,
    c: usize,
    fit: &ChannelScorer,
    held_out: &ChannelScorer,
) -> Option<Corrected> {
    // The form's σ at every sample, for every degree tried.
    let sigma_of = |scorer: &ChannelScorer| -> Vec<f64> {
        (0..scorer.len())
            .map(|k| model.channels[c].sigma(scorer.r[k], scorer.s[k]))
            .collect()
    };
    let (fit_sigma, held_out_sigma) = (sigma_of(fit), sigma_of(held_out));
    for degree in DEGREES {
        let terms = terms_2d(degree).len();
        // At least 20 samples per coefficient to fit, and some to check on.
        if fit.len() < 20 * terms || held_out.len() < 4 * terms {
            continue;
        }
        let data = Samples::new(fit, &fit_sigma, degree);
        let before = data.mean_sq(&vec![0.0; terms]);
        if !(before > 0.0 && before.is_finite()) {
            return None;
        }
        let gram = grid_gram(degree);
        let Some(coefficients) = fit_exponent(&data, &gram, REGULARIZATION * before) else {
            continue;
        };
        let check = Samples::new(held_out, &held_out_sigma, degree);
        let (elog_before, elog_after) = (
            check.mean_sq(&vec![0.0; terms]).sqrt(),
            check.mean_sq(&coefficients).sqrt(),
        );
        if elog_after < (1.0 - MIN_GAIN) * elog_before {
            return Some(Corrected {
                correction: LogCorrection::new(degree, coefficients),
                elog_before,
                elog_after,
            });
        }
    }
    None
}

/// Corrections of every channel, fitted on every fourth selection sample (0, 4, 8, …)
/// and checked on the odd ones, in parallel.
pub(crate) fn fit_all(model: &IsfModel, scorers: &[ChannelScorer]) -> Vec<Option<Corrected>> {
    (0..3)
        .into_par_iter()
        .map(|c| {
            let (fit, held_out) = (scorers[c].every_from(0, 4), scorers[c].every_from(1, 2));
            fit_channel(model, c, &fit, &held_out)
        })
        .collect()
}

/// Adds the log-polynomial corrections that render better on held-out samples
/// (`correction`) to a finished fit and says what was kept.
pub(super) fn correct(out: &mut FitOutput, scorers: &[ChannelScorer]) -> Option<String> {
    let started = Instant::now();
    let corrected = fit_all(&out.model, scorers);
    let mut kept = Vec::new();
    for (c, k) in corrected.into_iter().enumerate() {
        let Some(k) = k else { continue };
        kept.push(format!(
            "{} degree {} (held-out Elog {:.4} -> {:.4})",
            CHANNEL_NAMES[c],
            k.correction.degree(),
            k.elog_before,
            k.elog_after
        ));
        out.model.corrections[c] = Some(k.correction);
    }
    out.report.stages.correct_ms = started.elapsed().as_secs_f64() * 1e3;
    (!kept.is_empty()).then(|| {
        format!(
            "a log-polynomial correction over the form in {}",
            kept.join(", ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fidelity::ElogSamples;
    use crate::model::{ChannelSigma, Rational1};
    use crate::rng::SplitMix64;
    use proto::{Basis, Form};

    /// A lobe whose σ is exactly a curves product times a known exp(S): the fit must
    /// find S where it has data (held-out Elog drops to near 0) and keep the sign.
    #[test]
    fn a_known_smooth_factor_is_recovered() {
        let curve = |den: f64| Rational1 {
            basis: Basis::Monomial,
            numerator: vec![1.0],
            denominator: vec![1.0, den],
            kappa: 1.0,
        };
        let channel = ChannelSigma::Curves {
            sigma00: 1.0,
            r_curve: curve(3.0),
            s_curve: curve(20.0),
            diffuse_per_sr: 0.05,
        };
        let form = IsfModel::new(
            Form::Curves,
            Basis::Monomial,
            1e-3,
            [channel.clone(), channel.clone(), channel],
        );
        // S(u, w) = 0.1·T_1(2u − 1)·T_1(2w − 1) − 0.05·T_2(2w − 1): not separable in u, s.
        let truth = LogCorrection::checked(2, &[[1, 1], [0, 2]], &[0.1, -0.05], "truth").unwrap();
        let mut samples = ElogSamples::default();
        let mut rng = SplitMix64::new(7);
        while samples.len() < 6000 {
            let (r, s) = (rng.uniform(), rng.uniform() * rng.uniform());
            let t = 1.0 - r - s;
            if t < 0.05 {
                continue;
            }
            let cos = t.sqrt();
            let rho = form.channels[0].sigma(r, s) * truth.factor(r, s) / t;
            samples.r.push(r);
            samples.s.push(s);
            samples.cos_in.push(cos);
            samples.cos_out.push(cos);
            samples.rho.push([rho; 3]);
        }
        let scorer = ChannelScorer::new(&samples, 0, 1e-3);
        let got = fit_channel(&form, 0, &scorer.every_from(0, 2), &scorer.every_from(1, 2))
            .expect("a correction is kept");
        assert!(
            got.elog_after < 0.1 * got.elog_before,
            "held-out Elog {} -> {}",
            got.elog_before,
            got.elog_after
        );
        // The factor matches the truth where the data are.
        for (r, s) in [(0.1, 0.02), (0.5, 0.1), (0.3, 0.4)] {
            let (want, have) = (truth.factor(r, s), got.correction.factor(r, s));
            assert!(
                (want - have).abs() < 0.01 * want,
                "at ({r}, {s}): {have} vs {want}"
            );
        }
    }

    /// Where the form is already exact, nothing is kept.
    #[test]
    fn an_exact_form_gets_no_correction() {
        let channel = ChannelSigma::Curves {
            sigma00: 1.0,
            r_curve: Rational1 {
                basis: Basis::Monomial,
                numerator: vec![1.0],
                denominator: vec![1.0, 2.0],
                kappa: 1.0,
            },
            s_curve: Rational1 {
                basis: Basis::Monomial,
                numerator: vec![1.0],
                denominator: vec![1.0, 9.0],
                kappa: 1.0,
            },
            diffuse_per_sr: 0.0,
        };
        let form = IsfModel::new(
            Form::Curves,
            Basis::Monomial,
            1e-3,
            [channel.clone(), channel.clone(), channel],
        );
        let mut samples = ElogSamples::default();
        let mut rng = SplitMix64::new(3);
        while samples.len() < 4000 {
            let (r, s) = (rng.uniform(), rng.uniform() * 0.5);
            let t = 1.0 - r - s;
            if t < 0.05 {
                continue;
            }
            // Noise of 2 % on the measurement: a correction cannot predict it.
            let noise = 1.0 + 0.02 * (rng.uniform() - 0.5);
            samples.r.push(r);
            samples.s.push(s);
            samples.cos_in.push(t.sqrt());
            samples.cos_out.push(t.sqrt());
            samples
                .rho
                .push([form.channels[0].sigma(r, s) / t * noise; 3]);
        }
        let scorer = ChannelScorer::new(&samples, 0, 1e-3);
        assert!(
            fit_channel(&form, 0, &scorer.every_from(0, 2), &scorer.every_from(1, 2)).is_none()
        );
    }
}
