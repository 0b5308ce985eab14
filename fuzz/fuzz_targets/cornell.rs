//! pbrt/Cornell irregular isotropic text.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = brdf::measured::cornell::parse(text);
    }
});
