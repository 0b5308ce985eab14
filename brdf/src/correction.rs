//! The log-polynomial correction of a channel: a smooth factor exp(S(u, w)) over any ISF
//! form, in the coordinates of the (r, s) floor (SPEC §10), u = r/(1 − s) and w = s^¼.
//!
//! A boundary-curves lobe is rank one in (u, s): σ_s(s)·σ_r(u)/σ(0, 0). A real
//! material's σ is not, and what the rank-one form cannot hold is a few per cent
//! everywhere, which a log-compressed image shows. The correction holds it:
//!
//!   σ̃_corrected(r, s) = σ̃(r, s)·exp(clamp(S(u, w), −S_MAX, S_MAX)),
//!   S(u, w) = Σ_k c_k·T_{a_k}(2u − 1)·T_{b_k}(2w − 1),  a_k + b_k ≤ degree,
//!
//! with T the Chebyshev polynomials. The factor is positive and finite by construction,
//! so a corrected σ̃ is never negative where σ̃ is not, and the clamp bounds what any
//! stored document (a hand-edited one included) can do to it.

use crate::basis::terms_2d;
use crate::error::{BrdfError, Result};
use crate::isf::contract;

/// |S| is clamped to this at evaluation: the factor lies in [e^−2, e²].
pub const S_MAX: f64 = 2.0;
/// The highest degree a stored correction may have.
pub const MAX_DEGREE: u32 = 16;

/// exp(S(u, w)) of one channel, S a Chebyshev polynomial of total degree `degree`.
#[derive(Debug, Clone, PartialEq)]
pub struct LogCorrection {
    degree: u32,
    /// Exponent pairs (a, b) of T_a(2u − 1)·T_b(2w − 1), in the order of `coefficients`.
    terms: Vec<[u32; 2]>,
    coefficients: Vec<f64>,
    /// The same coefficients by (a, b) in a (degree + 1)² table, for evaluation.
    table: Vec<f64>,
}

/// The correction's coordinates of (r, s): u = r/(1 − s) and w = s^¼, both in [0, 1].
pub fn coordinates(r: f64, s: f64) -> (f64, f64) {
    (contract(r, s), s.clamp(0.0, 1.0).sqrt().sqrt())
}

/// The side of the table of a correction of degree ≤ 8.
const SMALL: usize = 9;

/// The side of the (zero-padded) coefficient table of a correction of `degree`.
fn table_side(degree: u32) -> usize {
    if (degree as usize) < SMALL {
        SMALL
    } else {
        MAX_DEGREE as usize + 1
    }
}

/// T_0(2x − 1), …, T_{N−1}(2x − 1) in a fixed array: `basis::eval_1d`'s recurrence,
/// with the length known at compile time (1.6× faster than calling it, measured on
/// `exponent`, which a report runs millions of times).
fn chebyshev_array<const N: usize>(x: f64) -> [f64; N] {
    let mut out = [0.0; N];
    let y = 2.0 * x - 1.0;
    out[0] = 1.0;
    out[1] = y;
    for k in 2..N {
        out[k] = 2.0 * y * out[k - 1] - out[k - 2];
    }
    out
}

/// Σ_b T_b(w)·Σ_a T_a(u)·table[a][b] for an N × N table (0 for a table of another
/// size, which `from_parts` never builds).
fn exponent_fixed<const N: usize>(table: &[f64], u: f64, w: f64) -> f64 {
    let (rows, rest) = table.as_chunks::<N>();
    if rows.len() != N || !rest.is_empty() {
        return 0.0;
    }
    let (tu, tw) = (chebyshev_array::<N>(u), chebyshev_array::<N>(w));
    let mut v = [0.0; N];
    for (row, ta) in rows.iter().zip(tu) {
        for b in 0..N {
            v[b] += ta * row[b];
        }
    }
    let mut sum = 0.0;
    for b in 0..N {
        sum += v[b] * tw[b];
    }
    sum
}

impl LogCorrection {
    /// The correction with every term of total degree ≤ `degree` (at most
    /// [`MAX_DEGREE`]) and these coefficients, one per term in `terms_2d` order.
    pub fn new(degree: u32, coefficients: Vec<f64>) -> LogCorrection {
        let degree = degree.min(MAX_DEGREE);
        let mut terms = terms_2d(degree);
        terms.truncate(coefficients.len());
        let mut coefficients = coefficients;
        coefficients.truncate(terms.len());
        Self::from_parts(degree, terms, coefficients)
    }

