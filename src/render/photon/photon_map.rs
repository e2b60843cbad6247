//! The phase's photon map: the store (or one store per material) over the surface photons,
//! the compact records that gathers read, and the density radius policy.

use super::camera_pass::{CameraPhoton, SurfacePhotons};
use crate::render::bsdf::Bsdf;
use crate::render::params::RenderParams;
use crate::render::RenderError;
use crate::store::{build_store, PhotonStore, StoreParams, StoreStats};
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
}

impl PhotonMap {
    /// Builds the map over `photons`. Ungrouped, the store is built from the photons' own
    /// centre and radius arrays; grouped, from each material's share of them.
    pub fn build(
        photons: &SurfacePhotons,
        params: &StoreParams,
        materials: usize,
        grouped: bool,
    ) -> Result<PhotonMap, RenderError> {
        if !grouped {
            let store = build_store(&photons.centers, &photons.radii, params)
                .map_err(RenderError::Store)?;
            return Ok(PhotonMap {
                stores: vec![store],
                members: Vec::new(),
                by_material: Vec::new(),
            });
        }
        let store_of = |idx: &[u32]| {
            let centers: Vec<[f32; 3]> = idx.iter().map(|&i| photons.centers[i as usize]).collect();
            let radii: Vec<f32> = idx.iter().map(|&i| photons.radii[i as usize]).collect();
            build_store(&centers, &radii, params).map_err(RenderError::Store)
        };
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
        })
    }

    /// Global indices of the photons whose spheres contain `p`, from the store that a hit on
    /// `material` reads (`local` is scratch for grouped maps).
    pub fn query(&self, material: u32, p: Vec3, found: &mut Vec<u32>, local: &mut Vec<u32>) {
        if self.by_material.is_empty() {
            // Ungrouped: one store (of possibly no photons).
            if let Some(store) = self.stores.first() {
                store.query_point(p, found);
            }
            return;
        }
        let Some(&s) = self
            .by_material
            .get(material as usize)
            .filter(|&&s| s != u32::MAX)
        else {
            return;
        };
        local.clear();
        self.stores[s as usize].query_point(p, local);
        let members = &self.members[s as usize];
        found.extend(local.iter().map(|&id| members[id as usize]));
    }

    /// Stats of the first (largest) store; empty ones when there is none (a grouped map of
    /// a phase without surface photons, as in dense fog).
    pub fn stats(&self) -> StoreStats {
        self.stores.first().map(|s| s.stats()).unwrap_or_default()
    }
}

/// What a gather reads of a camera photon, in 48 bytes, so that the light pass reads the big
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
pub(crate) const RINGS: [f32; 3] = [0.25, 0.5, 1.0];

impl GatherPhoton {
    /// The innermost ring (index into [`RINGS`]) holding a hit at squared distance `d2`, or
    /// `None` when the hit is off the photon's surface.
    pub fn ring(&self, p: Vec3) -> Option<usize> {
        let to = p - self.center;
        let off = self.n.dot(to);
        if off * off > KERNEL_FLATNESS * KERNEL_FLATNESS * self.r2 {
            return None;
        }
        let d2 = to.length_squared();
        Some(if d2 <= RINGS[0] * RINGS[0] * self.r2 {
            0
        } else if d2 <= RINGS[1] * RINGS[1] * self.r2 {
            1
        } else {
            2
        })
    }
}

/// The ring a photon's estimate uses, from its hits per ring: the smallest whose disc holds
/// at least `wanted` hits (the full radius when none does, or when `wanted` is 0).
pub(crate) fn chosen_ring(hits: [u32; 3], wanted: u32) -> usize {
    if wanted == 0 {
        return 2;
    }
    let mut inside = 0;
    for (ring, h) in hits.iter().enumerate().take(2) {
        inside += h;
        if inside >= wanted {
            return ring;
        }
    }
    2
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
        }
    }
}

/// [`RadiusPolicy::Density`](crate::render::params::RadiusPolicy::Density): rescales every
/// radius by the local photon density, counted with a store over the footprint radii.
pub(crate) fn adapt_radii(
    photons: &mut SurfacePhotons,
    params: &RenderParams,
) -> Result<(), RenderError> {
    let store =
        build_store(&photons.centers, &photons.radii, &params.store).map_err(RenderError::Store)?;
    let k = PI * params.radius_scale * params.radius_scale * params.samples_per_pixel.max(1) as f32;
    let counts: Vec<usize> = photons
        .centers
        .par_iter()
        .map_init(Vec::new, |found, c| {
            found.clear();
            store.query_point(Vec3::from(*c), found);
            found.len()
        })
        .collect();
    for (r, n) in photons.radii.iter_mut().zip(counts) {
        *r *= (k / n.max(1) as f32).sqrt().clamp(0.5, 2.0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampling::Frame;

    fn photon(bsdf: Bsdf, wo: Vec3, material: u32) -> CameraPhoton {
        CameraPhoton {
            material,
            frame: Frame::new(Vec3::Z),
            wo,
            bsdf,
            pixel: 3,
            throughput: Vec3::ONE,
        }
    }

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

    #[test]
    fn grouped_maps_answer_with_global_ids_from_the_hit_material_only() {
        let photons = grid(10, |i| (i % 2) as u32);
        let params = StoreParams::default();
        let one = PhotonMap::build(&photons, &params, 3, false).unwrap();
        let grouped = PhotonMap::build(&photons, &params, 3, true).unwrap();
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
