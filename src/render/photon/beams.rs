//! Volume photons and the light path segments (beams) that gather from them, by the
//! point-beam estimate of Jarosz et al. (2011), with the surface photons' adaptive kernel: a
//! volume photon's estimate uses the smallest of its nested balls ([`RINGS`]) that the other
//! half of the phase's beams met at least `adaptive_hits` times.

use super::camera_pass::VolumePhoton;
use super::photon_map::RINGS;
use super::ring_sums::{ring_at, PhotonGain, RingSums};
use crate::geom::{morton_code, Aabb, Segment, SegmentHit, MORTON_CELLS};
use crate::render::medium::Media;
use crate::render::RenderError;
use crate::store::{build_store, PhotonStore, Queries, StoreParams};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

/// A light path segment in a medium that gathers from the volume photons it passes.
pub(crate) struct Beam {
    pub origin: Vec3,
    pub dir: Vec3,
    pub t_end: f32,
    pub medium: u32,
    pub flux: Vec3,
    /// The half of the phase's light paths it comes from.
    pub half: u32,
}

/// The phase's volume photons, their centres and radii (as the store and a capture take them),
/// and their store (absent when there are none).
pub(crate) struct Volume {
    pub photons: Vec<VolumePhoton>,
    pub centers: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
    pub store: Option<Box<dyn PhotonStore>>,
    /// A sphere holding every volume photon's ball: beams end where they leave it.
    center: Vec3,
    reach: f32,
}

impl Volume {
    pub fn new(photons: Vec<VolumePhoton>, params: &StoreParams) -> Result<Volume, RenderError> {
        if photons.is_empty() {
            return Ok(Volume {
                photons,
                centers: Vec::new(),
                radii: Vec::new(),
                store: None,
                center: Vec3::ZERO,
                reach: 0.0,
            });
        }
        let Aabb { min: lo, max: hi } = Aabb::of_points(photons.iter().map(|p| p.position));
        let photons = in_space_order(photons, lo, hi);
        let centers: Vec<[f32; 3]> = photons.iter().map(|p| p.position.to_array()).collect();
        let radii: Vec<f32> = photons.iter().map(|p| p.radius).collect();
        let r_max = radii.iter().fold(0.0f32, |a, &r| a.max(r));
        // Volume photons are asked by beams only.
        let params = params.for_queries(Queries::Segments);
        Ok(Volume {
            store: Some(build_store(&centers, &radii, &params).map_err(RenderError::Store)?),
            photons,
            centers,
            radii,
            center: (lo + hi) * 0.5,
            reach: (hi - lo).length() * 0.5 + r_max,
        })
    }

    /// How far a beam from `o` can go and still meet a volume photon.
    pub fn beam_end(&self, o: Vec3, t_end: f32) -> f32 {
        t_end.min((o - self.center).length() + self.reach)
    }

    /// The point-beam estimate of `beams` at the volume photons they pass, before the kernel:
    /// a photon whose closest approach to the beam lies on it within its radius gets
    /// `T(t_c) p(wo, -d) flux` times its own weight, in the innermost ring holding the
    /// approach; [`Volume::finish`] divides by the chosen ring's cross-section. Returns the
    /// seconds spent searching the store; the hits go to `hits`.
    pub fn gather(
        &self,
        beams: &[Beam],
        media: &Media,
        scratch: &mut BeamScratch,
        hits: &mut Vec<PhotonGain>,
    ) -> std::time::Duration {
        let Some(store) = &self.store else {
            return std::time::Duration::ZERO;
        };
        let t0 = std::time::Instant::now();
        let (found, ends) = (&mut scratch.found, &mut scratch.ends);
        found.clear();
        ends.clear();
        for b in beams {
            store.query_segment(&Segment::new(b.origin, b.dir, 0.0, b.t_end), found);
            ends.push(found.len());
        }
        let searched = t0.elapsed();
        // The hits in photon order, each with its beam: the photons' records are then read
        // front to back instead of one cache miss each.
        let pairs = &mut scratch.pairs;
        pairs.clear();
        let mut start = 0;
        for (i, &end) in ends.iter().enumerate() {
            pairs.extend(
                found[start..end]
                    .iter()
                    .map(|h| (h.id as u64) << 32 | i as u64),
            );
            start = end;
        }
        pairs.sort_unstable();
        for &pair in pairs.iter() {
            let (id, b) = ((pair >> 32) as u32, &beams[(pair & 0xffff_ffff) as usize]);
            let vp = &self.photons[id as usize];
            if vp.medium != b.medium {
                continue;
            }
            let to = vp.position - b.origin;
            let t_c = to.dot(b.dir);
            if !(0.0..=b.t_end).contains(&t_c) {
                continue;
            }
            let d2 = (to - b.dir * t_c).length_squared();
            let Some(ring) = ring_at(d2, vp.radius * vp.radius) else {
                continue;
            };
            let med = &media.media[b.medium as usize];
            let f = med.phase(vp.wo, -b.dir);
            hits.push(PhotonGain {
                id,
                slot: PhotonGain::slot(b.half, ring),
                gain: vp.throughput * f * b.flux * med.transmittance(t_c),
            });
        }
        searched
    }

