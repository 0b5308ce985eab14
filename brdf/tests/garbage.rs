//! Hostile input never panics: random bytes, truncations and single-byte corruptions of
//! valid files, through the sniffing reader, give errors (or, rarely, a valid parse).

use brdf::Measurement;
use brdf::rng::SplitMix64;

fn valid_text() -> Vec<u8> {
    let mut out = b"# header\n".to_vec();
    for k in 0..200 {
        let t = k as f64 / 200.0;
        out.extend_from_slice(format!("{} 0 {} 3.14159 0.1 0.2 {}\n", t, t, t * 0.5).as_bytes());
    }
    out
}

#[test]
fn random_and_corrupted_inputs_never_panic() {
    let mut rng = SplitMix64::new(99);
    // Random byte strings of many lengths, some starting like a MERL header.
    for n in 0..400 {
        let len = (rng.next_u64() % 4096) as usize;
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        if n % 3 == 0 && bytes.len() >= 12 {
            bytes[..12].copy_from_slice(&[90, 0, 0, 0, 90, 0, 0, 0, 180, 0, 0, 0]);
        }
        let _ = Measurement::read(bytes.as_slice());
    }
    // Every truncation point class and byte flips of a valid text file.
    let text = valid_text();
    for cut in (0..text.len()).step_by(37) {
        let _ = Measurement::read(&text[..cut]);
    }
    for _ in 0..300 {
        let mut t = text.clone();
        let at = (rng.next_u64() as usize) % t.len();
        t[at] = rng.next_u64() as u8;
        let _ = Measurement::read(t.as_slice());
    }
    // A valid MERL file: truncations and corruptions of the header and of values.
    let mut merl = Vec::new();
    brdf::merl::MerlBrdf::tabulate(|_, _| [0.1, 0.2, 0.3])
        .write(&mut merl)
        .expect("merl");
    for cut in [0, 1, 11, 12, 13, 1000, merl.len() / 2, merl.len() - 1] {
        assert!(
            Measurement::read(&merl[..cut]).is_err(),
            "a truncated MERL file at {cut} bytes must be an error"
        );
    }
    for _ in 0..20 {
        let mut m = merl.clone();
        let at = (rng.next_u64() as usize) % 64;
        m[at] ^= 0xff;
        let _ = Measurement::read(m.as_slice());
    }
}

#[test]
fn degenerate_measurements_fit_or_fail_cleanly() {
    let cases: [&[u8]; 5] = [
        b"0.1 0 0.1 3.14159 0.5 0.5 0.5\n",
        b"0.1 0 0.1 3.14159 0.5 0.5 0.5\n0.3 0 0.3 3.14159 0.4 0.4 0.4\n",
        b"0.1 0 0.1 3.14159 0 0 0\n0.3 0 0.3 3.14159 0 0 0\n0.5 0 0.2 1.0 0 0 0\n",
        b"0.1 0 0.4 1.0 0.5 0.5 0.5\n0.3 0 0.2 2.0 0.4 0.4 0.4\n0.5 0 0.1 0.5 0.3 0.3 0.3\n",
        b"1.5707963 0 1.5707963 3.14159 5.0 5.0 5.0\n0.0 0 0.0 0 1e300 1e300 1e300\n",
    ];
    for (k, text) in cases.iter().enumerate() {
        // 1e300 would overflow the fit's sums: it is refused on reading, with its place.
        let m = match Measurement::read(*text) {
            Ok(m) => m,
            Err(e) => {
                assert_eq!(k, 4, "case {k}: {e}");
                assert!(
                    matches!(e, brdf::BrdfError::ValueOutOfRange { .. })
                        && e.to_string().contains("sample 2"),
                    "{e}"
                );
                continue;
            }
        };
        for form in [proto::Form::Curves, proto::Form::Surface] {
            let opts = brdf::fit::FitOptions {
                form,
                coefficients: 5,
                ..Default::default()
            };
            match brdf::fit::fit_measurement(&m, &opts, &brdf::fit::no_observer) {
                Ok((_, out)) => assert!(
                    out.report.channels.iter().all(|c| !c.einf.is_nan()),
                    "case {k} {form:?}"
                ),
                // Too little data is a clear refusal that names what is missing,
                // never an LP or I/O failure.
                Err(e) => assert!(
                    matches!(
                        e,
                        brdf::BrdfError::Empty(_) | brdf::BrdfError::FitFailed { .. }
                    ),
                    "case {k} {form:?}: {e}"
                ),
            }
        }
    }
}
