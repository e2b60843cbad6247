//! Small geometry shared by every store: boxes, segments and the two exact predicates.
//!
//! Every store decides membership with [`point_in_ball`] and [`segment_enters_ball`] (or its
//! four-lane form [`segment_enters_balls4`], which gives the same answers bit for bit), so that
//! all stores return bit-for-bit the same sets as the brute-force oracle. Stores only prune; pruning
//! is conservative by [`Aabb::inflated_sphere_bounds`], whose margin is far larger than the
//! rounding error of the predicates.

use glam::{DVec3, Vec3, Vec3A};
use wide::{f64x4, CmpGe, CmpLe};

/// An axis-aligned box. `min > max` on some axis means empty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// The box around both (bounds are never NaN, so a plain comparison per axis does: one
    /// instruction each, where `f32::min` also checks for NaN).
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        let lo = |a: f32, b: f32| if b < a { b } else { a };
        let hi = |a: f32, b: f32| if b > a { b } else { a };
        Aabb {
            min: Vec3::new(
                lo(self.min.x, o.min.x),
                lo(self.min.y, o.min.y),
                lo(self.min.z, o.min.z),
            ),
            max: Vec3::new(
                hi(self.max.x, o.max.x),
                hi(self.max.y, o.max.y),
                hi(self.max.z, o.max.z),
            ),
        }
    }

    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// The box of `points`, exactly (not rounded outwards: points on one plane keep an extent
    /// of 0 across it, wherever the plane lies); `EMPTY` for none.
    #[inline]
    pub fn of_points(points: impl IntoIterator<Item = Vec3>) -> Aabb {
        let (lo, hi) =
            points
                .into_iter()
                .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), p| {
                    let p = Vec3A::from(p);
                    (lo.min(p), hi.max(p))
                });
        Aabb {
            min: lo.into(),
            max: hi.into(),
        }
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Bounds of the ball (c, r), grown by `margin` and rounded outwards, so that every point that
    /// [`point_in_ball`] or [`segment_enters_ball`] accepts lies inside, whatever the rounding.
    ///
    /// The point predicate accepts only points within `r (1 + 4 eps)` of `c` (it rounds the
    /// differences `p - c`, which are small, not the coordinates), so the growth is relative to
    /// the radius and the margin, never to the magnitude of the coordinates: a set far from the
    /// origin gets the same bounds as at the origin. Each bound is rounded once and then moved one
    /// ulp outwards, which makes it conservative.
    pub fn inflated_sphere_bounds(c: Vec3, r: f32, margin: f32) -> Aabb {
        let grow = r * (1.0 + 16.0 * f32::EPSILON) + margin;
        let lo = c - Vec3::splat(grow);
        let hi = c + Vec3::splat(grow);
        Aabb {
            min: lo.to_array().map(f32::next_down).into(),
            max: hi.to_array().map(f32::next_up).into(),
        }
    }

    /// The union of [`Aabb::inflated_sphere_bounds`] over several balls, rounded once: the
    /// outward rounding is monotone, so it commutes with the union's min and max, and the
    /// result is the same box as the union of the rounded ones.
    pub fn inflated_sphere_bounds_union(
        balls: impl Iterator<Item = (Vec3, f32)>,
        margin: f32,
    ) -> Aabb {
        // In four lanes (one SIMD min and max a ball); the same values as per axis.
        let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        for (c, r) in balls {
            let (c, grow) = (
                Vec3A::from(c),
                Vec3A::splat(r * (1.0 + 16.0 * f32::EPSILON) + margin),
            );
            lo = lo.min(c - grow);
            hi = hi.max(c + grow);
        }
        if lo.x > hi.x {
            return Aabb::EMPTY;
        }
        let (lo, hi) = (Vec3::from(lo), Vec3::from(hi));
        Aabb {
            min: lo.to_array().map(f32::next_down).into(),
            max: hi.to_array().map(f32::next_up).into(),
        }
    }

    /// Parameter range `[t0, t1]` where `o + t d` lies in the box, clipped to `[tmin, tmax]`;
    /// `None` if the segment misses. The box is grown by `margin` to stay conservative.
    pub fn clip_segment(&self, seg: &SegmentF64, margin: f64) -> Option<(f64, f64)> {
        if seg.d.cmpne(DVec3::ZERO).all() {
            return self.clip_moving(seg, seg.d.recip(), margin);
        }
        self.clip_per_axis(seg, margin)
    }

    /// [`Aabb::clip_segment`] one axis at a time, for any direction.
    fn clip_per_axis(&self, seg: &SegmentF64, margin: f64) -> Option<(f64, f64)> {
        let mut t0 = seg.tmin;
        let mut t1 = seg.tmax;
        for a in 0..3 {
            let lo = self.min[a] as f64 - margin;
            let hi = self.max[a] as f64 + margin;
            let o = seg.o[a];
            let d = seg.d[a];
            if d == 0.0 {
                if o < lo || o > hi {
                    return None;
                }
            } else {
                let inv = 1.0 / d;
                let (mut ta, mut tb) = ((lo - o) * inv, (hi - o) * inv);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }

    /// [`Aabb::clip_segment`] for a segment that moves along every axis, given `inv = 1 / d`:
    /// the same values, without a branch per axis (nothing here is NaN: `d` is an f32 value,
    /// so `1 / d` is finite).
    #[inline(always)]
    fn clip_moving(&self, seg: &SegmentF64, inv: DVec3, margin: f64) -> Option<(f64, f64)> {
        let lo = self.min.as_dvec3() - margin;
        let hi = self.max.as_dvec3() + margin;
        clip_to_planes(lo, hi, seg, inv)
    }
}

/// The clip of a segment that moves along every axis (`inv = 1 / d`, finite) to the box
/// `lo..hi` in f64: nothing here is NaN (the values are finite f32 values, in f64), so plain
/// comparisons stand for min and max.
#[inline(always)]
fn clip_to_planes(lo: DVec3, hi: DVec3, seg: &SegmentF64, inv: DVec3) -> Option<(f64, f64)> {
    let ta = (lo - seg.o) * inv;
    let tb = (hi - seg.o) * inv;
    let near = per_axis(|a| min_of(ta[a], tb[a]));
    let far = per_axis(|a| max_of(ta[a], tb[a]));
    let t0 = max_of(max_of(seg.tmin, near[0]), max_of(near[1], near[2]));
    let t1 = min_of(min_of(seg.tmax, far[0]), min_of(far[1], far[2]));
    (t0 <= t1).then_some((t0, t1))
}

/// A query segment `o + t d`, `t` in `[tmin, tmax]`, as given by the caller.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Segment {
    pub origin: Vec3,
    pub dir: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Segment {
    pub fn new(origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Self {
        Segment {
            origin,
            dir,
            tmin,
            tmax,
        }
    }

    /// True when every component is finite and `tmin <= tmax`.
    #[inline(always)]
    pub fn is_valid(&self) -> bool {
        // The eight values in one vector: one comparison (false for NaN) instead of a test
        // and a branch per value.
        let (o, d) = (self.origin, self.dir);
        let v = wide::f32x8::from([o.x, o.y, o.z, d.x, d.y, d.z, self.tmin, self.tmax]);
        let finite =
            wide::CmpLt::cmp_lt(v.abs(), wide::f32x8::splat(f32::INFINITY)).move_mask() == 0xff;
        finite & (self.tmin <= self.tmax)
    }

    pub fn to_f64(&self) -> SegmentF64 {
        SegmentF64 {
            o: self.origin.as_dvec3(),
            d: self.dir.as_dvec3(),
            tmin: self.tmin as f64,
            tmax: self.tmax as f64,
        }
    }
}

/// The segment in double precision: segment tests and grid walks run in f64 so that their error
/// stays far below the stores' tolerances even for origins far outside the photons' bounds.
#[derive(Clone, Copy, Debug)]
pub struct SegmentF64 {
    pub o: DVec3,
    pub d: DVec3,
    pub tmin: f64,
    pub tmax: f64,
}

impl SegmentF64 {
    pub fn at(&self, t: f64) -> DVec3 {
        self.o + self.d * t
    }

    /// How far, in length, the f64 rounding of [`segment_enters_ball`] (and of clipping and grid
    /// walks) can move a decision away from exact geometry, for balls whose centres have
    /// coordinates summing to at most `magnitude` in absolute value. The errors come from
    /// `o - c`, `d tmin` and the closest approach, each a few ulps of `|o| + |c| + |d tmin|`.
    /// Stores prune a segment only while this stays within their guard's limit (the tree
    /// stores' walks widen every test by more); beyond it they test every photon (only
    /// segments with coordinates near 1e30 and beyond).
    pub fn rounding_reach(&self, magnitude: f64) -> f64 {
        let l1 = |v: DVec3| v.abs().element_sum();
        32.0 * f64::EPSILON * (l1(self.o) + magnitude + l1(self.d) * self.tmin.abs())
    }
}

/// A photon found by a segment query: its id and the parameter where the segment enters its
/// ball (`tmin` when the segment starts inside).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct SegmentHit {
    pub id: u32,
    pub t: f32,
}

/// Cells per axis of [`morton_code`].
pub const MORTON_CELLS: f32 = 1024.0;

/// The Morton code (10 bits an axis, x lowest) of `p`'s cell in a grid of [`MORTON_CELLS`]
/// per axis with corner `lo` and `scale` cells per unit length; positions beyond the grid
/// take its border cells.
#[inline(always)]
pub fn morton_code(p: Vec3, lo: Vec3, scale: Vec3) -> u32 {
    let c = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(MORTON_CELLS - 1.0));
    spread_bits(c.x as u32) | spread_bits(c.y as u32) << 1 | spread_bits(c.z as u32) << 2
}

