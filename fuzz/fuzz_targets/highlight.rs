//! Highlight assets and edit lists as the service reads them: any bytes give a clear
//! error or a valid model, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(asset) = serde_json::from_slice::<proto::HighlightAsset>(data) {
        let _ = brdf::highlight_asset::from_asset(&asset);
    }
    if let Ok(edits) = serde_json::from_slice::<Vec<proto::HighlightEdit>>(data)
        && let Ok(mut h) = brdf::highlight_asset::preset("circle", 8)
    {
        for e in edits.iter().take(4) {
            let _ = brdf::highlight_asset::apply(&mut h, e);
        }
    }
});
