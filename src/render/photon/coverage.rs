//! How much of each kernel ring of a photon near an edge lies on its own surface, measured
//! with probe rays.
//!
//! A disc that reaches past the edge of its surface (an extraction dot, a decal, the top of a
//! small object, the floor by a wall) holds light only on the surface's part, so its estimate
//! divides the light landing there by that part's area ([`GatherPhoton::ring_area`]). Probe
//! rays cast onto the disc from the photon's side, at fixed points of equal area (a sunflower
//! pattern, turned at random per photon and phase), find that part: a probe counts where it
//! meets the photon's material, facing the photon's way, within the kernel's slab.
//!
//! Filling the part past the edge with the light that crosses the photon's plane there, as
//! the light pass did before, assumes the light is the same on both sides of the edge; at an
//! edge-lit plate's first dots it rises 13-fold within the disc, and between dots the plate's
//! light differs from the dots' own by up to 15%, so the filled discs read high (the Light
//! Guide at 128 x 96: +4.4% over the first dots, +1.2% over the plate's middle).

use super::camera_pass::SurfacePhotons;
use super::photon_map::{GatherPhoton, KERNEL_FLATNESS, RINGS, RING_COUNT};
use crate::render::rng::Rng;
use crate::render::scene::Scene;
use crate::render::tracer::{Hit, Ray};
use crate::render::RenderError;
use glam::Vec3;
use rayon::prelude::*;

/// Probe rays per photon: every ring holds `PROBES * RINGS[k]^2` of them (2, 8 and 32).
pub(crate) const PROBES: usize = 32;
/// A probe that first meets another surface inside the slab (a glass face over a dot, a
/// coating) looks again past it, this many times in all.
const TRIES: usize = 2;
/// Photons per batch of probe rays.
const BATCH: usize = 256;
/// The first random stream of the probes in a phase.
const PROBE_STREAMS: u64 = 1 << 62;
/// The golden angle: successive sunflower points turn by it.
const GOLDEN_ANGLE: f32 = 2.399_963_2;

/// Sets `cover` of the photons `ids` (indices into `compact` and `photons`) to the share of
/// each ring that lies on the photon's surface, and drops their walls, which the probes see.
pub(crate) fn measure(
    scene: &Scene,
    photons: &SurfacePhotons,
    compact: &mut [GatherPhoton],
    ids: &[u32],
    seed: u64,
    phase: u64,
) -> Result<(), RenderError> {
    let covers: Vec<Vec<[f32; RING_COUNT]>> = ids
        .par_chunks(BATCH)
        .map(|batch| probe_batch(scene, photons, compact, batch, (seed, phase)))
        .collect::<Result<_, _>>()?;
    for (&id, cover) in ids.iter().zip(covers.into_iter().flatten()) {
        let c = &mut compact[id as usize];
        c.cover = cover;
        c.walls = [f32::INFINITY; 2];
    }
    Ok(())
}

/// The ring of the `i`-th of [`PROBES`] sunflower points, and its offset in radii.
fn probe_point(i: usize, turn: f32) -> (usize, f32, f32) {
    let rho = ((i as f32 + 0.5) / PROBES as f32).sqrt();
    let angle = turn + i as f32 * GOLDEN_ANGLE;
    let ring = RINGS
        .iter()
        .position(|&f| rho <= f)
        .unwrap_or(RING_COUNT - 1);
    (ring, rho * angle.cos(), rho * angle.sin())
}

