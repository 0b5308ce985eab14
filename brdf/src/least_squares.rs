//! Nonlinear least squares by residual function, for the `levenberg-marquardt` crate:
//! a problem says only its residuals at any point ([`Residuals`]); [`Numeric`] holds the
//! point the solver moves and differentiates by central differences (h = 1e-5 in the
//! problem's unbounded variables, one column per parallel task). The analytic fits
//! (`analytic_fit`) and the OpenPBR approximation (`interchange::fit`) share it.

use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;

/// A least-squares problem: its residuals at `x`.
pub(crate) trait Residuals: Sync {
    fn residuals_at(&self, x: &[f64]) -> Vec<f64>;
}

/// `problem` at the point `x`, as the solver sees it.
pub(crate) struct Numeric<P> {
    pub problem: P,
    pub x: DVector<f64>,
}

impl<P: Residuals> LeastSquaresProblem<f64, Dyn, Dyn> for Numeric<P> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    /// `None` (a step the solver refuses) where a residual is not finite.
    fn residuals(&self) -> Option<DVector<f64>> {
        let r = self.problem.residuals_at(self.x.as_slice());
        r.iter()
            .all(|v| v.is_finite())
            .then(|| DVector::from_vec(r))
    }

    /// ∂r_i/∂x_k ≈ (r_i(x + h e_k) − r_i(x − h e_k)) / 2h.
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let h = 1e-5;
        let columns: Vec<Vec<f64>> = (0..self.x.len())
            .into_par_iter()
            .map(|k| {
                let mut x = self.x.as_slice().to_vec();
                x[k] += h;
                let plus = self.problem.residuals_at(&x);
                x[k] -= 2.0 * h;
                let minus = self.problem.residuals_at(&x);
                plus.iter()
                    .zip(&minus)
                    .map(|(p, q)| (p - q) / (2.0 * h))
                    .collect()
            })
            .collect();
        let rows = columns.first().map_or(0, Vec::len);
        let j = DMatrix::from_fn(rows, columns.len(), |i, k| columns[k][i]);
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use levenberg_marquardt::LevenbergMarquardt;

    /// y = a·exp(b t) from exact data: (a, b) found again.
    #[test]
    fn fits_an_exponential() {
        struct Exp(Vec<(f64, f64)>);
        impl Residuals for Exp {
            fn residuals_at(&self, x: &[f64]) -> Vec<f64> {
                self.0
                    .iter()
                    .map(|(t, y)| x[0] * (x[1] * t).exp() - y)
                    .collect()
            }
        }
        let data = (0..20).map(|i| {
            let t = i as f64 / 10.0;
            (t, 2.0 * (-1.5 * t).exp())
        });
        let (solved, _) = LevenbergMarquardt::new().minimize(Numeric {
            problem: Exp(data.collect()),
            x: DVector::from_vec(vec![1.0, 0.0]),
        });
        assert!(
            (solved.x[0] - 2.0).abs() < 1e-6 && (solved.x[1] + 1.5).abs() < 1e-6,
            "{}",
            solved.x
        );
    }
}