    fn from_parts(degree: u32, terms: Vec<[u32; 2]>, coefficients: Vec<f64>) -> LogCorrection {
        let side = table_side(degree);
        let mut table = vec![0.0; side * side];
        for ([a, b], c) in terms.iter().zip(&coefficients) {
            table[*a as usize * side + *b as usize] += c;
        }
        LogCorrection {
            degree,
            terms,
            coefficients,
            table,
        }
    }

    /// Checks a stored correction: finite coefficients, one per term, terms within the
    /// degree, the degree at most [`MAX_DEGREE`].
    pub fn checked(
        degree: u32,
        terms: &[[u32; 2]],
        coefficients: &[f64],
        what: &str,
    ) -> Result<LogCorrection> {
        let bad = |m: String| Err(BrdfError::InvalidMaterial(format!("{what}: {m}")));
        if degree > MAX_DEGREE {
            return bad(format!("degree {degree} is above the maximum {MAX_DEGREE}"));
        }
        if terms.len() != coefficients.len() {
            return bad(format!(
                "{} terms but {} coefficients",
                terms.len(),
                coefficients.len()
            ));
        }
        if let Some([a, b]) = terms.iter().find(|[a, b]| a + b > degree) {
            return bad(format!("term ({a}, {b}) is above the degree {degree}"));
        }
        if let Some(c) = coefficients.iter().find(|c| !c.is_finite()) {
            return bad(format!("coefficient {c} is not finite"));
        }
        Ok(Self::from_parts(
            degree,
            terms.to_vec(),
            coefficients.to_vec(),
        ))
    }

    /// The total degree of S.
    pub fn degree(&self) -> u32 {
        self.degree
    }

    /// The exponent pairs (a, b) of the terms, in the order of [`Self::coefficients`].
    pub fn terms(&self) -> &[[u32; 2]] {
        &self.terms
    }

    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// S(u, w), unclamped: Σ_b T_b(2w − 1)·v_b with v_b = Σ_a T_a(2u − 1)·c_ab.
    pub fn exponent(&self, u: f64, w: f64) -> f64 {
        // A renderer's table and a report evaluate this millions of times: up to
        // degree 8 (what the fit writes) the table is 9 × 9 instead of 17 × 17, and
        // every loop has a length known at compile time.
        if table_side(self.degree) == SMALL {
            return exponent_fixed::<SMALL>(&self.table, u, w);
        }
        exponent_fixed::<{ MAX_DEGREE as usize + 1 }>(&self.table, u, w)
    }

    /// exp(clamp(S, −S_MAX, S_MAX)) at (r, s): what σ̃ is multiplied by.
    pub fn factor(&self, r: f64, s: f64) -> f64 {
        let (u, w) = coordinates(r, s);
        let e = self.exponent(u, w);
        // A NaN exponent cannot come from finite coefficients; map it to no correction.
        if e.is_nan() {
            1.0
        } else {
            e.clamp(-S_MAX, S_MAX).exp()
        }
    }

    /// A clamped σ ≥ 0 at (r, s), corrected: σ·factor, and 0 left as it is (without
    /// evaluating S).
    pub fn apply(&self, sigma: f64, r: f64, s: f64) -> f64 {
        if sigma > 0.0 {
            sigma * self.factor(r, s)
        } else {
            sigma
        }
    }

