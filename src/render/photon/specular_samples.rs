//! Extra camera samples for what pixels see through specular surfaces.
//!
//! Emission seen through a specular chain (a lamp's glint in a glass ball, a light behind a
//! window) is found by pixel sampling alone: no photon and no shadow ray reaches it. Where such
//! a glint covers a small part of a pixel, a few samples per phase hit it and the pixel stays
//! noisy long after the photons have converged. Each phase therefore traces extra camera
//! samples in the pixels whose camera rays meet a specular surface first, which add only the
//! emission they see within [`EXTRA_DEPTH`] bounces past that surface, following both
//! reflection and refraction at a glass first hit; they leave no photons, add no direct light
//! and cost no light paths.
//!
//! How many a pixel gets is fixed for the whole render and chosen from geometry alone, never
//! from the radiance seen: [`PROBES_PER_PIXEL`] probe rays per pixel, on their own streams,
//! measure the share of each pixel whose first hit is specular, and the extra samples follow
//! that share within a budget of [`RenderParams::specular_samples`] times the phase's camera
//! samples, at most [`MOST_PER_CAMERA_SAMPLE`] per camera sample of a pixel. Since the counts
//! do not depend on any sample's value, every phase's estimate stays unbiased, and since they
//! depend on the seed and the scene alone, phases rendered by several renderers in any order
//! still sum to the same image.
//!
//! A pixel's emission seen at depths 1 to [`EXTRA_DEPTH`] of its camera paths is then the mean
//! over all of its samples of the phase, its camera samples and its extra ones; the rest (what
//! its camera rays meet first, direct light, deeper emission) stays the mean over its camera
//! samples, and its photons are only the camera samples'.

use crate::render::film::{pixel_offset_with, primary_ray_at};
use crate::render::params::RenderParams;
use crate::render::rng::Rng;
use crate::render::scene::Scene;
use crate::render::shading::material_at;
use crate::render::tracer::Hit;
use crate::render::workers::in_chunks;
use crate::render::RenderError;

/// Probe rays per pixel that measure its share seen through specular surfaces.
pub(crate) const PROBES_PER_PIXEL: usize = 8;

/// The most bounces an extra sample follows: emission seen through longer specular chains
/// is its pixel's camera samples' alone. A glint in a glass ball takes two or three (in,
/// out, and inside reflections); an extra sample that enters a light guide would otherwise
/// follow its total internal reflections for twenty bounces and more.
pub(crate) const EXTRA_DEPTH: u32 = 4;

/// The most extra samples a pixel gets per camera sample of its own.
pub(crate) const MOST_PER_CAMERA_SAMPLE: f32 = 16.0;

/// Streams of phase 0 after the film's per-pixel ones: the probes' pixel offsets, and the
/// per-pixel numbers that round the extra counts.
const SHARE_PROBE_STREAMS: u64 = 1 << 60;
const ROUNDING_STREAMS: u64 = 3 << 59;
/// The extra samples' own pixel offsets (phase 0) and paths (their phase).
pub(crate) const EXTRA_STREAMS: u64 = 1 << 61;

/// The extra samples of every phase: how many each pixel gets. A phase's extra samples are
/// numbered pixel by pixel.
#[derive(Clone, Debug, Default)]
pub(crate) struct SpecularSamples {
    /// Extra samples per phase, per pixel (at most [`MOST_PER_CAMERA_SAMPLE`] times the camera
    /// samples).
    per_pixel: Vec<u32>,
    /// Where each pixel's extra samples start among the phase's, and at the end their total.
    first: Vec<u64>,
    /// The camera samples per pixel of a phase.
    camera_samples: u32,
    /// The most bounces an extra sample follows ([`EXTRA_DEPTH`]).
    depth: u32,
}

impl SpecularSamples {
    /// No extra samples.
    pub(crate) fn none(pixels: usize, camera_samples: u32) -> SpecularSamples {
        SpecularSamples {
            per_pixel: vec![0; pixels],
            first: vec![0; pixels + 1],
            camera_samples,
            depth: EXTRA_DEPTH,
        }
    }

    /// The extra samples of `scene` with `params` (see the module's text).
    pub(crate) fn measure(
        scene: &Scene,
        params: &RenderParams,
    ) -> Result<SpecularSamples, RenderError> {
        let pixels = scene.pixels();
        let camera_samples = params.camera_samples_per_pixel();
        if params.specular_samples <= 0.0 {
            return Ok(SpecularSamples::none(pixels, camera_samples));
        }
        let shares = specular_shares(scene, params.seed)?;
        Ok(SpecularSamples::allocate(
            &shares,
            camera_samples,
            params.specular_samples,
            params.seed,
        ))
    }

