//! Any bytes through format sniffing and the matching reader: errors, never panics. RGL
//! files are parsed and evaluated once instead of tabulated on the whole MERL grid
//! (seconds per input under the sanitizer); the `rgl` target covers them further.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    match brdf::measured::sniff(data) {
        Some(brdf::measured::Format::RglBsdf) => {
            if let Ok(b) = brdf::measured::rgl::RglBrdf::parse(data) {
                let _ = b.eval(
                    brdf::geometry::Vec3::new(0.0, 0.6, 0.8),
                    brdf::geometry::Vec3::new(0.6, 0.0, 0.8),
                );
            }
        }
        _ => {
            let _ = brdf::measured::read(data, brdf::measured::ReadOptions::default());
        }
    }
});