    /// Adds every volume photon's estimate from the phase's beam hits (`sums`) to its pixel.
    pub fn finish(&self, sums: &RingSums, wanted: u32, gathered: &mut [Vec3]) {
        let photons = &self.photons;
        sums.finish(
            wanted,
            |id| photons[id].pixel,
            |id, ring| {
                let r = RINGS[ring] * photons[id].radius;
                PI * r * r
            },
            gathered,
        );
    }
}

/// `photons` in Morton order of their positions within `[lo, hi]` (ties in their order before):
/// a beam's photons, and their sums, then lie close together in memory, not a pixel's width
/// apart as the camera pass leaves them.
fn in_space_order(photons: Vec<VolumePhoton>, lo: Vec3, hi: Vec3) -> Vec<VolumePhoton> {
    let scale = Vec3::splat(MORTON_CELLS) / (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE));
    let mut keys: Vec<u64> = photons
        .par_iter()
        .enumerate()
        .map(|(i, p)| (morton_code(p.position, lo, scale) as u64) << 32 | i as u64)
        .collect();
    keys.par_sort_unstable();
    keys.par_iter()
        .map(|k| photons[(k & 0xffff_ffff) as usize])
        .collect()
}

/// Reused buffers of [`Volume::gather`].
#[derive(Default)]
pub(crate) struct BeamScratch {
    found: Vec<SegmentHit>,
    ends: Vec<usize>,
    /// Every hit as its photon (high half) and its beam (low half).
    pairs: Vec<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::medium::Medium;

    fn photon(x: f32, y: f32, medium: u32) -> VolumePhoton {
        VolumePhoton {
            position: Vec3::new(x, y, 0.0),
            wo: Vec3::X,
            medium,
            pixel: 7,
            throughput: Vec3::ONE,
            radius: 0.5,
        }
    }

    fn clear_media() -> Media {
        Media {
            media: vec![
                Medium {
                    sigma_a: Vec3::ZERO,
                    sigma_s: Vec3::splat(0.1),
                    g: 0.0,
                };
                2
            ],
            ambient: Some(0),
            interior: Vec::new(),
        }
    }

    fn beam(origin: Vec3, t_end: f32, half: u32) -> Beam {
        Beam {
            origin,
            dir: Vec3::X,
            t_end,
            medium: 0,
            flux: Vec3::ONE,
            half,
        }
    }

    /// Volume photons are asked by beams only: their hash tree has no tables.
    #[test]
    fn the_volume_store_is_built_for_segments() {
        let photons = (0..400).map(|i| photon(i as f32 * 0.3, 0.0, 0)).collect();
        let volume = Volume::new(photons, &StoreParams::default()).unwrap();
        let built = |queries| {
            let params = StoreParams::default().for_queries(queries);
            build_store(&volume.centers, &volume.radii, &params)
                .unwrap()
                .stats()
        };
        let stats = volume.store.as_ref().unwrap().stats();
        assert_eq!(stats, built(Queries::Segments));
        assert_eq!(stats.tables_per_level, [0; 4]);
        assert!(stats.bytes < built(Queries::PointsAndSegments).bytes);
    }

