//! Random numbers for rendering: PCG32 (O'Neill 2014) with selectable streams.
//!
//! Every random decision of a phase draws from a stream keyed by (seed, phase, pixel or path
//! index), so an image does not depend on how work is split among threads.
//!
//! The items of [`Rng::for_item`] in use: in phase 0 (never rendered), the film's per-pixel
//! offsets at the pixel index, and from `1 << 60` the probes and counts of the extra samples
//! through specular surfaces (`photon::specular_samples`); in a phase, camera samples from 0,
//! extra samples from `1 << 61`, edge probes from `1 << 62`, light paths from `u64::MAX / 2`.

/// A PCG32 generator: 64-bit state, one of 2^63 streams, 32-bit outputs.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

const MULT: u64 = 6_364_136_223_846_793_005;

impl Rng {
    /// The generator for stream `stream` of `seed`.
    pub fn new(seed: u64, stream: u64) -> Rng {
        let mut r = Rng {
            state: 0,
            inc: (stream << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// The generator for one work item of a phase: distinct (seed, phase, item) give unrelated
    /// sequences. Both the state and the stream depend on the whole key: PCG streams that start
    /// from the same state are correlated.
    pub fn for_item(seed: u64, phase: u64, item: u64) -> Rng {
        let key = mix(mix(seed ^ 0x243F_6A88_85A3_08D3)
            ^ mix(phase ^ 0x1319_8A2E_0370_7344).rotate_left(17)
            ^ item);
        Rng::new(
            mix(key ^ 0xA409_3822_299F_31D0),
            mix(key.rotate_left(29) ^ item),
        )
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1): 24 random bits, so 1.0 never comes out.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// A generator for a path that branches off this one's: keyed by this one's next two
    /// outputs, so the two go on unrelated.
    pub fn split(&mut self) -> Rng {
        let key = ((self.next_u32() as u64) << 32) | self.next_u32() as u64;
        Rng::for_item(key, u64::MAX, key)
    }

    /// Two uniform numbers in [0, 1).
    pub fn next_2d(&mut self) -> [f32; 2] {
        [self.next_f32(), self.next_f32()]
    }
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_numbers_different_keys_different_numbers() {
        let a: Vec<u32> = (0..8)
            .map({
                let mut r = Rng::for_item(7, 3, 11);
                move |_| r.next_u32()
            })
            .collect();
        let b: Vec<u32> = (0..8)
            .map({
                let mut r = Rng::for_item(7, 3, 11);
                move |_| r.next_u32()
            })
            .collect();
        assert_eq!(a, b);
        for (s, p, i) in [(8, 3, 11), (7, 4, 11), (7, 3, 12)] {
            let mut r = Rng::for_item(s, p, i);
            let c: Vec<u32> = (0..8).map(|_| r.next_u32()).collect();
            assert_ne!(a, c, "key ({s}, {p}, {i}) repeats (7, 3, 11)");
        }
    }

    #[test]
    fn floats_are_uniform_in_the_unit_interval() {
        // Chi-square over 64 bins; 63 degrees of freedom, 99.9% quantile about 103.
        let mut r = Rng::new(1, 2);
        let n = 640_000;
        let mut bins = [0u32; 64];
        for _ in 0..n {
            let x = r.next_f32();
            assert!((0.0..1.0).contains(&x));
            bins[(x * 64.0) as usize] += 1;
        }
        let expect = n as f64 / 64.0;
        let chi2: f64 = bins
            .iter()
            .map(|&b| (b as f64 - expect).powi(2) / expect)
            .sum();
        assert!(chi2 < 103.0, "chi-square {chi2}");
    }
}
