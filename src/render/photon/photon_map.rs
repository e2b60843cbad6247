//! The phase's photon map: the store (or one store per material) over the surface photons,
//! the compact records that gathers read, and the density radius policy (where each photon's
//! surface ends is [`super::surface_limits`]).

use super::camera_pass::{CameraPhoton, SurfacePhotons};
use super::ring_sums::ring_at;
use super::surface_limits::{disc_share, SurfaceLimits, Walls};
use crate::render::bsdf::Bsdf;
use crate::render::params::RenderParams;
use crate::render::RenderError;
use crate::store::{build_store, PhotonStore, Queries, StoreParams, StoreStats};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

/// The phase's photon store, or one store per material (`group_by_material`).
pub(crate) struct PhotonMap {
    stores: Vec<Box<dyn PhotonStore>>,
    /// Per store, the global index of each of its photons (grouped maps only).
    members: Vec<Vec<u32>>,
    /// Per material, its store (grouped maps only; `u32::MAX` for none).
    by_material: Vec<u32>,
    /// The photons whose discs may reach past the edge of their surface ([`SurfaceLimits`]).
    edges: Vec<u32>,
    /// Per photon, the distances to the walls its disc meets ([`SurfaceLimits`]).
    walls: Vec<Walls>,
}

impl PhotonMap {
    /// Builds the map over `photons`. Ungrouped, the store is built from the photons' own
    /// centre and radius arrays; grouped, one from each material's share.
    pub fn build(
        photons: &SurfacePhotons,
        limits: SurfaceLimits,
        params: &StoreParams,
        materials: usize,
        grouped: bool,
    ) -> Result<PhotonMap, RenderError> {
        // Surface photons are asked at light hits only.
        let params = &params.for_queries(Queries::Points);
        let store_of = |idx: &[u32]| {
            let centers: Vec<[f32; 3]> = idx.iter().map(|&i| photons.centers[i as usize]).collect();
            let radii: Vec<f32> = idx.iter().map(|&i| photons.radii[i as usize]).collect();
            build_store(&centers, &radii, params).map_err(RenderError::Store)
        };
        if !grouped {
            let store = build_store(&photons.centers, &photons.radii, params)
                .map_err(RenderError::Store)?;
            return Ok(PhotonMap {
                stores: vec![store],
                members: Vec::new(),
                by_material: Vec::new(),
                edges: limits.edges,
                walls: limits.walls,
            });
        }
        let mut groups: Vec<(u32, Vec<u32>)> =
            (0..materials as u32).map(|m| (m, Vec::new())).collect();
        for (i, p) in photons.photons.iter().enumerate() {
            groups[p.material as usize].1.push(i as u32);
        }
        groups.retain(|g| !g.1.is_empty());
        // Largest first, so that the last builds running in parallel are the short ones.
        groups.sort_by(|a, b| b.1.len().cmp(&a.1.len()).then(a.0.cmp(&b.0)));
        let stores = groups
            .par_iter()
            .map(|g| store_of(&g.1))
            .collect::<Result<Vec<_>, _>>()?;
        let mut by_material = vec![u32::MAX; materials];
        for (s, g) in groups.iter().enumerate() {
            by_material[g.0 as usize] = s as u32;
        }
        Ok(PhotonMap {
            stores,
            members: groups.into_iter().map(|g| g.1).collect(),
            by_material,
            edges: limits.edges,
            walls: limits.walls,
        })
    }

    /// Per photon, the distances to the walls of a concave corner that its disc meets.
    pub fn walls(&self) -> &[Walls] {
        &self.walls
    }

    /// The photons near an edge ([`SurfaceLimits::edges`]), whose rings' share on their
    /// surface the light pass measures ([`super::coverage`]).
    pub fn edges(&self) -> &[u32] {
        &self.edges
    }

    /// The store that a hit on `material` reads, in a grouped map (none for a material
    /// without photons).
    fn store_of(&self, material: u32) -> Option<usize> {
        self.by_material
            .get(material as usize)
            .filter(|&&s| s != u32::MAX)
            .map(|&s| s as usize)
    }

