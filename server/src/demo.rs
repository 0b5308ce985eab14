//! The demo library: on a first start (no material, no job), a few measurements are
//! generated from analytic BRDFs and fitted by the workers (ISF fits, and one analytic
//! GGX fit beside them), so a new user has materials to fetch within seconds; the thesis's
//! three highlight scenarios are there as highlight assets.

use brdf::analytic::{AnalyticModel, Brdf};
use brdf::merl::MerlBrdf;
use proto::{AnalyticFitRequest, FitCommon, FitRequest, IsfFitRequest, MeasurementInfo};

use crate::error::AppError;
use crate::http::AppState;
use crate::store::{new_id, now_ms};

/// (name, tags, model) of each demo material.
fn demo_models() -> Vec<(&'static str, Vec<String>, AnalyticModel)> {
    let tags = |t: &[&str]| t.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        (
            "demo-gold-ggx",
            tags(&["demo", "metal"]),
            AnalyticModel::Ggx {
                kd: [0.0; 3],
                ks: [1.0, 0.78, 0.34],
                alpha: 0.15,
                f0: 0.9,
            },
        ),
        (
            "demo-red-plastic",
            tags(&["demo", "plastic"]),
            AnalyticModel::CookTorrance {
                kd: [0.5, 0.05, 0.05],
                ks: [0.4; 3],
                roughness: 0.12,
                f0: 0.04,
            },
        ),
        (
            "demo-white-matte",
            tags(&["demo", "diffuse"]),
            AnalyticModel::Lambert { kd: [0.8; 3] },
        ),
    ]
}

/// Seeds the library when the store is empty.
pub async fn seed(state: &AppState) -> Result<(), AppError> {
    if state.store.material_count().await? > 0 || !state.store.jobs(1, None).await?.is_empty() {
        return Ok(());
    }
    tracing::info!("first start: fitting the demo library");
    // The thesis's highlight scenarios (Figs. 2.6, 2.8, 2.9) as demo highlight assets.
    for preset in ["clover", "dispersion", "smiley"] {
        let asset = tokio::task::spawn_blocking(move || {
            brdf::highlight_asset::preset(preset, 40)
                .and_then(|h| brdf::highlight_asset::to_asset(&h, Some(preset.into())))
        })
        .await
        .map_err(|e| AppError::Internal(format!("demo task: {e}")))?
        .map_err(|e| AppError::Internal(format!("demo highlight {preset}: {e}")))?;
        state
            .store
            .create_highlight(
                crate::store::NewHighlightVersion {
                    name: format!("demo-{preset}"),
                    tags: vec!["demo".into(), "highlight".into()],
                    base_version: 0,
                    edits: Vec::new(),
                    asset,
                    shared: None,
                    archived: None,
                    note: String::new(),
                },
                None,
            )
            .await?;
    }
    for (name, tags, model) in demo_models() {
        let staging = state.store.staging_dir().join(format!("demo-{}", new_id()));
        let path = staging.clone();
        let (digest, bytes, summary) =
            tokio::task::spawn_blocking(move || -> Result<_, AppError> {
                let merl = MerlBrdf::tabulate(|l, v| model.eval(l, v));
                let mut data = Vec::with_capacity(brdf::merl::FILE_BYTES as usize);
                merl.write(&mut data).map_err(AppError::BadMeasurement)?;
                std::fs::write(&path, &data)
                    .map_err(|e| AppError::Internal(format!("writing the demo file: {e}")))?;
                let digest = brdf::fit::Source::of_bytes(&data, "merl_binary", None).sha256;
                let summary = crate::http::summary_of(&brdf::Measurement::Merl(merl))?;
                Ok((digest, data.len() as u64, summary))
            })
            .await
            .map_err(|e| AppError::Internal(format!("demo task: {e}")))??;
        let info = MeasurementInfo {
            id: digest.clone().into(),
            format: "merl_binary".into(),
            name: Some(name.into()),
            bytes,
            summary,
            created_ms: now_ms(),
        };
        state.store.put_measurement(info, &staging, None).await?;
        state
            .jobs
            .submit(
                FitRequest::Isf(IsfFitRequest {
                    common: FitCommon {
                        measurement: digest.clone().into(),
                        name: Some(name.into()),
                        tags: Some(tags),
                        time_budget_s: None,
                        refit: None,
                    },
                    coeffs: Some(8),
                    ..Default::default()
                }),
                None,
            )
            .await?;
        // The analytic baseline beside one ISF fit, so the library shows both kinds.
        if name == "demo-red-plastic" {
            state
                .jobs
                .submit(
                    FitRequest::Analytic(AnalyticFitRequest {
                        common: FitCommon {
                            measurement: digest.into(),
                            name: Some(format!("{name}-ggx")),
                            tags: Some(vec!["demo".into(), "analytic".into()]),
                            time_budget_s: None,
                            refit: None,
                        },
                        model: "ggx".into(),
                        ..Default::default()
                    }),
                    None,
                )
                .await?;
        }
    }
    Ok(())
}
