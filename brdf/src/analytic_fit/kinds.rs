//! The analytic models an analytic fit can fit, by name, with what the solver needs to
//! know of each (its albedo names and bounds, its lobe-shape parameters and ranges, its
//! starts), and the objectives it can minimise.

use crate::analytic::{AnalyticModel, LafortuneLobe, Rgb};
use crate::error::{BrdfError, Result};

use super::layout::{KS_MAX, lafortune_axis};

/// The models that can be fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    Lambert,
    BlinnPhong,
    CookTorrance,
    Ggx,
    Ward,
    AshikhminShirley,
    Lafortune,
}

impl ModelKind {
    pub const NAMES: [&'static str; 7] = [
        "lambert",
        "blinn-phong",
        "cook-torrance",
        "ggx",
        "ward",
        "ashikhmin-shirley",
        "lafortune",
    ];

    pub fn parse(name: &str) -> Result<ModelKind> {
        Ok(match name {
            "lambert" => ModelKind::Lambert,
            "blinn-phong" | "blinn" => ModelKind::BlinnPhong,
            "cook-torrance" => ModelKind::CookTorrance,
            "ggx" => ModelKind::Ggx,
            "ward" => ModelKind::Ward,
            "ashikhmin-shirley" => ModelKind::AshikhminShirley,
            "lafortune" => ModelKind::Lafortune,
            other => {
                return Err(BrdfError::param(
                    "model",
                    format!("{other:?} cannot be fitted; use one of {:?}", Self::NAMES),
                ));
            }
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Lambert => "lambert",
            ModelKind::BlinnPhong => "blinn-phong",
            ModelKind::CookTorrance => "cook-torrance",
            ModelKind::Ggx => "ggx",
            ModelKind::Ward => "ward",
            ModelKind::AshikhminShirley => "ashikhmin-shirley",
            ModelKind::Lafortune => "lafortune",
        }
    }

    /// The conventional names of the diffuse and specular albedos.
    pub(super) fn albedo_names(self) -> (&'static str, &'static str) {
        match self {
            ModelKind::AshikhminShirley => ("rd", "rs"),
            ModelKind::Lafortune => ("kd", "weight"),
            _ => ("kd", "ks"),
        }
    }

    /// Upper bound of the specular albedo: Ashikhmin–Shirley's rs is a reflectance.
    pub(super) fn ks_max(self) -> f64 {
        match self {
            ModelKind::AshikhminShirley => 1.0,
            ModelKind::Lafortune => 1e3,
            _ => KS_MAX,
        }
    }

    /// The lobe-shape parameters: name, range, log-spaced.
    pub(super) fn shape_params(self) -> &'static [(&'static str, f64, f64, bool)] {
        match self {
            ModelKind::Lambert => &[],
            ModelKind::BlinnPhong | ModelKind::AshikhminShirley => &[("exponent", 1.0, 1e5, true)],
            ModelKind::CookTorrance => &[("roughness", 1e-3, 1.0, true)],
            ModelKind::Ggx | ModelKind::Ward => &[("alpha", 1e-3, 1.0, true)],
            // The lobe axis κ = c_xy/c_z, with max(|c_xy|, c_z) = 1 (`lafortune_axis`):
            // |c_xy|, c_z ≤ 1 keep the dot product ≤ 1 (Cauchy–Schwarz on
            // (|l_xy|, l_z)·(|v_xy|, v_z)), so dotⁿ never overflows, while the peak still
            // reaches 1; the scale (c_xy, c_z) would share with the weight is the
            // weight's alone, so every parameter is identifiable. κ < 0 is a forward
            // (specular) lobe, κ > 0 a retro-reflective one.
            ModelKind::Lafortune => &[("axis", -4.0, 4.0, false), ("exponent", 1.0, 1e4, true)],
        }
    }

    /// The first lobe's shape at each solver start (one start each).
    pub(super) fn starts(self) -> Vec<Vec<f64>> {
        let each = |v: &[f64]| v.iter().map(|&x| vec![x]).collect();
        match self {
            ModelKind::Lambert => vec![vec![]],
            ModelKind::BlinnPhong | ModelKind::AshikhminShirley => each(&[10.0, 100.0, 1000.0]),
            // A sharp start too: from 0.03 the solver cannot reach a mirror-like lobe
            // (α ≈ 0.005), whose samples all sit in the first θ_h bins.
            ModelKind::CookTorrance | ModelKind::Ward => each(&[0.008, 0.05, 0.15, 0.4]),
            ModelKind::Ggx => each(&[0.006, 0.03, 0.15, 0.4]),
            // Forward lobes of two widths, and a retro-reflective one.
            ModelKind::Lafortune => vec![vec![-1.0, 20.0], vec![-1.0, 300.0], vec![1.0, 20.0]],
        }
    }

    /// The second lobe's start from the first's, so the two start apart: three times
    /// sharper, or for Lafortune the opposite direction (forward ↔ retro).
    pub(super) fn second_start(self, first: &[f64]) -> Vec<f64> {
        match self {
            ModelKind::Lafortune => vec![-first[0], first[1]],
            _ => first
                .iter()
                .zip(self.shape_params())
                .map(|(&v, &(_, _, hi, _))| (v * 3.0).min(hi * 0.9))
                .collect(),
        }
    }

    /// The analytic model of one lobe from its decoded parameters (`shape` in the order
    /// of [`ModelKind::shape_params`]).
    pub(super) fn build(self, kd: Rgb, ks: Rgb, shape: &[f64], f0: f64) -> AnalyticModel {
        let s = |i: usize| shape.get(i).copied().unwrap_or(0.0);
        match self {
            ModelKind::Lambert => AnalyticModel::Lambert { kd },
            ModelKind::BlinnPhong => AnalyticModel::BlinnPhong {
                kd,
                ks,
                exponent: s(0),
                f0,
            },
            ModelKind::CookTorrance => AnalyticModel::CookTorrance {
                kd,
                ks,
                roughness: s(0),
                f0,
            },
            ModelKind::Ggx => AnalyticModel::Ggx {
                kd,
                ks,
                alpha: s(0),
                f0,
            },
            ModelKind::Ward => AnalyticModel::Ward {
                kd,
                ks,
                alpha: s(0),
            },
            ModelKind::AshikhminShirley => AnalyticModel::AshikhminShirley {
                rd: kd,
                rs: ks,
                exponent: s(0),
            },
            ModelKind::Lafortune => AnalyticModel::Lafortune {
                kd,
                lobes: vec![LafortuneLobe {
                    c_xy: lafortune_axis(s(0)).0,
                    c_z: lafortune_axis(s(0)).1,
                    exponent: s(1),
                    weight: ks,
                }],
            },
        }
    }

    /// Whether the model has a Schlick `f0`.
    pub(super) fn has_f0(self) -> bool {
        matches!(
            self,
            ModelKind::BlinnPhong | ModelKind::CookTorrance | ModelKind::Ggx
        )
    }
}

/// Which error the solver minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    NganCosine,
    Isf,
}

impl Objective {
    pub fn parse(name: &str) -> Result<Objective> {
        match name {
            "ngan" | "cosine" => Ok(Objective::NganCosine),
            "isf" => Ok(Objective::Isf),
            other => Err(BrdfError::param(
                "objective",
                format!("{other:?}: expected ngan or isf"),
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Objective::NganCosine => "ngan",
            Objective::Isf => "isf",
        }
    }
}