    /// Global indices of the photons whose spheres contain `p`, from the store that a hit on
    /// `material` reads (`local` is scratch for grouped maps): one query, the definition that
    /// [`PhotonMap::query_all`] is tested against.
    #[cfg(test)]
    pub fn query(&self, material: u32, p: Vec3, found: &mut Vec<u32>, local: &mut Vec<u32>) {
        if self.by_material.is_empty() {
            // Ungrouped: one store (of possibly no photons).
            if let Some(store) = self.stores.first() {
                store.query_point(p, found);
            }
            return;
        }
        let Some(s) = self.store_of(material) else {
            return;
        };
        local.clear();
        self.stores[s].query_point(p, local);
        let members = &self.members[s];
        found.extend(local.iter().map(|&id| members[id as usize]));
    }

    /// `PhotonMap::query` (the tests' one-query definition) for every `(material, point)` of
    /// `queries` in turn, through the stores' batch queries (which overlap the cache misses of
    /// neighbouring queries): appends the photons of query `k` to `found` and then pushes
    /// `found.len()` onto `ends`.
    pub fn query_all(
        &self,
        queries: &[(u32, Vec3)],
        found: &mut Vec<u32>,
        ends: &mut Vec<usize>,
        scratch: &mut BatchScratch,
    ) {
        let BatchScratch {
            points,
            local,
            local_ends,
            spans,
            order,
            ends_by_store,
        } = scratch;
        if self.by_material.is_empty() {
            points.clear();
            points.extend(queries.iter().map(|q| q.1));
            match self.stores.first() {
                Some(store) => store.query_points(points, found, ends),
                None => ends.extend(std::iter::repeat_n(found.len(), queries.len())),
            }
            return;
        }
        // Grouped: the queries ordered by store (a stable counting sort; `stores.len()` stands
        // for no store), each store's share answered in one batch into `local` as global ids;
        // the answers then go out in the queries' order.
        let none = self.stores.len();
        let store_of = |material: u32| self.store_of(material).unwrap_or(none);
        ends_by_store.clear();
        ends_by_store.resize(none + 1, 0);
        for q in queries {
            ends_by_store[store_of(q.0)] += 1;
        }
        let mut sum = 0;
        for e in ends_by_store.iter_mut() {
            (*e, sum) = (sum, sum + *e);
        }
        // Each store's first slot, advanced past its queries: then where they end.
        order.clear();
        order.resize(queries.len(), 0);
        for (k, q) in queries.iter().enumerate() {
            let s = &mut ends_by_store[store_of(q.0)];
            order[*s] = k as u32;
            *s += 1;
        }
        spans.clear();
        spans.resize(queries.len(), (0, 0));
        local.clear();
        let mut first_of_store = 0;
        for (s, store) in self.stores.iter().enumerate() {
            let mine = &order[first_of_store..ends_by_store[s]];
            first_of_store = ends_by_store[s];
            if mine.is_empty() {
                continue;
            }
            points.clear();
            points.extend(mine.iter().map(|&k| queries[k as usize].1));
            let (first, members) = (local.len(), &self.members[s]);
            local_ends.clear();
            store.query_points(points, local, local_ends);
            for id in &mut local[first..] {
                *id = members[*id as usize];
            }
            let mut start = first;
            for (&k, &end) in mine.iter().zip(local_ends.iter()) {
                spans[k as usize] = (start, end);
                start = end;
            }
        }
        for &(start, end) in spans.iter() {
            found.extend_from_slice(&local[start..end]);
            ends.push(found.len());
        }
    }

    /// Stats of the first (largest) store; empty ones when there is none (a grouped map of
    /// a phase without surface photons, as in dense fog).
    pub fn stats(&self) -> StoreStats {
        self.stores.first().map(|s| s.stats()).unwrap_or_default()
    }
}

/// Reusable buffers of [`PhotonMap::query_all`].
#[derive(Default)]
pub(crate) struct BatchScratch {
    points: Vec<Vec3>,
    local: Vec<u32>,
    local_ends: Vec<usize>,
    /// Per query, its answers in `local`.
    spans: Vec<(usize, usize)>,
    /// The queries' indices, ordered by store, and where each store's end.
    order: Vec<u32>,
    ends_by_store: Vec<usize>,
}