    /// Extra samples for pixels whose shares seen through specular surfaces are `shares`: in
    /// proportion to them, `budget` times the camera samples in all, at most
    /// [`MOST_PER_CAMERA_SAMPLE`] per camera sample; counts rounded up or down at random per
    /// pixel (from `seed`) so that they keep the proportion on average.
    pub(crate) fn allocate(
        shares: &[f32],
        camera_samples: u32,
        budget: f32,
        seed: u64,
    ) -> SpecularSamples {
        let total: f64 = shares.iter().map(|&s| s as f64).sum();
        let mut out = SpecularSamples::none(shares.len(), camera_samples);
        if total <= 0.0 {
            return out;
        }
        let per_share = (budget as f64 * shares.len() as f64 / total)
            .min(MOST_PER_CAMERA_SAMPLE as f64)
            * camera_samples as f64;
        let mut first = 0u64;
        for (pixel, &share) in shares.iter().enumerate() {
            let u = Rng::for_item(seed, 0, ROUNDING_STREAMS + pixel as u64).next_f32() as f64;
            let n = (share as f64 * per_share + u).floor() as u32;
            out.first[pixel] = first;
            out.per_pixel[pixel] = n;
            first += n as u64;
        }
        out.first[shares.len()] = first;
        out
    }

    /// The most bounces an extra sample follows: emission seen at a deeper vertex of a camera
    /// path is its pixel's camera samples' alone to estimate.
    pub(crate) fn depth(&self) -> u32 {
        self.depth
    }

    /// Extra samples per phase in all.
    pub(crate) fn total(&self) -> usize {
        self.first.last().copied().unwrap_or(0) as usize
    }

    /// Extra samples per phase of `pixel`.
    pub(crate) fn of_pixel(&self, pixel: u32) -> u32 {
        self.per_pixel[pixel as usize]
    }

    /// The pixel of a phase's extra sample `item`, and the sample's place among the pixel's.
    pub(crate) fn sample(&self, item: usize) -> (u32, u32) {
        let item = item as u64;
        // The last pixel whose samples start at or before `item`, among those that have some.
        let pixel = self.first.partition_point(|&f| f <= item) - 1;
        (pixel as u32, (item - self.first[pixel]) as u32)
    }

    /// The share of what a camera sample of `pixel` sees through a specular surface: its
    /// camera samples' part among all of the pixel's samples of a phase.
    pub(crate) fn camera_share(&self, pixel: u32) -> f32 {
        let c = self.camera_samples.max(1) as f32;
        c / (c + self.of_pixel(pixel) as f32)
    }

    /// The number of samples, camera and extra, among which `pixel`'s view through specular
    /// surfaces is averaged.
    pub(crate) fn samples_through_specular(&self, pixel: u32) -> f32 {
        self.camera_samples.max(1) as f32 + self.of_pixel(pixel) as f32
    }
}

/// Where in its pixel the `sample`-th extra sample of `pixel` (over all phases) lies: the same
/// well-spread sequence as the camera samples', with its own shift.
pub(crate) fn extra_offset(seed: u64, pixel: u32, sample: u64) -> [f32; 2] {
    pixel_offset_with(
        Rng::for_item(seed, 0, EXTRA_STREAMS + pixel as u64).next_2d(),
        sample,
    )
}

