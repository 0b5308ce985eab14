//! The JSON bodies of the API as the service reads them (a fit request, a scene, a
//! highlight edit list, a material patch): any bytes give a clear error or a value the
//! validation code accepts or refuses, never a panic. A patch's document goes through
//! the same model construction and evaluation the PATCH check runs.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = serde_json::from_slice::<proto::FitRequest>(data);
    let _ = serde_json::from_slice::<proto::Scene>(data);
    if let Ok(edits) = serde_json::from_slice::<proto::HighlightPatch>(data)
        && let Ok(mut h) = brdf::highlight_asset::preset("circle", 8)
    {
        for e in edits.edits.iter().take(4) {
            let _ = brdf::highlight_asset::apply(&mut h, e);
        }
    }
    if let Ok(patch) = serde_json::from_slice::<proto::MaterialPatch>(data) {
        match patch.document {
            Some(proto::MaterialDocument::Isf(d)) => {
                if let Ok(model) = brdf::model::IsfModel::from_material(&d) {
                    for (r, s) in [(0.0, 0.0), (0.5, 0.25), (1.0, 0.0), (0.0, 1.0)] {
                        let _ = model.sigma_unclamped(r, s);
                    }
                }
            }
            Some(proto::MaterialDocument::Analytic(a)) => {
                let _ = brdf::analytic_fit::models_of(&a);
            }
            None => {}
        }
    }
});