/// What a gather reads of a camera photon, in 68 bytes, so that the light pass reads the big
/// [`CameraPhoton`] only for non-diffuse photons.
#[derive(Clone, Copy)]
pub(crate) struct GatherPhoton {
    /// The shading frame's normal.
    pub n: Vec3,
    pub pixel: u32,
    /// Diffuse: `throughput * albedo / pi`, the whole response to unit flux before the kernel.
    pub weight: Vec3,
    /// How the photon responds: see [`GatherKind`].
    pub kind: GatherKind,
    pub center: Vec3,
    /// The squared radius.
    pub r2: f32,
    /// Where walls cut the disc ([`SurfaceLimits`]); the kernel's area leaves out the part
    /// behind them.
    pub walls: Walls,
    /// Per ring, the share of its disc on the photon's surface: 1, or for a photon near an
    /// edge as its probes measured it ([`super::coverage`]).
    pub cover: [f32; RING_COUNT],
}

/// The kernel's half thickness across the photon's surface, in radii. The store finds the
/// spheres around a light hit; of those, the gather keeps the hits within this distance of
/// the photon's tangent plane. The kernel is thereby a disc (normalised by its area), and
/// light landing on a nearby parallel surface (a reflector under a plate, the floor under a
/// thin object) is not collected. A surface curved with a radius of at least
/// `r / (2 KERNEL_FLATNESS)` stays inside the slab over the whole disc.
pub(crate) const KERNEL_FLATNESS: f32 = 0.25;

/// The nested kernel radii, as fractions of a photon's radius. A photon's estimate uses the
/// smallest disc that holds at least [`RenderParams::adaptive_hits`] light hits of the phase,
/// so that where light is plentiful the kernel is smaller than small features (extraction
/// dots, caustics, the corners of a room), and where it is scarce the full radius keeps the
/// variance down.
pub(crate) const RINGS: [f32; RING_COUNT] = [0.25, 0.5, 1.0];
/// Kernel rings per photon (the last is the full radius).
pub(crate) const RING_COUNT: usize = 3;

impl GatherPhoton {
    /// The innermost ring (index into [`RINGS`]) holding a hit at `p`, or `None` when the hit
    /// is off the photon's surface (outside the slab of half thickness
    /// [`KERNEL_FLATNESS`] radii).
    pub fn ring(&self, p: Vec3) -> Option<usize> {
        let to = p - self.center;
        let off = self.n.dot(to);
        if off * off > KERNEL_FLATNESS * KERNEL_FLATNESS * self.r2 {
            return None;
        }
        ring_at(to.length_squared(), self.r2)
    }
}

/// The ring a photon's estimate uses, from its hits per ring: the smallest whose disc holds
/// at least `wanted` hits (the full radius when none does, or when `wanted` is 0).
pub(crate) fn chosen_ring(hits: [u32; RING_COUNT], wanted: u32) -> usize {
    if wanted == 0 {
        return RING_COUNT - 1;
    }
    let mut inside = 0;
    for (ring, h) in hits.iter().enumerate().take(RING_COUNT - 1) {
        inside += h;
        if inside >= wanted {
            return ring;
        }
    }
    RING_COUNT - 1
}

/// A gather record's response to light arriving from `wi`.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(u32)]
pub(crate) enum GatherKind {
    /// Diffuse, seen from above its normal: `weight` where `wi` is above too.
    DiffuseAbove,
    /// Diffuse, seen from below its normal: `weight` where `wi` is below too.
    DiffuseBelow,
    /// Anything else: the full BSDF is evaluated.
    Other,
}

impl GatherPhoton {
    pub fn new(c: &CameraPhoton, center: Vec3, radius: f32) -> GatherPhoton {
        let (weight, kind) = match c.bsdf {
            Bsdf::Diffuse { albedo } if c.wo.z != 0.0 => (
                c.throughput * (albedo * (1.0 / PI)),
                if c.wo.z > 0.0 {
                    GatherKind::DiffuseAbove
                } else {
                    GatherKind::DiffuseBelow
                },
            ),
            _ => (Vec3::ZERO, GatherKind::Other),
        };
        GatherPhoton {
            n: c.frame.n,
            pixel: c.pixel,
            weight,
            kind,
            center,
            r2: radius * radius,
            walls: [f32::INFINITY; 2],
            cover: [1.0; RING_COUNT],
        }
    }

    /// The same record with the disc cut by `walls`.
    pub fn with_walls(self, walls: Walls) -> GatherPhoton {
        GatherPhoton { walls, ..self }
    }

    /// The area of ring `ring`'s disc that lies on the photon's surface.
    pub fn ring_area(&self, ring: usize) -> f32 {
        let radius = RINGS[ring] * self.r2.sqrt();
        PI * radius * radius * disc_share(self.walls, radius) * self.cover[ring]
    }
}

