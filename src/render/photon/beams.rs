//! Volume photons and the light path segments (beams) that gather from them, by the
//! point-beam estimate of Jarosz et al. (2011).

use super::camera_pass::VolumePhoton;
use crate::geom::{Segment, SegmentHit};
use crate::render::film::PixelGain;
use crate::render::medium::Media;
use crate::render::RenderError;
use crate::store::{build_store, PhotonStore, StoreParams};
use glam::Vec3;
use std::f32::consts::PI;

/// A light path segment in a medium that gathers from the volume photons it passes.
pub(crate) struct Beam {
    pub origin: Vec3,
    pub dir: Vec3,
    pub t_end: f32,
    pub medium: u32,
    pub flux: Vec3,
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
        let centers: Vec<[f32; 3]> = photons.iter().map(|p| p.position.to_array()).collect();
        let radii: Vec<f32> = photons.iter().map(|p| p.radius).collect();
        let (lo, hi) = photons.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), p| (lo.min(p.position), hi.max(p.position)),
        );
        let r_max = radii.iter().fold(0.0f32, |a, &r| a.max(r));
        Ok(Volume {
            store: Some(build_store(&centers, &radii, params).map_err(RenderError::Store)?),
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

    /// The point-beam estimate of `beams` at the volume photons they pass: a photon whose
    /// closest approach to the beam lies on it within its radius gets
    /// `T(t_c) p(wo, -d) flux / (pi r^2)`, times its own weight. Returns the seconds spent
    /// searching the store; the gains go to `out`.
    pub fn gather(
        &self,
        beams: &[Beam],
        media: &Media,
        scratch: &mut BeamScratch,
        out: &mut Vec<PixelGain>,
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
        let mut start = 0;
        for (b, &end) in beams.iter().zip(ends.iter()) {
            let med = &media.media[b.medium as usize];
            for h in &found[start..end] {
                let vp = &self.photons[h.id as usize];
                if vp.medium != b.medium {
                    continue;
                }
                let to = vp.position - b.origin;
                let t_c = to.dot(b.dir);
                if !(0.0..=b.t_end).contains(&t_c)
                    || (to - b.dir * t_c).length_squared() > vp.radius * vp.radius
                {
                    continue;
                }
                let kernel = 1.0 / (PI * vp.radius * vp.radius);
                let f = med.phase(vp.wo, -b.dir);
                out.push((
                    vp.pixel,
                    vp.throughput * f * b.flux * med.transmittance(t_c) * kernel,
                ));
            }
            start = end;
        }
        searched
    }
}

/// Reused buffers of [`Volume::gather`].
#[derive(Default)]
pub(crate) struct BeamScratch {
    found: Vec<SegmentHit>,
    ends: Vec<usize>,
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

    #[test]
    fn a_beam_gathers_the_photons_it_passes_within_their_radius() {
        let media = Media {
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
        };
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
        let beam = Beam {
            origin: Vec3::ZERO,
            dir: Vec3::X,
            t_end: volume.beam_end(Vec3::ZERO, 5.0),
            medium: 0,
            flux: Vec3::ONE,
        };
        let mut out = Vec::new();
        volume.gather(&[beam], &media, &mut BeamScratch::default(), &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
        // Isotropic phase, transmittance to the closest approach (t = 1 and t = 2), kernel.
        let kernel = 1.0 / (4.0 * PI) / (PI * 0.25);
        let mut got: Vec<f32> = out.iter().map(|g| g.1.x).collect();
        got.sort_by(f32::total_cmp);
        let want = [kernel * (-0.2f32).exp(), kernel * (-0.1f32).exp()];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{g} vs {w}");
        }
    }
}