    /// Stored coefficients.
    pub fn coefficient_count(&self) -> usize {
        self.coefficients.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_values_match_the_closed_form() {
        for x in [0.0, 0.1, 0.5, 0.93, 1.0] {
            let y: f64 = 2.0 * x - 1.0;
            for (k, t) in chebyshev_array::<7>(x).iter().enumerate() {
                // T_k(cos θ) = cos kθ.
                let want = (k as f64 * y.acos()).cos();
                assert!((t - want).abs() < 1e-12, "T_{k}({y}) = {t}, want {want}");
            }
        }
    }

    #[test]
    fn a_zero_correction_is_the_identity_and_any_factor_is_bounded() {
        let zero = LogCorrection::new(4, vec![0.0; 15]);
        assert_eq!(zero.factor(0.3, 0.2), 1.0);
        // A wild correction still gives a finite factor within [e^−2, e²].
        let wild = LogCorrection::new(3, vec![1e6, -3e5, 7e4, 1.0, 2.0, 3.0, -4.0, 5.0, 6.0, 7.0]);
        for r in [0.0, 0.2, 0.7, 1.0] {
            for s in [0.0, 0.01, 0.5, 1.0] {
                let f = wild.factor(r, s);
                assert!(
                    f.is_finite() && f >= (-S_MAX).exp() && f <= S_MAX.exp(),
                    "{f}"
                );
            }
        }
    }

    #[test]
    fn one_term_evaluates_as_its_product() {
        // c·T_2(2u − 1)·T_1(2w − 1), read at the (r, s) of u = 0.25 and w = 0.5.
        let terms = vec![[2, 1]];
        let k = LogCorrection::checked(3, &terms, &[0.3], "test").unwrap();
        let (r, s) = (0.25 * (1.0 - 0.0625), 0.0625);
        let (u, w) = coordinates(r, s);
        assert!(
            (u - 0.25).abs() < 1e-12 && (w - 0.5).abs() < 1e-12,
            "{u} {w}"
        );
        // T_2(−0.5) = 2·0.25 − 1 = −0.5, T_1(0) = 0: take w off the zero, w = 0.75.
        assert!((k.exponent(u, w) - 0.0).abs() < 1e-12);
        let want = 0.3 * (-0.5) * 0.5;
        assert!((k.exponent(0.25, 0.75) - want).abs() < 1e-12);
    }

    /// A corrected material survives the JSON document bit for bit, keeps the factor
    /// in its value and writes no field where a channel has none.
    #[test]
    fn corrected_materials_round_trip_through_the_document() {
        use crate::model::{ChannelSigma, IsfModel, Rational1};
        use proto::{Basis, Form};
        let curve = |den: f64| Rational1 {
            basis: Basis::Chebyshev,
            numerator: vec![0.5, -0.5],
            denominator: vec![1.0 + den, den],
            kappa: 0.3,
        };
        let channel = ChannelSigma::Curves {
            sigma00: 1.0,
            r_curve: curve(0.5),
            s_curve: curve(2.0),
            diffuse_per_sr: 0.1,
        };
        let k = LogCorrection::new(2, vec![0.05, -0.1, 0.2, 0.01, 0.03, -0.07]);
        let mut model = IsfModel::new(
            Form::Curves,
            Basis::Chebyshev,
            0.01,
            [channel.clone(), channel.clone(), channel],
        );
        model.corrections[1] = Some(k.clone());
        for (r, s) in [(0.0, 0.0), (0.2, 0.1), (0.6, 0.3)] {
            let plain = model.channels[1].sigma(r, s);
            assert!((model.sigma(r, s)[1] - plain * k.factor(r, s)).abs() < 1e-15);
            assert_eq!(model.sigma(r, s)[0], plain);
        }
        assert_eq!(model.coefficient_count(1), model.coefficient_count(0) + 6);
        let provenance = proto::Provenance {
            source_sha256: String::new(),
            source_format: "test".into(),
            source_name: None,
            conversion: None,
            settings: crate::fit::FitOptions::default().settings(),
            errors: Vec::new(),
            generator: "test".into(),
        };
        let doc = model.to_material(None, provenance, [[0.0; 2]; 3]);
        let json = serde_json::to_string(&doc).expect("json");
        let value: serde_json::Value = serde_json::from_str(&json).expect("value");
        assert!(value["channels"][0].get("correction").is_none());
        assert_eq!(value["channels"][1]["correction"]["degree"], 2);
        let back: proto::IsfMaterial = serde_json::from_str(&json).expect("parse");
        assert_eq!(IsfModel::from_material(&back).expect("valid"), model);
        // The editable form keeps the correction or folds it into the curves, whichever
        // renders closer; a channel without one never gains one.
        let edited = model.to_bezier().expect("curves convert");
        assert!(edited.corrections[0].is_none() && edited.corrections[2].is_none());
        // A stored correction that is out of bounds is refused with where it is.
        let mut bad = back.clone();
        bad.channels[1]
            .correction
            .as_mut()
            .expect("stored")
            .coefficients[0] = f64::INFINITY;
        let e = IsfModel::from_material(&bad).unwrap_err().to_string();
        assert!(e.contains("correction") && e.contains("not finite"), "{e}");
    }

    #[test]
    fn bad_stored_corrections_are_refused_with_what_is_wrong() {
        let e = LogCorrection::checked(2, &[[0, 0], [2, 1]], &[0.0, 1.0], "channel r correction")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("channel r correction") && e.contains("(2, 1)"),
            "{e}"
        );
        let e = LogCorrection::checked(1, &[[0, 0]], &[f64::NAN], "c")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not finite"), "{e}");
        let e = LogCorrection::checked(1, &[[0, 0]], &[], "c")
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 terms but 0"), "{e}");
        assert!(LogCorrection::checked(40, &[], &[], "c").is_err());
    }
}
