//! The materials a scene can hold, evaluated two ways: in f64 by the `brdf` crate (the
//! CPU reference) and as generated WGSL on the GPU. Fitted ISF materials render with
//! eq. 3.2, σ(r, s)·ψ_ε(cos θ_o); analytic and measured ones with ρ·cos θ_l.

use std::sync::Arc;

use brdf::analytic::{AnalyticModel, Brdf as _};
use brdf::geometry::Vec3;
use brdf::highlight::Highlight;
use brdf::merl::MerlBrdf;
use brdf::model::IsfModel;
use proto::{AnalyticMaterial, IsfMaterial, MaterialDocument};

use crate::codegen::{self, ExportTarget, Generated, Numbers};
use crate::error::{RenderError, Result};

/// A material ready to render.
#[derive(Debug, Clone)]
pub enum RenderMaterial {
    /// A fitted (or edited) ISF material.
    Isf(Box<IsfModel>),
    /// An analytic BRDF: the sum of these terms (a second lobe, a channel fitted on
    /// its own, is another term).
    Analytic(Vec<AnalyticModel>),
    /// Raw measured MERL data, interpolated trilinearly between its bins.
    Measured(Arc<MerlBrdf>),
    /// A sketched highlight asset plus its diffuse term.
    Highlight(Arc<Highlight>),
}

impl RenderMaterial {
    /// A measurement as the measured reference a fit is judged against: MERL tables
    /// render by trilinear interpolation between their bins (an unmeasured bin, e.g. an
    /// RGL file's beyond its 85° cut-off, renders black); a scattered sample list has no
    /// table to look up.
    pub fn measured(m: brdf::Measurement) -> Result<Self> {
        match m {
            brdf::Measurement::Merl(m) => Ok(RenderMaterial::Measured(Arc::new(m))),
            _ => Err(RenderError::Material(
                "only MERL measurements render as references; this one is a sample list".into(),
            )),
        }
    }

    /// Validates a stored ISF document.
    pub fn from_isf(doc: &IsfMaterial) -> Result<Self> {
        Ok(RenderMaterial::Isf(Box::new(IsfModel::from_material(doc)?)))
    }

    /// An analytic model from `specula synth`-style named parameters.
    pub fn analytic(model: &str, params: &[(String, String)]) -> Result<Self> {
        Ok(RenderMaterial::Analytic(vec![AnalyticModel::from_params(
            model, params,
        )?]))
    }

    /// Validates a stored analytic document.
    pub fn from_analytic(doc: &AnalyticMaterial) -> Result<Self> {
        Ok(RenderMaterial::Analytic(brdf::analytic_fit::models_of(
            doc,
        )?))
    }

    /// Validates a highlight asset.
    pub fn from_highlight(asset: &proto::HighlightAsset) -> Result<Self> {
        Ok(RenderMaterial::Highlight(Arc::new(
            brdf::highlight_asset::from_asset(asset)?,
        )))
    }

    /// Validates a library material's document, of either kind.
    pub fn from_document(doc: &MaterialDocument) -> Result<Self> {
        match doc {
            MaterialDocument::Isf(m) => Self::from_isf(m),
            MaterialDocument::Analytic(m) => Self::from_analytic(m),
        }
    }

