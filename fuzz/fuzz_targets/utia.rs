//! UTIA binaries: the input is tiled up to the file size so that the value checks run.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let bytes: Vec<u8> = data
        .iter()
        .copied()
        .cycle()
        .take(brdf::measured::utia::FILE_BYTES)
        .collect();
    let _ = brdf::measured::utia::parse(&bytes);
    let _ = brdf::measured::utia::parse(data);
});
