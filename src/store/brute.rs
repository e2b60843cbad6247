//! The oracle: every photon tested, in input order.

use super::{digest_words, Input, PhotonSoa, PhotonStore, StoreKind, StoreStats};
use crate::geom::{Segment, SegmentHit};
use glam::Vec3;

pub struct BruteForce {
    photons: PhotonSoa,
}

impl BruteForce {
    pub(crate) fn build(input: &Input) -> Self {
        let order: Vec<u32> = (0..input.centers.len() as u32).collect();
        BruteForce {
            photons: PhotonSoa::gather(input.centers, input.radii, &order),
        }
    }
}

impl PhotonStore for BruteForce {
    fn kind(&self) -> StoreKind {
        StoreKind::BruteForce
    }

    fn len(&self) -> usize {
        self.photons.len()
    }

    fn query_point(&self, p: Vec3, out: &mut Vec<u32>) {
        self.photons.collect_point(0, self.photons.len(), p, out);
    }

    fn query_segment(&self, seg: &Segment, out: &mut Vec<SegmentHit>) {
        if !seg.is_valid() {
            return;
        }
        self.photons
            .collect_segment(0, self.photons.len(), &seg.to_f64(), out);
    }

    fn stats(&self) -> StoreStats {
        let n = self.photons.len();
        StoreStats {
            bytes: self.photons.bytes(),
            photons: n,
            leaves: usize::from(n > 0),
            refs_per_photon: if n > 0 { 1.0 } else { 0.0 },
            digest: digest_words(3, [n as u64]),
            ..Default::default()
        }
    }
}
