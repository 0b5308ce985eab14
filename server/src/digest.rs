//! Hex digests: the one place where bytes become lowercase hex and where SHA-256 keys
//! (upload digests, ETags, render and comparison cache keys, token hashes) are built.
//! Keys over several parts prefix each part with its length, so that ("ab", "c") and
//! ("a", "bc") never share a key.

use std::fmt::Write;

use sha2::{Digest, Sha256};

/// `bytes` as lowercase hex, two digits per byte.
pub fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .fold(String::with_capacity(2 * bytes.len()), |mut out, b| {
            // Writing to a String cannot fail.
            let _ = write!(out, "{b:02x}");
            out
        })
}

/// SHA-256 of `bytes`, in hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// SHA-256 of `parts`, each prefixed by its length (u64, little-endian), in hex.
pub fn parts_hex(parts: &[&[u8]]) -> String {
    parts
        .iter()
        .fold(Key::default(), |key, part| key.part(part))
        .hex()
}

/// A SHA-256 key built part by part.
#[derive(Debug, Clone, Default)]
pub struct Key(Sha256);

impl Key {
    /// Adds `bytes` after its length.
    pub fn part(mut self, bytes: &[u8]) -> Key {
        self.0.update((bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
        self
    }

    /// Adds `bytes` as they are (for a tail of fixed-size parts, such as digests).
    pub fn raw(mut self, bytes: &[u8]) -> Key {
        self.0.update(bytes);
        self
    }

    /// The digest in hex.
    pub fn hex(self) -> String {
        hex(&self.0.finalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_is_two_lowercase_digits_per_byte() {
        assert_eq!(hex(&[0x00, 0x0a, 0xab, 0xff]), "000aabff");
        assert_eq!(hex(&[]), "");
    }

    #[test]
    fn sha256_of_abc_is_the_fips_vector() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn parts_are_length_prefixed() {
        assert_ne!(parts_hex(&[b"ab", b"c"]), parts_hex(&[b"a", b"bc"]));
        assert_eq!(
            parts_hex(&[b"ab", b"c"]),
            Key::default().part(b"ab").part(b"c").hex()
        );
        assert_ne!(
            Key::default().raw(b"ab").hex(),
            Key::default().part(b"ab").hex()
        );
    }
}
