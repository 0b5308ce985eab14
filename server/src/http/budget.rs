//! **One work budget for every request that starts work**: a preview (preset or
//! posted scene), a comparison's renders, an edit list and a layer import are each
//! measured before their work starts and refused (400) past this server's limits, and
//! the work itself runs under a [`Stop`] that calls it off between steps once its
//! client has gone or its time has run out, as the render queue does for renders.
//!
//! - Renders cost pixels × samples × objects × renders (`--max-preview-megasamples`
//!   million). A progressive render (no sample count) is never refused for its work:
//!   its sample cap is lowered until it fits ([`progressive_cap`]).
//! - Highlight edits cost texel operations (`brdf::highlight_asset::edit_work`, summed
//!   over the list, plus writing the asset back), at most `--max-edit-megaops` million.

use std::time::{Duration, Instant};

use proto::{HighlightEdit, Scene};

use super::{AppState, limits};
use crate::error::AppError;
use crate::jobs::render::CancelOnDrop;

/// The renderer's own cap on a progressive render's samples per pixel.
fn progressive_default_spp() -> u32 {
    render::scene::Progressive::default().max_samples_per_pixel
}

/// Pixels × objects of one render of `scene`: its samples multiply this.
fn pixel_objects(width_px: u32, height_px: u32, objects: usize) -> u64 {
    u64::from(width_px) * u64::from(height_px) * (objects as u64).max(1)
}

/// The sample cap of a progressive render of `pixel_objects` pixel × objects, one of
/// `renders` that share the budget: this server's `--max-preview-spp`, lowered so that
/// the render stays within `--max-preview-megasamples` even if it runs to its cap (at
/// least 2 samples, the fewest a progressive render takes).
pub(super) fn progressive_cap(state: &AppState, pixel_objects: u64, renders: u64) -> u32 {
    let c = &state.config;
    let budget = c.max_preview_megasamples.saturating_mul(1_000_000);
    let fits = budget / pixel_objects.max(1).saturating_mul(renders.max(1));
    let cap = u64::from(c.max_preview_spp.min(progressive_default_spp())).min(fits);
    (cap as u32).max(2)
}

/// Lowers the sample cap of a prepared progressive render to [`progressive_cap`].
pub(super) fn cap_progressive(
    state: &AppState,
    prepared: &mut render::PreparedScene,
    renders: u64,
) {
    let px = pixel_objects(
        prepared.width_px,
        prepared.height_px,
        prepared.objects.len(),
    );
    crate::jobs::remote_render::cap_progressive(progressive_cap(state, px, renders), prepared);
}

/// `renders` renders of `scene` within the server's limits: each side at most
/// `--max-preview-px`, each environment at most `--max-preview-spp` samples, every
/// number within ±1e30, and pixels × samples × objects × renders at most
/// `--max-preview-megasamples` million. The same check for posted scenes, preset
/// previews and comparisons.
pub(super) fn check_scene(state: &AppState, scene: &Scene, renders: u64) -> Result<(), AppError> {
    let c = &state.config;
    for (name, px) in [("width_px", scene.width_px), ("height_px", scene.height_px)] {
        if !(1..=c.max_preview_px).contains(&px) {
            return Err(AppError::BadScene(format!(
                "{name} {px} is outside 1..={} (this server's --max-preview-px)",
                c.max_preview_px
            )));
        }
    }
    limits::check_numbers("scene", scene).map_err(AppError::BadScene)?;
    // The lights the renderer will use: with none given, its default sky.
    let default_lights = [render::scene::default_environment()];
    let lights = if scene.lights.is_empty() {
        &default_lights[..]
    } else {
        &scene.lights[..]
    };
    let px = pixel_objects(scene.width_px, scene.height_px, scene.objects.len());
    let mut spp_total = 0u64;
    for (i, light) in lights.iter().enumerate() {
        if let proto::Light::Environment {
            samples_per_pixel, ..
        } = light
        {
            let spp = match samples_per_pixel {
                Some(spp) if *spp > c.max_preview_spp => {
                    return Err(AppError::BadScene(format!(
                        "lights[{i}].samples_per_pixel {spp} is above {} (this server's --max-preview-spp)",
                        c.max_preview_spp
                    )));
                }
                Some(spp) => *spp,
                // A progressive render is capped to fit (`progressive_cap`).
                None => progressive_cap(state, px, renders),
            };
            spp_total += u64::from(spp);
        }
    }
    let work = px
        .saturating_mul(spp_total.max(1))
        .saturating_mul(renders.max(1));
    if work > c.max_preview_megasamples.saturating_mul(1_000_000) {
        let of = if renders > 1 {
            format!(" ({renders} renders)")
        } else {
            String::new()
        };
        return Err(AppError::BadScene(format!(
            "the scene asks for {:.0} million pixel × sample × object{of}; this server renders at most {} million per request (--max-preview-megasamples)",
            work as f64 / 1e6,
            c.max_preview_megasamples
        )));
    }
    Ok(())
}