    /// What a renderer multiplies incident radiance by, in the local frame (n = z).
    pub fn cos_weighted(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        match self {
            RenderMaterial::Isf(m) => m.eval_cosine_weighted(dir_in, dir_out),
            RenderMaterial::Analytic(terms) => {
                let mut sum = [0.0; 3];
                for t in terms {
                    let rho = t.eval(dir_in, dir_out);
                    (0..3).for_each(|c| sum[c] += rho[c] * dir_in.z.max(0.0));
                }
                sum
            }
            RenderMaterial::Measured(m) => {
                if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
                    [0.0; 3]
                } else {
                    m.eval_trilinear(dir_in, dir_out).map(|v| v * dir_in.z)
                }
            }
            RenderMaterial::Highlight(h) => h.eval(dir_in, dir_out).map(|v| v * dir_in.z.max(0.0)),
        }
    }

    /// ρ(l, v) in sr⁻¹: [`RenderMaterial::cos_weighted`] without the cosine (0 below
    /// the horizon).
    pub fn brdf(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        self.cos_weighted(dir_in, dir_out).map(|v| v / dir_in.z)
    }

    /// The material as an RGL `.bsdf` tensor file (Mitsuba 3's `measured` plugin loads
    /// it): [`brdf::measured::rgl_write`] at its default resolution.
    pub fn rgl_bsdf(&self, description: &str) -> Result<Vec<u8>> {
        let options = brdf::measured::rgl_write::ExportOptions {
            description: description.to_string(),
            ..Default::default()
        };
        Ok(brdf::measured::rgl_write::export(
            &|l, v| self.brdf(l, v),
            &options,
        )?)
    }

    /// The material's OpenPBR Surface approximation ([`brdf::interchange`]), fitted on
    /// its measurement's directions where it has one (and judged against it there).
    pub fn interchange(
        &self,
        measurement: Option<&brdf::Measurement>,
        own_elog: Option<f64>,
        hint: brdf::interchange::Hint,
    ) -> proto::Interchange {
        brdf::interchange::approximate(&brdf::interchange::Source::Material {
            brdf: &|l, v| self.brdf(l, v),
            measurement,
            own_elog,
            hint,
        })
    }

    /// A library document's approximation: its own Elog (against `measurement`) beside
    /// the approximation's, and the exact mappings its analytic model allows.
    pub fn interchange_of_document(
        doc: &MaterialDocument,
        measurement: Option<&brdf::Measurement>,
    ) -> Result<proto::Interchange> {
        let material = Self::from_document(doc)?;
        let own = measurement.and(doc.elog().0);
        Ok(material.interchange(measurement, own, brdf::interchange::Hint::of_document(doc)))
    }

    /// Short, stable description of the shader structure, e.g. `isf curves chebyshev`.
    pub fn kind(&self) -> String {
        match self {
            RenderMaterial::Isf(m) => format!("isf {:?} {:?}", m.form, m.basis).to_lowercase(),
            RenderMaterial::Analytic(terms) => {
                let names: Vec<&str> = terms.iter().map(|t| t.name()).collect();
                format!("analytic {}", names.join(" + "))
            }
            RenderMaterial::Measured(_) => "measured merl".into(),
            RenderMaterial::Highlight(h) => {
                let replicated = h.keys[1] == h.keys[0] && h.keys[2] == h.keys[0];
                format!("highlight {} keys", if replicated { 1 } else { 3 })
            }
        }
    }

    /// The WGSL module and the numbers it reads from `material_data`.
    pub fn shader_module(&self) -> Result<Generated> {
        match self {
            RenderMaterial::Isf(m) => codegen::isf(m, codegen::Lang::Wgsl, Numbers::Buffer),
            RenderMaterial::Analytic(m) => {
                codegen::analytic(m, codegen::Lang::Wgsl, Numbers::Buffer)
            }
            RenderMaterial::Measured(m) => {
                let mut numbers = Vec::with_capacity(3 * brdf::merl::SAMPLES);
                for c in 0..3 {
                    numbers.extend(
                        // Unmeasured bins as −1: the shader leaves them out.
                        (0..brdf::merl::SAMPLES).map(|i| m.value(c, i).map_or(-1.0, |v| v as f32)),
                    );
                }
                Ok(Generated {
                    code: crate::shaders::MERL.to_string(),
                    numbers,
                    textures: None,
                })
            }
            RenderMaterial::Highlight(h) => codegen::highlight(h),
        }
    }

    /// Self-contained code to paste into another renderer.
    pub fn export(&self, target: ExportTarget, title: &str) -> Result<String> {
        let lang = target.lang();
        let body = match self {
            RenderMaterial::Isf(m) => codegen::isf(m, lang, Numbers::Baked)?,
            RenderMaterial::Analytic(m) => codegen::analytic(m, lang, Numbers::Baked)?,
            RenderMaterial::Measured(_) => {
                return Err(RenderError::Material(
                    "a raw measurement has no code form; export a fitted material".into(),
                ));
            }
            RenderMaterial::Highlight(_) => {
                return Err(RenderError::Material(
                    "a highlight renders from its textures; share the asset file (specula highlight push) instead of code".into(),
                ));
            }
        };
        // Beside specula_brdf, the importance sampling a path tracer needs (BRDF
        // Explorer only evaluates).
        let code = match target {
            ExportTarget::BrdfExplorer => body.code,
            _ => format!(
                "{}\n{}",
                body.code,
                crate::sampling::BsdfSampler::new(self).export(lang)
            ),
        };
        Ok(codegen::export(&code, title, target))
    }
}

#[cfg(test)]
mod measured_tests {
    use super::*;

    /// A MERL table renders as the measured reference; a sample list is refused by name.
    #[test]
    fn only_a_merl_table_is_a_measured_reference() {
        let merl = crate::fixtures::ggx_measurement();
        assert!(matches!(
            RenderMaterial::measured(brdf::Measurement::Merl(merl)),
            Ok(RenderMaterial::Measured(_))
        ));
        let samples = brdf::Measurement::Samples(brdf::text::SampleSet {
            samples: Vec::new(),
        });
        let e = RenderMaterial::measured(samples).expect_err("a sample list");
        assert!(e.to_string().contains("sample list"), "{e}");
    }
}