/// Per pixel, the share of [`PROBES_PER_PIXEL`] probe rays whose first hit is specular.
fn specular_shares(scene: &Scene, seed: u64) -> Result<Vec<f32>, RenderError> {
    let probes = scene.pixels() * PROBES_PER_PIXEL;
    let chunks = in_chunks(probes, |items| -> Result<Vec<(u32, bool)>, RenderError> {
        let mut rays = Vec::with_capacity(items.len());
        let mut pixels = Vec::with_capacity(items.len());
        for &item in items {
            let pixel = (item / PROBES_PER_PIXEL) as u32;
            let shift = Rng::for_item(seed, 0, SHARE_PROBE_STREAMS + pixel as u64).next_2d();
            let at = pixel_offset_with(shift, (item % PROBES_PER_PIXEL) as u64);
            rays.push(primary_ray_at(&scene.camera, pixel, at));
            pixels.push(pixel);
        }
        let mut hits = vec![Hit::MISS; rays.len()];
        scene
            .tracer
            .intersect(&rays, &mut hits)
            .map_err(RenderError::Trace)?;
        Ok(pixels
            .into_iter()
            .zip(&hits)
            .map(|(p, h)| (p, h.is_hit() && material_at(scene, h).bsdf.is_specular()))
            .collect())
    })?;
    let mut shares = vec![0.0f32; scene.pixels()];
    for (pixel, specular) in chunks.into_iter().flatten() {
        if specular {
            shares[pixel as usize] += 1.0 / PROBES_PER_PIXEL as f32;
        }
    }
    Ok(shares)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::bsdf::Bsdf;
    use crate::render::camera::Camera;
    use crate::render::emitters::{Emitter, EmitterSet};
    use crate::render::medium::Media;
    use crate::render::photon::camera_pass::camera_pass;
    use crate::render::scene::Material;
    use crate::render::stats::StageTimes;
    use crate::render::tracer::TriangleTracer;
    use glam::Vec3;

    /// Adds the rectangle `[x0, x1] x [y0, y1]` at height `z` of `material`, facing +z.
    fn rect(t: &mut TriangleTracer, [x0, x1, y0, y1]: [f32; 4], z: f32, material: u32) {
        t.add_quad(
            Vec3::new(x0, y0, z),
            Vec3::new(x1, y0, z),
            Vec3::new(x1, y1, z),
            Vec3::new(x0, y1, z),
            material,
        );
    }

    /// A camera at the origin looking along +z (4 x 3 pixels) at a `surface` (a mirror or a
    /// glass pane) at z = 2 that fills the right half of the image (x < 0) exactly; behind the
    /// camera, facing it, a lamp of radiance `lamp` at z = -1 over `[x0, x1] x [y0, y1]`, and
    /// a grey wall at z = -1.01 lit by a point light.
    fn reflecting_scene(surface: Bsdf, lamp: f32, lamp_rect: [f32; 4]) -> Scene {
        let mut t = TriangleTracer::default();
        rect(&mut t, [-9.0, 0.0, -9.0, 9.0], 2.0, 0);
        // The reflection of (x, y, -1) lies at (x / 2.5, y / 2.5, 2) on the mirror.
        rect(&mut t, lamp_rect, -1.0, 1);
        rect(&mut t, [-9.0, 9.0, -9.0, 9.0], -1.01, 2);
        let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 4, 3).unwrap();
        let light = Emitter::Point {
            position: Vec3::new(0.0, 0.0, 1.0),
            intensity: Vec3::ONE,
        };
        let materials = vec![
            Material {
                bsdf: surface,
                emission: Vec3::ZERO,
            },
            Material {
                bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
                emission: Vec3::splat(lamp),
            },
            Material {
                bsdf: Bsdf::Diffuse {
                    albedo: Vec3::splat(0.5),
                },
                emission: Vec3::ZERO,
            },
        ];
        let emitters = EmitterSet::new(vec![light]).unwrap();
        Scene::new(camera, materials, emitters, Media::default(), t).unwrap()
    }

    fn mirror_scene() -> Scene {
        let mirror = Bsdf::Mirror {
            reflectance: Vec3::ONE,
        };
        reflecting_scene(mirror, 100.0, SMALL_LAMP)
    }

    fn glass_scene() -> Scene {
        let glass = Bsdf::Dielectric {
            ior: 1.5,
            transmittance: Vec3::ONE,
        };
        reflecting_scene(glass, 2500.0, SMALL_LAMP)
    }

    /// A lamp whose reflection covers about 3% of pixel (2, 1).
    const SMALL_LAMP: [f32; 4] = [-1.1, -0.9, 0.1, 0.3];

    #[test]
    fn extra_samples_weigh_as_much_as_camera_samples() {
        // Every ray that meets the half-silvered mirror sees the lamp: each pixel on it is
        // exactly the lamp's radiance times the reflectance, whatever the samples' weights
        // would have to share.
        let mirror = Bsdf::Mirror {
            reflectance: Vec3::splat(0.5),
        };
        let scene = reflecting_scene(mirror, 10.0, [-9.0, 0.5, -9.0, 9.0]);
        for budget in [0.0, 0.5, 4.0] {
            let p = params(budget);
            let s = SpecularSamples::measure(&scene, &p).unwrap();
            let pass = camera_pass(&scene, &p, &s, 2, &mut StageTimes::default()).unwrap();
            for (pixel, d) in pass.direct.iter().enumerate() {
                let want = if pixel % 4 >= 2 { 5.0 } else { 0.0 };
                assert!(
                    (d.x - want).abs() <= 1e-5 * want,
                    "budget {budget}, pixel {pixel} ({} extras): {d}, want {want}",
                    s.of_pixel(pixel as u32)
                );
            }
        }
    }

    /// The mirror of [`mirror_scene`] facing a second mirror at z = -0.5 behind the camera,
    /// beside a small lamp whose image the camera sees after three bounces (at depth 3:
    /// mirror, mirror, mirror, lamp) in pixel (2, 1), and at no other depth there.
    fn corridor_scene() -> Scene {
        let mut t = TriangleTracer::default();
        rect(&mut t, [-9.0, 0.0, -9.0, 9.0], 2.0, 0);
        // A ray along (dx, dy, 1) meets z = -0.5 at 4.5 (dx, dy) after one bounce and at
        // 9.5 (dx, dy) after three; this mirror ends where the third bounce would send the
        // lamp's pixel's rays to the lamp once more.
        rect(&mut t, [-1.1, 1.0, -20.0, 20.0], -0.5, 0);
        rect(&mut t, [-1.9, -1.7, 0.5, 0.9], -0.49, 1);
        let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 4, 3).unwrap();
        let mirror = Material {
            bsdf: Bsdf::Mirror {
                reflectance: Vec3::ONE,
            },
            emission: Vec3::ZERO,
        };
        let lamp = Material {
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission: Vec3::splat(100.0),
        };
        let light = Emitter::Point {
            position: Vec3::new(0.0, 0.0, 1.0),
            intensity: Vec3::ONE,
        };
        let emitters = EmitterSet::new(vec![light]).unwrap();
        Scene::new(camera, vec![mirror, lamp], emitters, Media::default(), t).unwrap()
    }

    fn params(specular_samples: f32) -> RenderParams {
        RenderParams {
            specular_samples,
            ..RenderParams::default()
        }
    }

    #[test]
    fn extra_samples_go_where_the_camera_meets_a_specular_surface() {
        let scene = mirror_scene();
        let s = SpecularSamples::measure(&scene, &params(0.5)).unwrap();
        // 12 pixels x 2 camera samples, half of that in extras, over the 6 pixels on the mirror.
        assert_eq!(s.total(), 12);
        for pixel in 0..12u32 {
            let want = if pixel % 4 >= 2 { 2 } else { 0 };
            assert_eq!(s.of_pixel(pixel), want, "pixel {pixel}");
        }
        let (pixel, k) = s.sample(5);
        assert_eq!((pixel, k), (6, 1));
        assert_eq!(s.camera_share(2), 0.5);
        assert_eq!(s.camera_share(0), 1.0);
        assert_eq!(
            SpecularSamples::measure(&scene, &params(0.0))
                .unwrap()
                .total(),
            0
        );
    }

    #[test]
    fn extra_samples_follow_the_specular_share_within_the_budget_and_the_cap() {
        let shares = [0.0, 1.0, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0];
        // 8 pixels x 4 camera samples x 0.5 = 16 extras for a share sum of 1.75.
        let s = SpecularSamples::allocate(&shares, 4, 0.5, 7);
        let per_share = 16.0 / 1.75;
        for (pixel, &share) in shares.iter().enumerate() {
            let n = s.of_pixel(pixel as u32) as f32;
            assert!((n - share * per_share).abs() < 1.0, "pixel {pixel}: {n}");
        }
        assert!((15..=17).contains(&s.total()), "{}", s.total());
        // A single specular pixel gets at most 16 per camera sample.
        let mut lone = [0.0f32; 1000];
        lone[3] = 1.0;
        let s = SpecularSamples::allocate(&lone, 2, 0.5, 7);
        assert_eq!(s.total(), 32);
        assert_eq!(s.of_pixel(3), 32);
        assert_eq!(SpecularSamples::allocate(&[0.0; 9], 2, 0.5, 7).total(), 0);
    }

    /// Per pixel, the mean and variance over `phases` phases of the camera pass's light, with
    /// extra samples that follow at most `depth` bounces.
    fn direct_stats_to(
        scene: &Scene,
        params: &RenderParams,
        phases: u64,
        depth: u32,
    ) -> Vec<(f64, f64)> {
        let mut s = SpecularSamples::measure(scene, params).unwrap();
        s.depth = depth;
        let mut sums = vec![(0.0f64, 0.0f64); scene.pixels()];
        for phase in 1..=phases {
            let pass = camera_pass(scene, params, &s, phase, &mut StageTimes::default()).unwrap();
            for (sum, d) in sums.iter_mut().zip(&pass.direct) {
                let v = d.x as f64;
                sum.0 += v;
                sum.1 += v * v;
            }
        }
        let n = phases as f64;
        sums.iter()
            .map(|&(s, s2)| (s / n, (s2 / n - (s / n) * (s / n)).max(0.0)))
            .collect()
    }

    fn direct_stats(scene: &Scene, params: &RenderParams, phases: u64) -> Vec<(f64, f64)> {
        direct_stats_to(scene, params, phases, EXTRA_DEPTH)
    }

    /// Whether two pixels' means over `phases` phases agree within four standard errors.
    fn agree(a: (f64, f64), b: (f64, f64), phases: u64) -> bool {
        let sigma = ((a.1 + b.1) / phases as f64).sqrt();
        (a.0 - b.0).abs() <= 4.0 * sigma + 1e-4 * a.0.abs()
    }

    #[test]
    fn emission_past_the_extra_samples_depth_stays_the_camera_samples() {
        let scene = corridor_scene();
        let phases = 1500;
        let glint = 4 + 2;
        let without = direct_stats(&scene, &params(0.0), phases);
        assert!(without[glint].0 > 1.0, "no glint: {:?}", without[glint]);
        for depth in [2, 3] {
            let with = direct_stats_to(&scene, &params(4.0), phases, depth);
            for (pixel, (a, b)) in without.iter().zip(&with).enumerate() {
                assert!(
                    agree(*a, *b, phases),
                    "depth {depth}, pixel {pixel}: {a:?} {b:?}"
                );
            }
            let ratio = with[glint].1 / without[glint].1;
            // At depth 2 the extra samples stop short of the lamp's image; at 3 they see it.
            if depth == 2 {
                assert!(
                    (0.8..1.25).contains(&ratio),
                    "depth 2: variance ratio {ratio}"
                );
            } else {
                assert!(ratio < 0.3, "depth 3: variance ratio {ratio}");
            }
        }
    }

    /// Extra samples change no pixel's mean, and cut the variance of the pixel that holds the
    /// lamp's reflection in `scene` to below `most` of what it was.
    fn keep_the_image_and_quiet_the_glint(scene: &Scene, most: f64) {
        let phases = 1500;
        let without = direct_stats(scene, &params(0.0), phases);
        // 4 x 24 extras over 6 pixels: 16 per pixel beside its 2 camera samples.
        let with = direct_stats(scene, &params(4.0), phases);
        // The lamp's reflection lies in pixel (2, 1), covering about 3% of it.
        let glint = 4 + 2;
        assert!(without[glint].0 > 1.0, "no glint: {:?}", without[glint]);
        for (pixel, (a, b)) in without.iter().zip(&with).enumerate() {
            assert!(
                agree(*a, *b, phases),
                "pixel {pixel}: {a:?} without extras, {b:?} with (mean, variance)"
            );
        }
        let ratio = with[glint].1 / without[glint].1;
        assert!(ratio < most, "variance ratio {ratio} in the glint's pixel");
    }

    #[test]
    fn extra_samples_keep_the_image_and_quiet_a_glint() {
        keep_the_image_and_quiet_the_glint(&mirror_scene(), 0.3);
    }

    #[test]
    fn extra_samples_split_at_glass_keep_the_image_and_quiet_its_reflection() {
        // Nine times the samples, each following the reflection instead of one in 25.
        keep_the_image_and_quiet_the_glint(&glass_scene(), 0.05);
    }

    #[test]
    fn extra_samples_leave_no_photons() {
        let scene = mirror_scene();
        let pass = |budget| {
            let p = params(budget);
            let s = SpecularSamples::measure(&scene, &p).unwrap();
            camera_pass(&scene, &p, &s, 3, &mut StageTimes::default()).unwrap()
        };
        let (without, with) = (pass(0.0), pass(4.0));
        assert!(without.surface.len() > 0);
        assert_eq!(without.surface.centers, with.surface.centers);
        assert_eq!(without.surface.radii, with.surface.radii);
        for (a, b) in without.surface.photons.iter().zip(&with.surface.photons) {
            assert_eq!((a.pixel, a.throughput), (b.pixel, b.throughput));
        }
    }
}
