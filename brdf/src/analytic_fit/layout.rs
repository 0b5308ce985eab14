//! How an analytic fit's parameters sit in the solver's vector: kd per channel, then per
//! lobe ks per channel, the shape and f0, each mapped from an unbounded variable onto its
//! physical range (a logistic map, log-spaced for exponents).

use super::*;

pub(super) fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

/// Maps an unbounded variable onto [lo, hi] (log-spaced when `log`).
pub(super) fn to_range(u: f64, lo: f64, hi: f64, log: bool) -> f64 {
    let t = logistic(u);
    if log {
        (lo.ln() + t * (hi.ln() - lo.ln())).exp()
    } else {
        lo + t * (hi - lo)
    }
}

pub(super) fn from_range(p: f64, lo: f64, hi: f64, log: bool) -> f64 {
    let t = if log {
        (p.ln() - lo.ln()) / (hi.ln() - lo.ln())
    } else {
        (p - lo) / (hi - lo)
    };
    let t = t.clamp(1e-6, 1.0 - 1e-6);
    (t / (1.0 - t)).ln()
}

/// (c_xy, c_z) of a Lafortune lobe with axis κ = c_xy/c_z, scaled so that
/// max(|c_xy|, c_z) = 1: (κ, 1) for |κ| ≤ 1, (sign κ, 1/|κ|) beyond.
pub(super) fn lafortune_axis(kappa: f64) -> (f64, f64) {
    if kappa.abs() <= 1.0 {
        (kappa, 1.0)
    } else {
        (kappa.signum(), 1.0 / kappa.abs())
    }
}

/// One decoded lobe: ks per channel, the shape parameters, f0.
pub(super) type Lobe = (Vec<f64>, Vec<f64>, f64);

/// Parameter layout for `channels` channels fitted together with one lobe shape.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub(super) model: ModelKind,
    pub(super) lobes: usize,
    pub(super) channels: usize,
}

pub(super) const KD_MAX: f64 = 1.0;
pub(super) const KS_MAX: f64 = 50.0;

impl Layout {
    /// kd per channel, then per lobe: ks per channel, shape, f0.
    pub(super) fn count(&self) -> usize {
        let per_lobe =
            self.channels + self.model.shape_params().len() + self.model.has_f0() as usize;
        self.channels
            + if self.model == ModelKind::Lambert {
                0
            } else {
                self.lobes * per_lobe
            }
    }

    /// The models of each channel group: `kd`, and per lobe (ks, shape, f0).
    pub(super) fn decode(&self, x: &[f64]) -> (Vec<f64>, Vec<Lobe>) {
        let kd: Vec<f64> = x[..self.channels]
            .iter()
            .map(|&u| to_range(u, 0.0, KD_MAX, false))
            .collect();
        let mut k = self.channels;
        let mut lobes = Vec::new();
        if self.model != ModelKind::Lambert {
            let ks_max = self.model.ks_max();
            for _ in 0..self.lobes {
                let ks: Vec<f64> = x[k..k + self.channels]
                    .iter()
                    .map(|&u| to_range(u, 0.0, ks_max, false))
                    .collect();
                k += self.channels;
                let shape: Vec<f64> = self
                    .model
                    .shape_params()
                    .iter()
                    .map(|&(_, lo, hi, log)| {
                        k += 1;
                        to_range(x[k - 1], lo, hi, log)
                    })
                    .collect();
                let f0 = if self.model.has_f0() {
                    k += 1;
                    to_range(x[k - 1], 0.0, 1.0, false)
                } else {
                    1.0
                };
                lobes.push((ks, shape, f0));
            }
        }
        (kd, lobes)
    }

    /// Analytic models (one per lobe; the first carries kd) for channel values `rgb(i)`.
    pub(super) fn models(
        &self,
        x: &[f64],
        channel_of: impl Fn(usize) -> usize,
    ) -> Vec<AnalyticModel> {
        let (kd, lobes) = self.decode(x);
        let rgb = |v: &[f64]| -> Rgb { std::array::from_fn(|c| v[channel_of(c)]) };
        let kd = rgb(&kd);
        if self.model == ModelKind::Lambert {
            return vec![AnalyticModel::Lambert { kd }];
        }
        lobes
            .iter()
            .enumerate()
            .map(|(i, (ks, shape, f0))| {
                let kd = if i == 0 { kd } else { [0.0; 3] };
                self.model.build(kd, rgb(ks), shape, *f0)
            })
            .collect()
    }

    /// A start: kd from the dimmest samples, ks 0.5, the given shape for the first lobe
    /// ([`ModelKind::second_start`] for the second), f0 0.5.
    pub(super) fn start(&self, kd0: &[f64], shape0: &[f64]) -> Vec<f64> {
        let mut x: Vec<f64> = kd0
            .iter()
            .map(|&k| from_range(k.clamp(1e-3, KD_MAX * 0.99), 0.0, KD_MAX, false))
            .collect();
        if self.model != ModelKind::Lambert {
            let ks_max = self.model.ks_max();
            for lobe in 0..self.lobes {
                x.extend(
                    (0..self.channels)
                        .map(|_| from_range(0.5_f64.min(0.5 * ks_max), 0.0, ks_max, false)),
                );
                let shape = if lobe == 0 {
                    shape0.to_vec()
                } else {
                    self.model.second_start(shape0)
                };
                for (&v, &(_, lo, hi, log)) in shape.iter().zip(self.model.shape_params()) {
                    // Inside the range: the logistic map's ends are at infinity.
                    let margin = 0.01 * (hi - lo);
                    let v = if log {
                        v.clamp(lo * 1.01, hi * 0.99)
                    } else {
                        v.clamp(lo + margin, hi - margin)
                    };
                    x.push(from_range(v, lo, hi, log));
                }
                if self.model.has_f0() {
                    x.push(from_range(0.5, 0.0, 1.0, false));
                }
            }
        }
        x
    }
}