/// The low 10 bits of `x`, two zero bits after each.
fn spread_bits(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    (x | x << 2) & 0x0924_9249
}

/// `[f(0), f(1), f(2)]`: a value per axis. Unlike `[0, 1, 2].map(f)`, which can stay an
/// out-of-line call per use, this always inlines (the build and the queries call it per
/// photon and per cell).
#[inline(always)]
pub fn per_axis<T>(f: impl Fn(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}

/// The point predicate: closed ball, `|p - c|^2 <= r^2`, summed as `dx*dx + dy*dy + dz*dz` in f32.
/// The SIMD kernels evaluate exactly these operations in this order.
#[inline(always)]
pub fn point_in_ball(p: Vec3, c: Vec3, r2: f32) -> bool {
    let dx = p.x - c.x;
    let dy = p.y - c.y;
    let dz = p.z - c.z;
    dx * dx + dy * dy + dz * dz <= r2
}

/// The segment predicate, in f64: the smallest `t` in `[tmin, tmax]` with `|o + t d - c| <= r`,
/// or `None`. Closest approach first (stable for far origins), then the entry root.
#[inline(always)]
pub fn segment_enters_ball(s: &SegmentF64, c: DVec3, r2: f64) -> Option<f64> {
    let oc = s.o - c;
    let q0 = oc + s.d * s.tmin;
    if q0.dot(q0) <= r2 {
        return Some(s.tmin);
    }
    let a = s.d.dot(s.d);
    if a == 0.0 {
        return None;
    }
    let tc = -s.d.dot(oc) / a;
    let q = oc + s.d * tc;
    let h2 = q.dot(q);
    if h2 > r2 {
        return None;
    }
    let te = tc - ((r2 - h2) / a).sqrt();
    if te >= s.tmin && te <= s.tmax {
        Some(te)
    } else {
        None
    }
}

/// [`segment_enters_ball`] for four balls at once (centres `c`, squared radii `r2`): bit `k`
/// of the mask is set when the segment enters ball `k`, at `t[k]`. Lane for lane the same f64
/// operations in the same order as the scalar predicate (IEEE arithmetic rounds each lane as
/// it rounds a scalar), so the answers are bit-identical; without its branches, so that the
/// divisions and square roots of several candidates overlap instead of waiting on each other.
/// A lane with `r2 < 0` never matches.
#[inline(always)]
pub fn segment_enters_balls4(s: &SegmentF64, c: [f64x4; 3], r2: f64x4) -> (u32, [f64; 4]) {
    let splat = f64x4::splat;
    let dot = |u: [f64x4; 3], v: [f64x4; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let d = per_axis(|a| splat(s.d[a]));
    let oc = per_axis(|a| splat(s.o[a]) - c[a]);
    let q0 = per_axis(|a| oc[a] + splat(s.d[a] * s.tmin));
    let inside = dot(q0, q0).cmp_le(r2);
    // `-(d . oc) / a` as `(d . oc) / -a`: the same value, zero's sign included (a negation
    // as `0 - x` would turn -0 into +0). With `a = 0` every lane is NaN from here on, and
    // NaN matches nothing, as the scalar's early return.
    let a = s.d.dot(s.d);
    let tc = dot(d, oc) / splat(-a);
    let q = per_axis(|k| oc[k] + d[k] * tc);
    let h2 = dot(q, q);
    let te = tc - ((r2 - h2) / splat(a)).sqrt();
    let entered = h2.cmp_le(r2) & te.cmp_ge(splat(s.tmin)) & te.cmp_le(splat(s.tmax));
    let t = inside.blend(splat(s.tmin), te);
    ((inside | entered).move_mask() as u32, t.to_array())
}

/// The margin the tree stores add to sphere bounds, relative to the extent of all sphere
/// bounds: eight ulps of the extent, over the rounding of a point's and a centre's position
/// relative to the bounds' corner (half an ulp of the extent each), which the hash tree's cells
/// are found from. The bounds are conservative without it (grown by `r (1 + 16 eps)` and
/// rounded outwards), and segments prune with their own `eps` ([`LocalSegment`]). It was
/// 1e-5, larger than the radii of a room inside bounds 1000 times its size, whose points it
/// made 1.4x slower in both tree stores. (The hashed grid keeps a larger one of its own.)
pub const PRUNE_MARGIN_REL: f32 = 1e-6;

/// The tolerance of the tree stores' segment pruning, relative to the bounds' extent `S`
/// ([`LocalSegment`]): about 17 ulps of `S` (an ulp is at most 2^-23 S). It covers the f32
/// errors of the walks' tests, a few ulps of `S` (the frame's differences, the rounded unit
/// direction over a length of a few `S`, the products with the inverse), plus the f64 rounding
/// that the segment guard lets a walked segment have (2.5e-7 S), with room to spare. It was
/// 8e-6: in a set whose bounds are thousands of times its photons' spacing that width was
/// larger than the radii, and segments opened chunks whose balls they passed by several radii.
pub const SEGMENT_EPS_REL: f32 = 2e-6;

/// The segment in f32 in a frame near where it enters a store's bounds, with a unit direction
/// and the parameter measured in length, for cheap conservative pruning (eight lanes at a time)
/// before the exact f64 predicate.
///
/// The frame's origin `origin` is the entry point rounded to f32, and the segment starts at
/// `start` (the rounding residual, a few ulps of the coordinates) in that frame. Kernels form
/// `(c - origin) - start`: the first difference is between two f32 values at most about the
/// bounds' extent `S` apart, so it is exact or rounds by an ulp of `S`, whatever the magnitude of
/// the coordinates. Every f32 error is thus a few ulps of `S`, and every test widens by
/// `eps` ([`SEGMENT_EPS_REL`] of `S`): pruning is as tight for a set far from the origin as at the origin.
#[derive(Clone, Copy, Debug)]
pub struct LocalSegment {
    pub origin: Vec3,
    /// Where the segment starts in the frame at `origin` (tiny: the rounding residual).
    pub start: Vec3,
    /// Unit direction (zero for a zero direction); components too small to move the segment
    /// by a thousandth of `eps` over its length are zero.
    pub dir: Vec3,
    pub inv_dir: Vec3,
    /// 1 for a unit direction, 0 for a zero direction.
    pub inv_len2: f32,
    /// Local parameter range `[0, t_end]`: length along the segment from its entry point.
    pub t_end: f32,
    pub eps: f32,
}

/// A store's bounds as segment openings read them, worked out once per store: the planes in
/// f64 and the tolerance `eps` of the local frame.
#[derive(Clone, Copy, Debug)]
pub struct ClipBox {
    pub bounds: Aabb,
    lo: DVec3,
    hi: DVec3,
    /// The bounds' largest side (at least the smallest normal f32).
    extent: f32,
    eps: f32,
}

impl ClipBox {
    pub fn new(b: &Aabb) -> ClipBox {
        let extent = b.extent().max_element().max(f32::MIN_POSITIVE);
        ClipBox {
            bounds: *b,
            lo: b.min.as_dvec3(),
            hi: b.max.as_dvec3(),
            extent,
            eps: SEGMENT_EPS_REL * extent,
        }
    }
}

/// `min` and `max` of values that are never NaN: one instruction each (`f64::min` also
/// handles NaN, at three).
#[inline(always)]
fn min_of(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn max_of(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

impl LocalSegment {
    /// `s` restricted to `[t0, t1]`, seen from `s.at(t0)`, for a store whose bounds are `b`.
    pub fn new(s: &SegmentF64, t0: f64, t1: f64, b: &ClipBox) -> LocalSegment {
        let len = s.d.length();
        let inv_dir = |dir: Vec3| dir.recip();
        Self::from_parts(s, t0, t1, b, len, inv_dir)
    }

    /// `s` clipped to the box `b` (as [`Aabb::clip_segment`] with no margin) and seen from
    /// where it enters; `None` when it misses. The same segment as `clip_segment` and then
    /// [`LocalSegment::new`] give (up to an ulp of the inverse direction, which the tests'
    /// `eps` covers), with fewer divisions and branches: the clip's `1 / d` gives the inverse
    /// direction too.
    #[inline(always)]
    pub fn clip(s: &SegmentF64, b: &ClipBox) -> Option<LocalSegment> {
        if !s.d.cmpne(DVec3::ZERO).all() {
            let (t0, t1) = b.bounds.clip_per_axis(s, 0.0)?;
            return Some(Self::new(s, t0, t1, b));
        }
        let inv = s.d.recip();
        let (t0, t1) = clip_to_planes(b.lo, b.hi, s, inv)?;
        let len = s.d.length();
        // A zeroed component's inverse is infinite, as `recip` gives.
        let inv_dir = |dir: Vec3| {
            let i = (inv * len).as_vec3();
            Vec3::select(dir.cmpeq(Vec3::ZERO), Vec3::INFINITY, i)
        };
        Some(Self::from_parts(s, t0, t1, b, len, inv_dir))
    }

    #[inline(always)]
    fn from_parts(
        s: &SegmentF64,
        t0: f64,
        t1: f64,
        b: &ClipBox,
        len: f64,
        inv_dir: impl Fn(Vec3) -> Vec3,
    ) -> LocalSegment {
        let (extent, eps) = (b.extent, b.eps);
        let t_end = ((t1 - t0) * len) as f32;
        let entry = s.at(t0);
        let origin = entry.as_vec3();
        let start = (entry - origin.as_dvec3()).as_vec3();
        let (mut dir, inv_len2) = if len > 0.0 {
            ((s.d * (1.0 / len)).as_vec3(), 1.0)
        } else {
            (Vec3::ZERO, 0.0)
        };
        // Components too small to move the segment by a thousandth of `eps` are zero.
        let tiny = dir.abs() * (t_end + extent);
        dir = Vec3::select(tiny.cmple(Vec3::splat(eps * 1e-3)), Vec3::ZERO, dir);
        LocalSegment {
            origin,
            start,
            dir,
            inv_dir: inv_dir(dir),
            inv_len2: if dir == Vec3::ZERO { 0.0 } else { inv_len2 },
            t_end,
            eps,
        }
    }

    /// False only when the segment certainly misses the box grown by `eps`.
    #[inline(always)]
    pub fn may_meet(&self, b: &Aabb) -> bool {
        let mut t0 = 0.0f32;
        let mut t1 = self.t_end;
        for a in 0..3 {
            let lo = (b.min[a] - self.origin[a]) - self.start[a] - self.eps;
            let hi = (b.max[a] - self.origin[a]) - self.start[a] + self.eps;
            if self.dir[a] == 0.0 {
                if lo > 0.0 || hi < 0.0 {
                    return false;
                }
            } else {
                let (ta, tb) = (lo * self.inv_dir[a], hi * self.inv_dir[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        t0 <= t1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_codes_interleave_the_cells() {
        assert_eq!(spread_bits(0b11), 0b1001);
        assert_eq!(spread_bits(0x3ff), 0x0924_9249);
        let code = |x, y, z| morton_code(Vec3::new(x, y, z), Vec3::ZERO, Vec3::ONE);
        assert_eq!(code(1.0, 0.0, 0.0), 1);
        assert_eq!(code(0.0, 1.5, 0.0), 2);
        assert_eq!(code(0.0, 0.0, 1.0), 4);
        assert_eq!(code(-5.0, 2000.0, 0.0), 0x1249_2492);
    }

    /// Segments against a box, from inside, outside, along its faces and far away, with
    /// directions of every sign and size.
    fn segments(count: usize) -> Vec<SegmentF64> {
        let mut rng = crate::test_rng::xorshift(0x9e37_79b9_7f4a_7c15);
        let mut next = move || (rng() >> 11) as f64 / (1u64 << 53) as f64;
        let mut out = Vec::new();
        for k in 0..count {
            let pick = |v: f64, k: usize| match k % 4 {
                0 => v * 6.0 - 3.0,
                1 => [-1.0, 2.0][(v * 2.0) as usize],
                2 => (v * 8.0).floor() / 4.0 - 0.5,
                _ => (v * 1e6 - 5e5) * 1e3,
            };
            let o = DVec3::new(pick(next(), k), pick(next(), k / 4), pick(next(), k / 16));
            let d = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5)
                * [1.0, 1e-30, 1e20][k % 3]
                * if k % 5 == 0 { 1e-3 } else { 1.0 };
            let to_f32 = |v: DVec3| v.as_vec3().as_dvec3();
            let (t0, t1) = (next() * 4.0 - 2.0, next() * 8.0);
            out.push(SegmentF64 {
                o: to_f32(o),
                d: to_f32(d),
                tmin: t0.min(t1) as f32 as f64,
                tmax: t0.max(t1) as f32 as f64,
            });
        }
        out
    }

    #[test]
    fn clipping_without_branches_gives_the_per_axis_values() {
        let b = Aabb {
            min: Vec3::new(-1.0, -0.5, 0.0),
            max: Vec3::new(2.0, 0.5, 0.25),
        };
        let mut met = 0;
        for s in segments(20_000) {
            if s.d.cmpeq(DVec3::ZERO).any() {
                continue;
            }
            for margin in [0.0, 1e-3] {
                let fast = b.clip_moving(&s, s.d.recip(), margin);
                assert_eq!(fast, b.clip_per_axis(&s, margin), "{s:?}");
                met += fast.is_some() as usize;
            }
            // The fused local frame is the frame of `clip_segment` and `new`.
            let Some((t0, t1)) = b.clip_segment(&s, 0.0) else {
                assert!(LocalSegment::clip(&s, &ClipBox::new(&b)).is_none());
                continue;
            };
            let (a, c) = (
                LocalSegment::clip(&s, &ClipBox::new(&b)).expect("meets"),
                LocalSegment::new(&s, t0, t1, &ClipBox::new(&b)),
            );
            assert_eq!(
                (a.origin, a.start, a.t_end, a.eps),
                (c.origin, c.start, c.t_end, c.eps)
            );
            assert_eq!(a.inv_len2, c.inv_len2);
            for k in 0..3 {
                let close =
                    |x: f32, y: f32| x == y || (x - y).abs() <= 4.0 * f32::EPSILON * y.abs();
                assert!(close(a.dir[k], c.dir[k]), "{a:?} {c:?}");
                assert!(close(a.inv_dir[k], c.inv_dir[k]), "{a:?} {c:?}");
            }
        }
        assert!(met > 500, "only {met} segments met the box");
    }

    #[test]
    fn four_balls_at_once_give_the_scalar_predicates_answers_bit_for_bit() {
        let mut rng = crate::test_rng::xorshift(0x51f1_5e7e_c0de_f00d);
        let mut next = move || (rng() >> 11) as f64 / (1u64 << 53) as f64;
        let mut list = segments(3000);
        // No motion at all: the scalar returns early, the lanes run on NaN.
        list.push(SegmentF64 {
            o: DVec3::new(0.5, -0.25, 2.0),
            d: DVec3::ZERO,
            tmin: -1.0,
            tmax: 1.0,
        });
        let (mut inside, mut entered, mut missed, mut still) = (0, 0, 0, 0);
        for s in &list {
            let len = s.d.length();
            let span = (len * (s.tmax - s.tmin)).max(if len == 0.0 { 1.0 } else { 1e-30 });
            for _ in 0..8 {
                let mut c = [[0.0; 4]; 3];
                let mut r2 = [0.0; 4];
                for k in 0..4 {
                    // Radii from nothing to wider than the segment, kept where their squares
                    // are normal f32 values.
                    let r = [0.0, 1e-6, 1e-3, 0.05, 0.3, 1.0, 4.0][(next() * 7.0) as usize] * span;
                    let r = if r == 0.0 { 0.0 } else { r.clamp(1e-18, 1e18) };
                    let off = DVec3::new(next(), next(), next()) * 2.0 - 1.0;
                    let at = match (next() * 8.0) as u32 {
                        // On the ball's surface through the segment's start: the inside test's
                        // edge.
                        0 => s.at(s.tmin) + off.normalize_or(DVec3::X) * r,
                        // Off a segment without motion, beyond the ball's radius.
                        1 if len == 0.0 => s.o + off.normalize_or(DVec3::X) * (r * 2.0 + 1.0),
                        // Near the segment's line, before, on and beyond its range.
                        _ => {
                            s.at(s.tmin + (next() * 1.4 - 0.2) * (s.tmax - s.tmin)) + off * r * 1.2
                        }
                    };
                    for a in 0..3 {
                        c[a][k] = at[a] as f32 as f64;
                    }
                    let centre = DVec3::new(c[0][k], c[1][k], c[2][k]);
                    // The padding's `r2 = -1` too, and radii exactly at the two comparisons'
                    // edges (the scalar's squared distances at the start and at the closest
                    // approach), where a last bit computed otherwise turns the answer.
                    let oc = s.o - centre;
                    let q0 = oc + s.d * s.tmin;
                    let q = oc + s.d * (-s.d.dot(oc) / s.d.dot(s.d));
                    r2[k] = match (next() * 20.0) as u32 {
                        0 => -1.0,
                        1 => q0.dot(q0),
                        2 if len > 0.0 => q.dot(q),
                        _ => (r as f32 * r as f32) as f64,
                    };
                }
                let (mask, t) = segment_enters_balls4(s, c.map(f64x4::from), f64x4::from(r2));
                for k in 0..4 {
                    let centre = DVec3::new(c[0][k], c[1][k], c[2][k]);
                    let scalar = segment_enters_ball(s, centre, r2[k]);
                    let lanes = (mask >> k & 1 == 1).then_some(t[k]);
                    assert_eq!(
                        scalar.map(f64::to_bits),
                        lanes.map(f64::to_bits),
                        "{s:?}, centre {centre}, r2 {}",
                        r2[k]
                    );
                    match scalar {
                        Some(t) if t == s.tmin => inside += 1,
                        Some(_) => entered += 1,
                        None if len == 0.0 => still += 1,
                        None => missed += 1,
                    }
                }
            }
        }
        assert!(
            inside > 1000 && entered > 1000 && missed > 1000 && still > 3,
            "{inside} inside, {entered} entered, {missed} missed, {still} missed without motion"
        );
    }
}
