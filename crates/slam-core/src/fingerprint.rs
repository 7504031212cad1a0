//! Fingerprints: a 64-bit FNV-1a hash (Fowler, Noll & Vo; the IETF draft
//! draft-eastlake-fnv) of bytes, and of a [`Log`]'s content, to tell whether two files were
//! made from the same input. Not a cryptographic hash: it catches mix-ups, not forgeries.

use crate::data::Log;

/// FNV-1a, 64 bits: offset basis 0xcbf29ce484222325, prime 0x100000001b3.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl Log {
    /// The fingerprint of what a back end consumes from this log: its models, start and
    /// steps (the FNV-1a hash of their JSON, in which every `f64` is written exactly), not
    /// its name or ground truth. The same simulated log and its `slam simulate --out` file
    /// have the same fingerprint; another seed or a truncated copy has another.
    pub fn fingerprint(&self) -> u64 {
        let content = (
            &self.motion,
            &self.measurement,
            self.start_time,
            &self.initial_pose,
            &self.initial_covariance,
            &self.steps,
        );
        // A log whose numbers are all finite always serializes; a non-finite one (refused
        // by `Log::validate`) is fingerprinted by what serde_json writes before it fails.
        let mut bytes = Vec::new();
        let _ = serde_json::to_writer(&mut bytes, &content);
        fnv1a64(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        // draft-eastlake-fnv, test vectors for FNV-1a 64.
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
