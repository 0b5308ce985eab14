//! RGL tensor files: bytes after a valid magic and version reach the field table parser
//! and the BRDF's structural checks.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut bytes = b"tensor_file\0\x01\x00".to_vec();
    bytes.extend_from_slice(data);
    if let Ok(brdf) = brdf::measured::rgl::RglBrdf::parse(&bytes) {
        let l = brdf::geometry::Vec3::from_spherical(0.4, 0.1);
        let v = brdf::geometry::Vec3::from_spherical(0.7, 2.0);
        let _ = brdf.eval(l, v);
    }
});
