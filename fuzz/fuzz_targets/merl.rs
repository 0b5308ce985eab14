//! MERL binaries: a valid header followed by arbitrary data.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut bytes = vec![90u8, 0, 0, 0, 90, 0, 0, 0, 180, 0, 0, 0];
    bytes.extend_from_slice(data);
    let _ = brdf::merl::MerlBrdf::read(bytes.as_slice());
});
