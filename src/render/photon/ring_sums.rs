//! A phase's light hits per photon, summed per half of the light paths and per kernel ring,
//! and the adaptive estimate made from them once the phase's hits are all in. Surface photons
//! (discs) and volume photons (balls met by beams) share it.

use super::photon_map::{chosen_ring, RINGS, RING_COUNT};
use glam::Vec3;

/// What a light hit gives a photon: its share before the kernel, and where it is summed:
/// `RING_COUNT * half + ring`, with the innermost kernel ring holding the hit.
pub(crate) struct PhotonGain {
    pub id: u32,
    pub slot: u32,
    pub gain: Vec3,
}

impl PhotonGain {
    /// The slot of a hit in `ring` from the light paths of `half`.
    pub fn slot(half: u32, ring: usize) -> u32 {
        (RING_COUNT as u32) * half + ring as u32
    }
}

/// Every photon's hits so far, per half of the light paths and per kernel ring.
pub(crate) struct RingSums {
    sums: Vec<[Vec3; 2 * RING_COUNT]>,
    counts: Vec<[u32; 2 * RING_COUNT]>,
}

impl RingSums {
    pub fn new(photons: usize) -> RingSums {
        RingSums {
            sums: vec![[Vec3::ZERO; 2 * RING_COUNT]; photons],
            counts: vec![[0; 2 * RING_COUNT]; photons],
        }
    }

    /// Whether photon `id` has any hit.
    pub fn has_hits(&self, id: usize) -> bool {
        self.counts[id].iter().any(|&k| k > 0)
    }

    pub fn add(&mut self, hits: &[PhotonGain]) {
        for h in hits {
            self.sums[h.id as usize][h.slot as usize] += h.gain;
            self.counts[h.id as usize][h.slot as usize] += 1;
        }
    }

    /// Adds every photon's estimate to its pixel (`pixel(id)`). Each half of the light paths
    /// gives one: its hits within the ring that [`chosen_ring`] picks from the *other* half's
    /// counts, over that ring's kernel size `measure(id, ring)` (a disc's area, a ball's
    /// cross-section). The choice is thereby independent of the hits it weighs, and adds no
    /// bias of its own.
    pub fn finish(
        &self,
        wanted: u32,
        pixel: impl Fn(usize) -> u32,
        measure: impl Fn(usize, usize) -> f32,
        gathered: &mut [Vec3],
    ) {
        for (id, (s, n)) in self.sums.iter().zip(&self.counts).enumerate() {
            if !self.has_hits(id) {
                continue;
            }
            for half in 0..2 {
                let other = RING_COUNT * (1 - half);
                let counts = std::array::from_fn(|k| n[other + k]);
                let ring = chosen_ring(counts, wanted);
                let mine = RING_COUNT * half;
                let sum: Vec3 = s[mine..=mine + ring].iter().copied().sum();
                gathered[pixel(id) as usize] += sum / measure(id, ring);
            }
        }
    }
}

/// The innermost ring of a ball of squared radius `r2` that holds squared distance `d2` from
/// its centre, if any.
pub(crate) fn ring_at(d2: f32, r2: f32) -> Option<usize> {
    if d2 > r2 {
        return None;
    }
    Some(
        RINGS[..RING_COUNT - 1]
            .iter()
            .position(|&f| d2 <= f * f * r2)
            .unwrap_or(RING_COUNT - 1),
    )
}
