//! Polynomial bases for the rational models (SPEC §4): shifted Chebyshev (default,
//! well conditioned), Bernstein and monomial, in 1-D on [0, 1] and in 2-D on the
//! triangle r, s ≥ 0, r + s ≤ 1 with terms of total degree ≤ n.

pub use proto::Basis;

/// The 2-D term order: by total degree d = 0..=n, then b = 0..=d, a = d − b, giving
/// (0,0), (1,0), (0,1), (2,0), (1,1), (0,2), … as exponent pairs (a, b) of (r, s).
pub fn terms_2d(degree: u32) -> Vec<[u32; 2]> {
    let mut out = Vec::with_capacity(count_2d(degree));
    for d in 0..=degree {
        for b in 0..=d {
            out.push([d - b, b]);
        }
    }
    out
}

/// (n + 1)(n + 2)/2 terms of total degree ≤ n.
pub fn count_2d(degree: u32) -> usize {
    let n = degree as usize;
    (n + 1) * (n + 2) / 2
}

/// Writes b_0(x) … b_n(x) into `out` (length n + 1).
pub fn eval_1d(basis: Basis, degree: u32, x: f64, out: &mut [f64]) {
    let n = degree as usize;
    debug_assert_eq!(out.len(), n + 1);
    match basis {
        // T_0 = 1, T_1 = y, T_{k+1} = 2y·T_k − T_{k−1}, with y = 2x − 1.
        Basis::Chebyshev => {
            let y = 2.0 * x - 1.0;
            out[0] = 1.0;
            if n >= 1 {
                out[1] = y;
            }
            for k in 2..=n {
                out[k] = 2.0 * y * out[k - 1] - out[k - 2];
            }
        }
        // C(n,k)·x^k·(1 − x)^(n−k), built by the de Casteljau-style recurrence
        // B^{m}_k = (1 − x)·B^{m−1}_k + x·B^{m−1}_{k−1}, which stays in [0, 1].
        Basis::Bernstein => {
            out.iter_mut().for_each(|v| *v = 0.0);
            out[0] = 1.0;
            for m in 1..=n {
                for k in (0..=m).rev() {
                    let left = if k > 0 { out[k - 1] } else { 0.0 };
                    out[k] = (1.0 - x) * out[k] + x * left;
                }
            }
        }
        Basis::Monomial => {
            let mut p = 1.0;
            for v in out.iter_mut() {
                *v = p;
                p *= x;
            }
        }
    }
}

/// Writes every 2-D term of `terms_2d(degree)` at (r, s) into `out`.
pub fn eval_2d(basis: Basis, degree: u32, r: f64, s: f64, out: &mut [f64]) {
    let n = degree as usize;
    debug_assert_eq!(out.len(), count_2d(degree));
    let mut br = [0.0f64; 32];
    let mut bs = [0.0f64; 32];
    match basis {
        // T_a(2r − 1)·T_b(2s − 1) and r^a·s^b: products of 1-D bases.
        Basis::Chebyshev | Basis::Monomial => {
            eval_1d(basis, degree, r, &mut br[..=n]);
            eval_1d(basis, degree, s, &mut bs[..=n]);
            let mut i = 0;
            for d in 0..=n {
                for b in 0..=d {
                    out[i] = br[d - b] * bs[b];
                    i += 1;
                }
            }
        }
        // Triangle Bernstein of degree n: n!/(a! b! c!)·r^a·s^b·t^c, t = 1 − r − s.
        Basis::Bernstein => {
            let t = (1.0 - r - s).max(0.0);
            let mut pr = [1.0f64; 32];
            let mut ps = [1.0f64; 32];
            let mut pt = [1.0f64; 32];
            for k in 1..=n {
                pr[k] = pr[k - 1] * r;
                ps[k] = ps[k - 1] * s;
                pt[k] = pt[k - 1] * t;
            }
            let fact = |k: usize| (1..=k).map(|x| x as f64).product::<f64>();
            let nf = fact(n);
            let mut i = 0;
            for d in 0..=n {
                for b in 0..=d {
                    let a = d - b;
                    let c = n - a - b;
                    out[i] = nf / (fact(a) * fact(b) * fact(c)) * pr[a] * ps[b] * pt[c];
                    i += 1;
                }
            }
        }
    }
}

/// The highest degree the evaluators support.
pub const MAX_DEGREE: u32 = 31;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_matches_cosine_definition() {
        let mut out = [0.0; 8];
        for &x in &[0.0, 0.13, 0.5, 0.97, 1.0] {
            eval_1d(Basis::Chebyshev, 7, x, &mut out);
            let theta = (2.0 * x - 1.0f64).acos();
            for (k, v) in out.iter().enumerate() {
                assert!((v - (k as f64 * theta).cos()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bernstein_partitions_unity() {
        let mut out1 = [0.0; 7];
        let mut out2 = vec![0.0; count_2d(5)];
        for &(r, s) in &[(0.1, 0.2), (0.0, 0.0), (0.5, 0.5), (0.3, 0.0)] {
            eval_1d(Basis::Bernstein, 6, r, &mut out1);
            assert!((out1.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!((out1[2] - 15.0 * r * r * (1.0 - r).powi(4)).abs() < 1e-12);
            eval_2d(Basis::Bernstein, 5, r, s, &mut out2);
            assert!((out2.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn term_order_and_monomials() {
        assert_eq!(
            terms_2d(2),
            vec![[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
        );
        let mut out = vec![0.0; 6];
        eval_2d(Basis::Monomial, 2, 0.3, 0.7, &mut out);
        let expect = [1.0, 0.3, 0.7, 0.09, 0.21, 0.49];
        assert!(out.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12));
    }
}
