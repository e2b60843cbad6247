//! The segment guard: which segments a store may prune, and which it answers by testing every
//! photon because their own f64 rounding could reach beyond what its pruning allows for.

use super::PhotonBlocks;
use crate::geom::{Aabb, ClipBox, LocalSegment, Segment, SegmentF64, SegmentHit};

/// How far a segment's f64 rounding may reach, relative to a store's bounds' extent, before
/// the store answers it by testing every photon: 2^-53 of a magnitude about 7e7 times the
/// extent. The tree stores' walks widen every test by `eps`, 2e-6 of the extent
/// ([`crate::geom::SEGMENT_EPS_REL`]), which covers this and their own f32 errors, so they
/// reach every ball that a segment within this accepts; the hashed grid, whose walk in f64 is
/// not widened, inserts its photons with a margin of its own 20 times this
/// ([`super::hashed_grid::GRID_MARGIN_REL`]).
const SEGMENT_REACH_REL: f64 = 5e-7;

/// Tells segments whose f64 rounding may reach beyond what a store's pruning allows for
/// (coordinates or `tmin` near 1e30 and beyond, compared with a small store); those are
/// answered by testing every photon. Computed once per store from its (inflated) bounds.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SegmentGuard {
    magnitude: f64,
    limit: f64,
    /// The bounds that segments are clipped to.
    clip: ClipBox,
}

impl SegmentGuard {
    pub fn new(bounds: &Aabb) -> SegmentGuard {
        let clip = ClipBox::new(bounds);
        if bounds.is_empty() {
            return SegmentGuard {
                magnitude: 0.0,
                limit: 0.0,
                clip,
            };
        }
        let magnitude = bounds
            .min
            .abs()
            .max(bounds.max.abs())
            .as_dvec3()
            .element_sum();
        SegmentGuard {
            magnitude,
            limit: bounds.extent().max_element() as f64 * SEGMENT_REACH_REL,
            clip,
        }
    }

    /// The opening of a tree store's segment query: the segment in f64 and in the local frame
    /// of the bounds this guard was made for, or `None` when there is nothing left to walk (an
    /// invalid segment; one this guard exceeds, whose photons are collected here from all of
    /// `photons`; one that misses the bounds).
    #[inline(always)]
    pub fn open_segment(
        &self,
        seg: &Segment,
        photons: &PhotonBlocks,
        out: &mut Vec<SegmentHit>,
    ) -> Option<(SegmentF64, LocalSegment)> {
        if !seg.is_valid() {
            return None;
        }
        let s = seg.to_f64();
        if self.exceeded(&s) {
            photons.collect_segment_all(&s, out);
            return None;
        }
        LocalSegment::clip(&s, &self.clip).map(|local| (s, local))
    }

    #[inline(always)]
    pub fn exceeded(&self, s: &SegmentF64) -> bool {
        let reach = s.rounding_reach(self.magnitude);
        !reach.is_finite() || reach > self.limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{hashed_grid, validate};
    use glam::Vec3;

    /// The segment guard's limit is its own, not a share of the pruning margin: the tree
    /// stores walk segments whose rounding stays within their `eps`, however small the margin,
    /// and send only those with coordinates far beyond the bounds to the test of every photon;
    /// the hashed grid's margin stays above the limit.
    #[test]
    fn the_segment_guard_walks_ordinary_segments_whatever_the_margin() {
        let centers = [[0.0f32, 0.0, 0.0], [100.0, 40.0, 7.0]];
        let radii = [0.5f32, 2.0];
        let input = validate(&centers, &radii).unwrap();
        let extent = input.bounds.extent().max_element();
        assert!(input.margin <= 2e-6 * extent, "{}", input.margin);
        let guard = SegmentGuard::new(&input.bounds);
        let seg = |o: Vec3| Segment::new(o, Vec3::new(1.0, 0.2, -0.1), 0.0, 500.0).to_f64();
        assert!(!guard.exceeded(&seg(Vec3::new(-50.0, 3.0, 1.0))));
        assert!(!guard.exceeded(&seg(Vec3::new(-1e5, 3.0, 1.0))));
        assert!(guard.exceeded(&seg(Vec3::new(-1e30, 3.0, 1.0))));
        let grid = input.with_margin_rel(hashed_grid::GRID_MARGIN_REL);
        let grid_limit = SegmentGuard::new(&grid.bounds).limit;
        assert!(
            grid_limit < 0.25 * grid.margin as f64,
            "{grid_limit} {}",
            grid.margin
        );
        assert!(grid.bounds.contains(input.bounds.min) && grid.bounds.contains(input.bounds.max));
    }
}