    #[test]
    fn a_beam_gathers_the_photons_it_passes_within_their_radius() {
        let media = clear_media();
        // On the beam, beside it within the radius, beside it too far, behind its end, and on
        // it but in another medium.
        let photons = vec![
            photon(1.0, 0.0, 0),
            photon(2.0, 0.4, 0),
            photon(3.0, 0.6, 0),
            photon(9.0, 0.0, 0),
            photon(4.0, 0.0, 1),
        ];
        let volume = Volume::new(photons, &StoreParams::default()).unwrap();
        let b = beam(Vec3::ZERO, volume.beam_end(Vec3::ZERO, 5.0), 0);
        let mut hits = Vec::new();
        volume.gather(&[b], &media, &mut BeamScratch::default(), &mut hits);
        let mut got: Vec<(f32, u32)> = hits
            .iter()
            .map(|h| (volume.photons[h.id as usize].position.x, h.slot))
            .collect();
        got.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The first passes through the centre (the innermost ball), the second at 0.4 of
        // radius 0.5 (the outermost).
        assert_eq!(got, vec![(1.0, 0), (2.0, 2)]);
        // With the full radius always (wanted 0): isotropic phase, transmittance to the
        // closest approach (t = 1 and t = 2), over the cross-section.
        let mut sums = RingSums::new(volume.photons.len());
        sums.add(&hits);
        let mut gathered = vec![Vec3::ZERO; 8];
        volume.finish(&sums, 0, &mut gathered);
        let kernel = 1.0 / (4.0 * PI) / (PI * 0.25);
        let want = kernel * ((-0.1f32).exp() + (-0.2f32).exp());
        assert!(
            (gathered[7].x - want).abs() < 1e-6,
            "{} vs {want}",
            gathered[7].x
        );
    }

    #[test]
    fn a_thin_bundle_of_beams_keeps_its_density_with_the_adaptive_kernel() {
        // 2000 beams along x through a disc of radius 0.2 around a photon of radius 1 (a
        // focused beam in fog): the full ball spreads them over 25 times their cross-section,
        // the adaptive estimate over the innermost ball's (radius 0.25), which holds them all.
        let media = clear_media();
        let mut p = photon(0.0, 0.0, 0);
        p.radius = 1.0;
        let volume = Volume::new(vec![p], &StoreParams::default()).unwrap();
        let mut rng = crate::render::rng::Rng::for_item(3, 1, 0);
        let beams: Vec<Beam> = (0..2000)
            .map(|k| {
                let [u, v] = rng.next_2d();
                let (r, phi) = (0.2 * u.sqrt(), 2.0 * PI * v);
                let o = Vec3::new(-5.0, r * phi.cos(), r * phi.sin());
                beam(o, 10.0, k % 2)
            })
            .collect();
        let mut hits = Vec::new();
        volume.gather(&beams, &media, &mut BeamScratch::default(), &mut hits);
        assert_eq!(hits.len(), 2000);
        let estimate = |wanted| {
            let mut sums = RingSums::new(1);
            sums.add(&hits);
            let mut g = vec![Vec3::ZERO; 8];
            volume.finish(&sums, wanted, &mut g);
            g[7].x
        };
        // Per beam: isotropic phase and the transmittance to x = 0, five units along.
        let per_beam = (-0.5f32).exp() / (4.0 * PI);
        let density = 2000.0 * per_beam / (PI * 0.2 * 0.2);
        let (full, adaptive) = (estimate(0), estimate(4));
        let want_full = density * 0.04;
        let want_adaptive = density * 0.04 / 0.0625;
        assert!(
            (full - want_full).abs() < 1e-3 * want_full,
            "{full} vs {want_full}"
        );
        assert!(
            (adaptive - want_adaptive).abs() < 1e-3 * want_adaptive,
            "{adaptive} vs {want_adaptive}"
        );
    }

    #[test]
    fn volume_photons_are_kept_whole_in_space_order() {
        // A line of photons given backwards comes out forwards, every photon once.
        let photons: Vec<VolumePhoton> = (0..100).rev().map(|i| photon(i as f32, 0.0, 0)).collect();
        let sorted = in_space_order(photons, Vec3::ZERO, Vec3::new(99.0, 0.0, 0.0));
        let xs: Vec<f32> = sorted.iter().map(|p| p.position.x).collect();
        assert_eq!(xs, (0..100).map(|i| i as f32).collect::<Vec<_>>());
    }
}
