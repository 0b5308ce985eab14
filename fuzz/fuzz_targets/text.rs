//! Specula's text sample format.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = brdf::text::SampleSet::read(data);
});