fn probe_batch(
    scene: &Scene,
    photons: &SurfacePhotons,
    compact: &[GatherPhoton],
    batch: &[u32],
    (seed, phase): (u64, u64),
) -> Result<Vec<[f32; RING_COUNT]>, RenderError> {
    let mut rays = Vec::with_capacity(batch.len() * PROBES);
    let mut rings = Vec::with_capacity(batch.len() * PROBES);
    for &id in batch {
        let c = &compact[id as usize];
        let (r, side) = (c.r2.sqrt(), lit_side(c, photons, id));
        let h = KERNEL_FLATNESS * r;
        let (u, v) = side.any_orthonormal_pair();
        // Streams far past the camera samples' and light paths' ones.
        let stream = PROBE_STREAMS + id as u64;
        let turn = Rng::for_item(seed, phase, stream).next_f32() * std::f32::consts::TAU;
        for i in 0..PROBES {
            let (ring, x, y) = probe_point(i, turn);
            let origin = c.center + side * h + (u * x + v * y) * r;
            rays.push(Ray {
                origin: origin.to_array(),
                tmin: 0.0,
                dir: (-side).to_array(),
                tmax: 2.0 * h,
            });
            rings.push(ring);
        }
    }
    let mut hits = vec![Hit::MISS; rays.len()];
    let mut on = vec![false; rays.len()];
    for _ in 0..TRIES {
        scene
            .tracer
            .intersect(&rays, &mut hits)
            .map_err(RenderError::Trace)?;
        for (i, (ray, hit)) in rays.iter_mut().zip(&hits).enumerate() {
            if ray.tmin > ray.tmax {
                continue;
            }
            let id = batch[i / PROBES] as usize;
            let n = compact[id].n;
            if !hit.is_hit() {
                ray.tmin = f32::INFINITY;
            } else if hit.material == photons.photons[id].material
                && Vec3::from(hit.geometric_normal).dot(n).abs() > 0.5
            {
                on[i] = true;
                ray.tmin = f32::INFINITY;
            } else {
                // Past the other surface, by a hair of the slab.
                ray.tmin = hit.t + 1e-4 * ray.tmax;
            }
        }
    }
    Ok((0..batch.len())
        .map(|j| {
            let (mut inside, mut all) = ([0u32; RING_COUNT], [0u32; RING_COUNT]);
            for k in 0..PROBES {
                for ring in rings[j * PROBES + k]..RING_COUNT {
                    all[ring] += 1;
                    inside[ring] += on[j * PROBES + k] as u32;
                }
            }
            // A ring none of whose probes met the surface still holds the photon's own point:
            // half a probe's share, so that a few hits there do not divide by zero.
            std::array::from_fn(|k| (inside[k] as f32).max(0.5) / all[k].max(1) as f32)
        })
        .collect())
}

/// The normal turned to the side the photon gathers from (the camera's side).
fn lit_side(c: &GatherPhoton, photons: &SurfacePhotons, id: u32) -> Vec3 {
    if photons.photons[id as usize].wo.z >= 0.0 {
        c.n
    } else {
        -c.n
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_scenes::{
        feature_under_a_ceiling, square_photons, squares_under_a_point_light,
    };
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn the_probes_fill_each_ring_evenly() {
        let mut per_ring = [0; RING_COUNT];
        for i in 0..PROBES {
            let (ring, x, y) = probe_point(i, 0.3);
            assert!((x * x + y * y).sqrt() <= RINGS[ring] + 1e-6);
            per_ring[ring] += 1;
        }
        // Rings hold PROBES * RINGS[k]^2 points in all: 2, 8 and 32.
        assert_eq!(per_ring, [2, 6, 24]);
    }

    #[test]
    fn probes_measure_the_share_of_each_ring_on_the_surface() {
        // Photons of radius 0.25 on the 1 x 1 square at z = 1: at its centre, on the middle
        // of an edge, and at a corner, where the square holds all, half and a quarter of
        // each ring.
        let scene = feature_under_a_ceiling();
        let surface = square_photons(Vec3::new(0.5, 0.5, 1.0));
        let mut compact: Vec<GatherPhoton> = (0..3)
            .map(|i| {
                let c = Vec3::from(surface.centers[i]);
                GatherPhoton::new(&surface.photons[i], c, surface.radii[i])
            })
            .collect();
        measure(&scene, &surface, &mut compact, &[0, 1, 2], 1, 1).unwrap();
        assert_eq!(compact[0].cover, [1.0; 3], "inside");
        for (id, want) in [(1, 0.5), (2, 0.25)] {
            let cover = compact[id].cover;
            assert!((cover[2] - want).abs() < 0.1, "photon {id}: {cover:?}");
            assert!((cover[1] - want).abs() < 0.2, "photon {id}: {cover:?}");
            let area = compact[id].ring_area(2) / (PI * 0.25 * 0.25);
            assert!((area - cover[2]).abs() < 1e-6);
        }
    }

    #[test]
    fn probes_look_past_another_surface_over_the_photons_own() {
        // A glass-like sheet of another material 0.03 above a square, within the slab of a
        // photon of radius 0.25 (0.0625): the probes meet the sheet first and the square
        // behind it, so the whole disc counts.
        let scene =
            squares_under_a_point_light(&[(2.0, 1.0, true, 0), (2.0, 1.03, true, 1)], 2.0, 3.0, 1);
        let surface = square_photons(Vec3::new(0.5, 0.5, 1.0));
        let mut compact = vec![GatherPhoton::new(
            &surface.photons[0],
            Vec3::new(0.0, 0.0, 1.0),
            0.25,
        )];
        measure(&scene, &surface, &mut compact, &[0], 1, 1).unwrap();
        assert_eq!(compact[0].cover, [1.0; 3]);
    }
}
