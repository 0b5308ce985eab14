//! The viewer's compare: measured | fit | difference from the viewer's own camera and
//! light, drawn on this machine from the material's stored measurement (fetched once and
//! kept).

use std::sync::Arc;

use proto::Scene;

use super::super::renderer;

/// Side of each panel of measured | fit | difference, pixels.
pub(super) const COMPARE_PX: u32 = 192;
/// Environment samples per pixel of each compare panel.
pub(super) const COMPARE_SPP: u32 = 64;

/// The measurement of the last compare, by id, kept so that the next compare of the
/// same material does not fetch it again.
pub(super) type MeasuredCache =
    Arc<std::sync::Mutex<Option<(String, Arc<render::RenderMaterial>)>>>;

/// The stored measurement of material `id` (at `version`) as a render material: from
/// `cache` when it holds that measurement, else fetched and parsed.
pub(super) fn measured_material(
    c: &crate::Client,
    id: &str,
    version: u32,
    cache: &MeasuredCache,
) -> Result<Arc<render::RenderMaterial>, String> {
    let material = c
        .material(id, Some(version))
        .map_err(|e| super::super::describe(&e))?;
    let Some(measurement) = material.measurement else {
        return Err("the material has no stored measurement".into());
    };
    if let Ok(held) = cache.lock()
        && let Some((held_id, m)) = held.as_ref()
        && *held_id == measurement
    {
        return Ok(Arc::clone(m));
    }
    let bytes = c
        .measurement_data(&measurement)
        .map_err(|e| super::super::describe(&e))?;
    let m = brdf::Measurement::read(std::io::Cursor::new(bytes))
        .map_err(|e| format!("the measurement does not read: {e}"))
        .and_then(|m| render::RenderMaterial::measured(m).map_err(|e| e.to_string()))
        .map(Arc::new)?;
    if let Ok(mut held) = cache.lock() {
        *held = Some((measurement.into(), Arc::clone(&m)));
    }
    Ok(m)
}

/// Renders `scene` in the measured reference and in the fit, and puts them side by
/// side with their difference (and its colour bar), as a PNG.
pub(super) fn compare_here(
    scene: &Scene,
    fit: Arc<render::RenderMaterial>,
    measured: Arc<render::RenderMaterial>,
) -> Result<Vec<u8>, String> {
    let r = renderer();
    let draw = |m: Arc<render::RenderMaterial>| {
        render::prepare(
            scene,
            &render::SingleMaterial(m),
            render::FileAccess::Allowed,
        )
        .and_then(|prepared| r.render(&prepared))
        .map_err(|e| e.to_string())
    };
    let (reference, fitted) = (draw(measured)?, draw(fit)?);
    render::post::side_by_side(&reference.image, &fitted.image, fitted.exposure_ev)
        .and_then(|(img, _)| render::post::encode_png(&img))
        .map_err(|e| e.to_string())
}