/// [`RadiusPolicy::Density`](crate::render::params::RadiusPolicy::Density): rescales every
/// radius by the local photon density, counted with a store over the footprint radii.
pub(crate) fn adapt_radii(
    photons: &mut SurfacePhotons,
    params: &RenderParams,
) -> Result<(), RenderError> {
    let store_params = params.store.for_queries(Queries::Points);
    let store =
        build_store(&photons.centers, &photons.radii, &store_params).map_err(RenderError::Store)?;
    let k = PI * params.radius_scale * params.radius_scale * params.samples_per_pixel.max(1) as f32;
    // In batches through `query_points`, which overlaps the misses of neighbouring queries.
    let mut counts = vec![0usize; photons.centers.len()];
    counts
        .par_chunks_mut(256)
        .zip(photons.centers.par_chunks(256))
        .for_each_init(
            || (Vec::new(), Vec::new(), Vec::new()),
            |(points, found, ends), (counts, centers)| {
                points.clear();
                points.extend(centers.iter().map(|&c| Vec3::from(c)));
                found.clear();
                ends.clear();
                store.query_points(points, found, ends);
                let mut start = 0;
                for (n, &end) in counts.iter_mut().zip(ends.iter()) {
                    *n = end - start;
                    start = end;
                }
            },
        );
    for (r, n) in photons.radii.iter_mut().zip(counts) {
        *r *= (k / n.max(1) as f32).sqrt().clamp(0.5, 2.0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::photon::test_scenes::photon;

    fn grid(n: usize, material_of: impl Fn(usize) -> u32) -> SurfacePhotons {
        let mut s = SurfacePhotons::default();
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        for i in 0..n {
            s.photons.push(photon(diffuse, Vec3::Z, material_of(i)));
            s.centers.push([i as f32, 0.0, 0.0]);
            s.radii.push(0.6);
        }
        s
    }

    #[test]
    fn diffuse_records_hold_the_whole_response() {
        let albedo = Vec3::new(0.5, 0.25, 1.0);
        let c = photon(Bsdf::Diffuse { albedo }, Vec3::Z, 0);
        let g = GatherPhoton::new(&c, Vec3::ZERO, 2.0);
        assert_eq!(g.kind, GatherKind::DiffuseAbove);
        let want = albedo / PI;
        assert!((g.weight - want).abs().max_element() < 1e-7);
        let below = GatherPhoton::new(
            &photon(Bsdf::Diffuse { albedo }, -Vec3::Z, 0),
            Vec3::ZERO,
            2.0,
        );
        assert_eq!(below.kind, GatherKind::DiffuseBelow);
        let glossy = Bsdf::Glossy {
            reflectance: Vec3::ONE,
            roughness: 0.3,
        };
        assert_eq!(
            GatherPhoton::new(&photon(glossy, Vec3::Z, 0), Vec3::ZERO, 1.0).kind,
            GatherKind::Other
        );
    }

    #[test]
    fn rings_nest_and_the_disc_keeps_to_its_surface() {
        let c = photon(Bsdf::Diffuse { albedo: Vec3::ONE }, Vec3::Z, 0);
        let g = GatherPhoton::new(&c, Vec3::new(1.0, 1.0, 0.0), 2.0);
        let at = |x: f32, z: f32| g.ring(Vec3::new(1.0 + x, 1.0, z));
        assert_eq!(at(0.4, 0.0), Some(0));
        assert_eq!(at(0.9, 0.0), Some(1));
        assert_eq!(at(1.9, 0.0), Some(2));
        // A parallel surface a third of the radius away, and one just inside the slab.
        assert_eq!(at(0.1, 0.67), None);
        assert_eq!(at(0.1, 0.45), Some(0));
        assert_eq!(at(0.1, -0.67), None);
    }

    #[test]
    fn the_smallest_ring_with_enough_hits_is_chosen() {
        assert_eq!(chosen_ring([40, 0, 0], 32), 0);
        assert_eq!(chosen_ring([20, 20, 100], 32), 1);
        assert_eq!(chosen_ring([2, 3, 100], 32), 2);
        assert_eq!(
            chosen_ring([100, 100, 100], 0),
            2,
            "0: always the full radius"
        );
    }

    /// Surface photons are asked at light hits only: their hash tree has no segment index.
    #[test]
    fn the_surface_store_is_built_for_points() {
        let photons = grid(400, |_| 0);
        let params = StoreParams::default();
        let limits = SurfaceLimits::of(&photons, (400, 1));
        let map = PhotonMap::build(&photons, limits, &params, 1, false).unwrap();
        let built = |queries| {
            let params = params.for_queries(queries);
            build_store(&photons.centers, &photons.radii, &params)
                .unwrap()
                .stats()
        };
        assert_eq!(map.stats(), built(Queries::Points));
        assert!(map.stats().bytes < built(Queries::PointsAndSegments).bytes);
    }

    #[test]
    fn grouped_maps_answer_with_global_ids_from_the_hit_material_only() {
        let photons = grid(10, |i| (i % 2) as u32);
        let params = StoreParams::default();
        let build = |grouped| {
            let limits = SurfaceLimits::of(&photons, (10, 1));
            PhotonMap::build(&photons, limits, &params, 3, grouped).unwrap()
        };
        let (one, grouped) = (build(false), build(true));
        let (mut found, mut local) = (Vec::new(), Vec::new());
        one.query(0, Vec3::new(4.5, 0.0, 0.0), &mut found, &mut local);
        found.sort_unstable();
        assert_eq!(found, vec![4, 5]);
        found.clear();
        grouped.query(1, Vec3::new(4.5, 0.0, 0.0), &mut found, &mut local);
        assert_eq!(found, vec![5]);
        found.clear();
        // Material 2 has no photons, and so no store.
        grouped.query(2, Vec3::new(4.5, 0.0, 0.0), &mut found, &mut local);
        assert!(found.is_empty());
    }

    #[test]
    fn batch_queries_answer_as_single_ones_in_order() {
        // Photons of materials 0, 1 and 3 on a line (material 2 has none), and landings on
        // every material, mixed, some between photons and some off the line.
        let photons = grid(40, |i| [0, 1, 3][i % 3]);
        let params = StoreParams::default();
        let mut next = crate::test_rng::unit_f32s(7);
        let queries: Vec<(u32, Vec3)> = (0..300)
            .map(|_| {
                (
                    (next() * 4.0) as u32,
                    Vec3::new(next() * 42.0 - 1.0, next() - 0.5, 0.0),
                )
            })
            .collect();
        for grouped in [false, true] {
            let limits = SurfaceLimits::of(&photons, (40, 1));
            let map = PhotonMap::build(&photons, limits, &params, 4, grouped).unwrap();
            let (mut found, mut ends, mut scratch) =
                (vec![99], Vec::new(), BatchScratch::default());
            // Twice, so that the scratch comes back used.
            for _ in 0..2 {
                found.truncate(1);
                ends.clear();
                map.query_all(&queries, &mut found, &mut ends, &mut scratch);
                assert_eq!(ends.len(), queries.len());
                let (mut start, mut nonempty) = (1, 0);
                for (&(m, p), &end) in queries.iter().zip(&ends) {
                    let (mut want, mut local) = (Vec::new(), Vec::new());
                    map.query(m, p, &mut want, &mut local);
                    let mut got = found[start..end].to_vec();
                    got.sort_unstable();
                    want.sort_unstable();
                    assert_eq!(got, want, "grouped {grouped}, material {m} at {p}");
                    nonempty += !want.is_empty() as usize;
                    start = end;
                }
                assert!(nonempty > 50, "{nonempty} queries found photons");
                assert_eq!(found[0], 99, "answers are appended");
            }
        }
    }

    #[test]
    fn density_radii_shrink_where_photons_crowd_and_grow_where_sparse() {
        // A dense cluster of 200 photons and one photon far from it, all of radius 0.5.
        let mut photons = grid(0, |_| 0);
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        for i in 0..200 {
            photons.photons.push(photon(diffuse, Vec3::Z, 0));
            photons
                .centers
                .push([(i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0]);
            photons.radii.push(0.5);
        }
        photons.photons.push(photon(diffuse, Vec3::Z, 0));
        photons.centers.push([100.0, 0.0, 0.0]);
        photons.radii.push(0.5);
        let params = RenderParams {
            radius_scale: 2.0,
            ..RenderParams::default()
        };
        adapt_radii(&mut photons, &params).unwrap();
        assert_eq!(photons.radii[0], 0.25, "crowded: halved (the clamp)");
        assert_eq!(photons.radii[200], 1.0, "alone: doubled (the clamp)");
    }
}