/// An edit list within `--max-edit-megaops`: its texel operations on `model` (each
/// edit's, and writing the asset back as PNG, about 8 per texel), refused before any
/// edit is applied, the costliest edit named.
pub(super) fn check_edits(
    max_edit_megaops: u64,
    model: &brdf::highlight::Highlight,
    edits: &[HighlightEdit],
) -> Result<(), AppError> {
    let costs: Vec<u64> = edits
        .iter()
        .map(|e| brdf::highlight_asset::edit_work(model, e))
        .collect();
    let no_edit =
        brdf::highlight_asset::edit_work(model, &HighlightEdit::SetSpecularScale { value: 0.0 });
    let total = costs
        .iter()
        .fold(no_edit.saturating_mul(8), |sum, c| sum.saturating_add(*c));
    let limit = max_edit_megaops.saturating_mul(1_000_000);
    if total > limit {
        let (worst, cost) = costs
            .iter()
            .enumerate()
            .max_by_key(|(_, c)| **c)
            .map_or((0, 0), |(i, c)| (i, *c));
        return Err(AppError::BadHighlight(format!(
            "the {} edits cost {:.0} million texel operations on these layers; this server does at most {} million per request (--max-edit-megaops); the costliest is edits[{worst}] ({:.0} million): send fewer edits per request, or use smaller layers",
            edits.len(),
            total as f64 / 1e6,
            max_edit_megaops,
            cost as f64 / 1e6
        )));
    }
    Ok(())
}

/// What blocking work reads between its steps: whether its request is still wanted.
#[derive(Debug)]
pub(super) struct Stop {
    cancel: render::Cancel,
    deadline: Instant,
}

impl Stop {
    /// `Err` once the client has gone (the request was dropped) or the request's time
    /// (`--request-timeout-s`) has run out: the work stops here and stores nothing.
    pub(super) fn check(&self) -> Result<(), AppError> {
        if self.cancel.is_cancelled() {
            return Err(AppError::Abandoned(
                "the client left before the work was done".into(),
            ));
        }
        if Instant::now() >= self.deadline {
            return Err(AppError::Abandoned(
                "the work ran past this server's request timeout (--request-timeout-s)".into(),
            ));
        }
        Ok(())
    }
}

/// Runs `work` on a blocking thread under a [`Stop`] that is set when the request is
/// dropped (its client left, or the timeout answered it) and that runs out with the
/// request's time: work that checks it between steps burns no core for a request
/// nobody waits for.
pub(super) async fn blocking<T, F>(state: &AppState, work: F) -> Result<T, AppError>
where
    T: Send + 'static,
    F: FnOnce(&Stop) -> Result<T, AppError> + Send + 'static,
{
    let stop = Stop {
        cancel: render::Cancel::default(),
        deadline: Instant::now() + Duration::from_secs(state.config.request_timeout_s.max(1)),
    };
    let _abandoned = CancelOnDrop(stop.cancel.clone());
    tokio::task::spawn_blocking(move || work(&stop))
        .await
        .map_err(|e| AppError::Internal(format!("blocking work: {e}")))?
}
