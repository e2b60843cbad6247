//! The xorshift64 stream the unit tests draw their inputs from: reproducible, and the same
//! numbers for a seed wherever a test takes them.

/// The values after `seed`, one per call (a nonzero seed never yields zero).
pub fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

/// Uniform values in [0, 1) from the stream after `seed`: the top 24 bits of each value.
pub fn unit_f32s(seed: u64) -> impl FnMut() -> f32 {
    let mut rng = xorshift(seed);
    move || (rng() >> 40) as f32 / (1u64 << 24) as f32
}
