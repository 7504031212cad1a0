//! Independent random streams from one seed: every random process of a run seeds its
//! streams from (seed, step, lane), so that a run repeats bit for bit whatever the thread
//! count or the order in which the streams are used.

/// SplitMix64 (Steele, Lea & Flood, *Fast splittable pseudorandom number generators*,
/// OOPSLA 2014): a bijective mixer that turns (seed, step, particle) into independent seeds.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `lane` at `step` of a run seeded with `seed` (a FastSLAM particle, or
/// `u64::MAX` for the filter's own draws; a hypothesis of the EKF's bank).
pub fn stream_seed(seed: u64, step: u64, lane: u64) -> u64 {
    splitmix64(seed ^ splitmix64(step ^ splitmix64(lane)))
}
