//! The camera pass: jittered rays per pixel follow specular bounces. Emission seen directly or
//! through specular chains counts. At the first non-specular vertex, next-event estimation
//! adds direct light and a camera photon is stored. Along every ray in a scattering medium,
//! the lights are sampled through the medium (single scattering) and a volume photon is left
//! at a distance sampled inside the ray's segment; the path goes on through the medium with
//! its transmittance as weight.
//!
//! A photon's radius is `radius_scale` pixel footprints at the path's length, shrunk from
//! phase to phase as `k^((alpha - 1) / 2)` (Knaus and Zwicker 2011).

use super::specular_samples::{extra_offset, SpecularSamples, EXTRA_STREAMS};
use crate::render::bsdf::{Bsdf, BsdfSample, Transport};
use crate::render::film::{accumulate, flight_offset, primary_ray_at, sample_index, PixelGain};
use crate::render::medium::{sample_equiangular, Medium};
use crate::render::params::RenderParams;
use crate::render::rays::{offset_ray, shading_frame, shadow_ray};
use crate::render::rng::Rng;
use crate::render::sampling::Frame;
use crate::render::scene::Scene;
use crate::render::stats::StageTimes;
use crate::render::tracer::{Hit, Ray};
use crate::render::wavefront::{
    self, camera_wave, eta_factor, roulette, Handler, Path, Vertex, Wave,
};
use crate::render::workers::in_chunks;
use crate::render::RenderError;
use glam::Vec3;
use std::time::Instant;

/// A camera photon: a non-specular camera-path vertex. Its centre and radius are kept apart,
/// in [`SurfacePhotons`], since the store is built from them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CameraPhoton {
    pub material: u32,
    /// Shading frame, its normal turned towards the camera side.
    pub frame: Frame,
    pub wo: Vec3,
    pub bsdf: Bsdf,
    pub pixel: u32,
    pub throughput: Vec3,
}

/// The phase's surface photons, their centres and radii in step.
#[derive(Clone, Default)]
pub(crate) struct SurfacePhotons {
    pub photons: Vec<CameraPhoton>,
    pub centers: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
}

impl SurfacePhotons {
    pub(crate) fn push(&mut self, photon: CameraPhoton, center: Vec3, radius: f32) {
        self.photons.push(photon);
        self.centers.push(center.to_array());
        self.radii.push(radius);
    }

    fn append(&mut self, other: SurfacePhotons) {
        self.photons.extend(other.photons);
        self.centers.extend(other.centers);
        self.radii.extend(other.radii);
    }

    pub fn len(&self) -> usize {
        self.photons.len()
    }
}

/// A camera photon in a medium: where a camera path scattered, with its weight (which holds
/// `sigma_s T / pdf` of the flight) and the direction back along the path.
#[derive(Clone, Copy, Debug)]
pub(crate) struct VolumePhoton {
    pub position: Vec3,
    pub wo: Vec3,
    pub medium: u32,
    pub pixel: u32,
    pub throughput: Vec3,
    pub radius: f32,
}

/// What the camera pass gives: direct light per pixel, surface photons, volume photons.
pub(crate) struct CameraPass {
    pub direct: Vec<Vec3>,
    pub surface: SurfacePhotons,
    pub volume: Vec<VolumePhoton>,
    /// Camera paths cut by the depth limit.
    pub cut: u64,
}

/// A camera path's own state: its pixel, and its length so far (for the footprint). Its
/// weight is its throughput.
#[derive(Clone, Copy)]
struct CameraWalk {
    pixel: u32,
    length: f32,
    /// Radiance compression by refraction so far (see [`eta_factor`]).
    eta_scale: f32,
    /// Whether the sample leaves photons, or only adds what the camera pass sees itself
    /// (see [`RenderParams::direct_samples`]).
    leaves_photons: bool,
    /// Where along its segment the path's first volume photon goes ([`flight_offset`]: spread
    /// over the pixel's photon samples of all phases); later ones draw from the path's stream.
    first_flight: Option<f32>,
    /// An extra sample ([`SpecularSamples`]): it adds only the emission it sees past a
    /// specular first hit, within [`SpecularSamples::depth`] bounces, and ends at any other.
    emission_only: bool,
    /// The share of the emission the path sees that it adds: past a specular first hit, a
    /// camera sample's part among its pixel's camera and extra samples; 1 before (and, for
    /// a camera sample, past the extra samples' depth, where it is not read).
    emission_share: f32,
    /// The samples of its pixel the path's starting weight is a share of, over the share of
    /// a split it follows (for Russian roulette).
    samples: f32,
}

type CameraPath = Path<CameraWalk>;

/// The distance along a camera segment below which its volume photons take the footprint at
/// that distance instead of their own: a quarter of the segment, or of the mean free path
/// where the segment has no end. A photon's kernel follows the pixel footprint, which shrinks
/// to nothing at the segment's start; the variance of a kernel estimate grows as one over its
/// area, so photons sampled next to the camera (or next to a surface a specular path left)
/// made isolated bright pixels in fog (fog_caustic: 250-450 times their neighbours after 32
/// phases). Light in fog varies little over a quarter of the way to the surface behind.
const NEAR_FRACTION: f32 = 0.25;

fn near_floor(t_end: f32, medium: &Medium) -> f32 {
    let reach = if t_end.is_finite() {
        t_end
    } else {
        medium.mean_free_path()
    };
    NEAR_FRACTION * reach
}

/// The camera pass's part of the bounce loop, for one chunk of pixel samples.
struct CameraVertices<'a> {
    scene: &'a Scene,
    params: &'a RenderParams,
    /// This phase's radius factor, `phase^((alpha - 1) / 2)`.
    shrink: f32,
    specular: &'a SpecularSamples,
    surface: SurfacePhotons,
    volume: Vec<VolumePhoton>,
}

impl CameraVertices<'_> {
    /// The integration radius of a photon at path length `length` from the camera.
    fn radius(&self, length: f32) -> f32 {
        (self.params.radius_scale * self.scene.camera.footprint(length) * self.shrink).max(1e-30)
    }

    /// The camera samples a sample that leaves photons stands for
    /// ([`RenderParams::direct_samples`]): its photons' throughput is scaled by it.
    fn per_photon_sample(&self) -> f32 {
        self.params.direct_samples.max(1) as f32
    }
}

/// Where a camera path meets a specular surface: what [`CameraVertices::turn`] needs.
struct SpecularTurn<'f> {
    p: Vec3,
    ng: Vec3,
    /// The incoming ray's direction.
    dir: Vec3,
    frame: &'f Frame,
    /// The direction back along the path, in `frame`.
    wo: Vec3,
    bsdf: &'f Bsdf,
    material: u32,
}

impl CameraVertices<'_> {
    /// `path` goes on from a specular surface in the sampled direction `s`, unless Russian
    /// roulette ends it.
    fn turn(
        &self,
        v: &mut Vertex<'_, CameraWalk>,
        at: &SpecularTurn<'_>,
        s: BsdfSample,
        mut path: CameraPath,
    ) {
        if path.state.emission_only && v.depth >= self.specular.depth() {
            return;
        }
        let wi = at.frame.to_world(s.wi);
        path.weight *= s.weight;
        path.state.eta_scale *= eta_factor(at.bsdf, at.wo, s.wi);
        if v.depth == 0 && !path.state.emission_only {
            path.state.emission_share = self.specular.camera_share(path.state.pixel);
        }
        // Specular chains (light guides, glass) end by Russian roulette.
        if v.depth + 1 >= self.params.rr_depth {
            let relative = path.weight.max_element() * path.state.samples * path.state.eta_scale;
            if !roulette(&mut path.weight, relative, &mut path.rng) {
                return;
            }
        }
        path.medium = self
            .scene
            .media
            .after_surface(path.medium, at.material, at.ng, at.dir, wi);
        v.go_on(offset_ray(at.p, at.ng, wi, f32::INFINITY), path);
    }
}

impl Handler for CameraVertices<'_> {
    type State = CameraWalk;

    /// Single scattering along a camera ray in a medium: one light point, and one distance
    /// along the ray sampled equiangularly towards it (so that light near a small lamp is
    /// not spiky), lit through the medium.
    fn in_medium(
        &mut self,
        v: &mut Vertex<'_, CameraWalk>,
        ray: &Ray,
        t_end: f32,
        path: &mut CameraPath,
    ) {
        // An extra sample adds emission only.
        if path.state.emission_only {
            return;
        }
        let Some(medium) = self.scene.media.get(path.medium).copied() else {
            return;
        };
        if !medium.scatters() {
            return;
        }
        let (u_pick, u_pos, u_t) = (path.rng.next_f32(), path.rng.next_2d(), path.rng.next_f32());
        let t0 = Instant::now();
        let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
        let emitters = &self.scene.emitters;
        let q = emitters.sample_point(u_pick, u_pos);
        if let Some((t, pdf)) = sample_equiangular(o, d, q, t_end, u_t) {
            let x = o + d * t;
            if let Some(l) = emitters.sample_direct(x, u_pick, u_pos) {
                let f = medium.phase(-d, l.wi);
                let at_x = path.weight * medium.sigma_s * medium.transmittance(t) / pdf;
                v.shadow(
                    shadow_ray(x, l.wi, x + l.wi * l.distance),
                    path.state.pixel,
                    at_x * f * l.weight * medium.transmittance(l.distance),
                );
            }
        }
        v.times.luminance += t0.elapsed().as_secs_f64();
        // The light that has scattered before, as a volume photon somewhere along the ray;
        // the path itself goes on through the medium to the next surface with the
        // transmittance as its weight (`tracks_transmittance`), so that what lies behind a
        // medium (a lamp seen through fog) is not a coin toss between the two.
        if !path.state.leaves_photons {
            return;
        }
        let u = match path.state.first_flight.take() {
            Some(u) => u,
            None => path.rng.next_f32(),
        };
        if let Some((t, w)) = medium.sample_in_segment(t_end, u) {
            self.volume.push(VolumePhoton {
                position: o + d * t,
                wo: -d,
                medium: path.medium.unwrap_or(0),
                pixel: path.state.pixel,
                throughput: path.weight * w * self.per_photon_sample(),
                radius: self.radius(path.state.length + t.max(near_floor(t_end, &medium)))
                    * self.params.volume_radius_scale,
            });
        }
    }

    fn tracks_transmittance(&self) -> bool {
        true
    }

    fn surface(
        &mut self,
        v: &mut Vertex<'_, CameraWalk>,
        ray: &Ray,
        hit: &Hit,
        mut path: CameraPath,
    ) {
        let scene = self.scene;
        let m = &crate::render::shading::material_at(scene, hit);
        let wo_world = -Vec3::from(ray.dir);
        let p = Vec3::from(hit.position);
        let ng = Vec3::from(hit.geometric_normal);
        path.state.length += hit.t;
        // An extra sample adds only the emission it sees past a specular first hit.
        let extra = path.state.emission_only;
        if extra && v.depth == 0 && !m.bsdf.is_specular() {
            return;
        }
        // Emission seen directly or through specular bounces.
        if ng.dot(wo_world) > 0.0 && m.emission != Vec3::ZERO && !(extra && v.depth == 0) {
            // Past the extra samples' last bounce, the camera samples alone see it.
            let share = if v.depth <= self.specular.depth() {
                path.state.emission_share
            } else {
                1.0
            };
            let gain = path.weight * m.emission * share;
            v.out.push((path.state.pixel, gain));
        }
        let frame = shading_frame(&m.bsdf, hit, wo_world);
        let wo = frame.to_local(wo_world);
        if m.bsdf.is_specular() {
            let turn = SpecularTurn {
                p,
                ng,
                dir: Vec3::from(ray.dir),
                frame: &frame,
                wo,
                bsdf: &m.bsdf,
                material: hit.material,
            };
            // An extra sample follows both ways at a glass first hit, each with its Fresnel
            // share: a lamp's glint in the glass's reflection then depends on where the
            // sample lies in its pixel alone, not also on a choice made with chance F (4%
            // facing the glass).
            let split = if extra && v.depth == 0 {
                m.bsdf.dielectric_branches(wo, Transport::Radiance)
            } else {
                None
            };
            if let Some((f, [reflected, refracted])) = split {
                // Each branch's weight starts at its share of the path's, which Russian
                // roulette must not count against it.
                let mut branch = Path {
                    rng: path.rng.split(),
                    weight: path.weight,
                    medium: path.medium,
                    state: path.state,
                };
                branch.state.samples /= f;
                path.state.samples /= 1.0 - f;
                self.turn(v, &turn, reflected, branch);
                self.turn(v, &turn, refracted, path);
            } else {
                let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
                if let Some(s) = m.bsdf.sample(wo, u, uc, Transport::Radiance) {
                    self.turn(v, &turn, s, path);
                }
            }
            return;
        }
        if extra {
            return;
        }
        // Next-event estimation of direct light.
        let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
        let t = Instant::now();
        if let Some(l) = scene.emitters.sample_direct(p, u_pick, u_pos) {
            let wi = frame.to_local(l.wi);
            let f = m.bsdf.eval(wo, wi);
            if f != Vec3::ZERO {
                let tr = scene
                    .media
                    .get(path.medium)
                    .map_or(Vec3::ONE, |m| m.transmittance(l.distance));
                v.shadow(
                    shadow_ray(p, ng, p + l.wi * l.distance),
                    path.state.pixel,
                    path.weight * f * wi.z.abs() * l.weight * tr,
                );
            }
        }
        v.times.luminance += t.elapsed().as_secs_f64();
        if !path.state.leaves_photons {
            return;
        }
        let photon = CameraPhoton {
            material: hit.material,
            frame,
            wo,
            bsdf: m.bsdf,
            pixel: path.state.pixel,
            throughput: path.weight * self.per_photon_sample(),
        };
        self.surface.push(photon, p, self.radius(path.state.length));
    }
}

/// What one chunk of the camera pass produces.
struct CameraChunk {
    direct: Vec<PixelGain>,
    surface: SurfacePhotons,
    volume: Vec<VolumePhoton>,
    times: StageTimes,
    cut: u64,
}

/// Runs the camera pass of phase `phase`: direct light per pixel, the surface camera photons,
/// and the volume ones; then the phase's extra samples through specular surfaces.
pub(crate) fn camera_pass(
    scene: &Scene,
    params: &RenderParams,
    specular: &SpecularSamples,
    phase: u64,
    times: &mut StageTimes,
) -> Result<CameraPass, RenderError> {
    let pixels = scene.pixels();
    let per_photon_sample = params.direct_samples.max(1);
    let samples = params.camera_samples_per_pixel();
    let shrink = (phase as f32).powf((params.alpha - 1.0) / 2.0);
    let trace_wave = |wave: Wave<CameraWalk>, start: Instant| -> Result<_, RenderError> {
        let mut vertices = CameraVertices {
            scene,
            params,
            shrink,
            specular,
            surface: SurfacePhotons::default(),
            volume: Vec::new(),
        };
        let (mut direct, mut t) = (Vec::new(), StageTimes::default());
        let bounces = params.max_depth + 1;
        let cut = wavefront::trace(scene, &mut vertices, wave, bounces, &mut direct, &mut t)?;
        t.camera_pass = start.elapsed().as_secs_f64() - t.geometry - t.luminance;
        Ok(CameraChunk {
            direct,
            surface: vertices.surface,
            volume: vertices.volume,
            times: t,
            cut,
        })
    };
    let mut chunks = in_chunks(pixels * samples as usize, |items| {
        let start = Instant::now();
        let spp = samples as usize;
        let wave = camera_wave(scene, params.seed, phase, items, spp, |pixel, k| {
            // Every `per_photon_sample`-th sample of the pixel's well-spread sequence.
            let leaves_photons = k % per_photon_sample as usize == 0;
            // The photon sample's index among the pixel's photon samples of all phases.
            let j = sample_index(
                phase,
                params.samples_per_pixel.max(1) as usize,
                k / per_photon_sample as usize,
            );
            CameraWalk {
                pixel,
                length: 0.0,
                eta_scale: 1.0,
                leaves_photons,
                first_flight: leaves_photons.then(|| flight_offset(params.seed, pixel, j)),
                emission_only: false,
                emission_share: 1.0,
                samples: samples as f32,
            }
        });
        trace_wave(wave, start)
    })?;
    chunks.extend(in_chunks(specular.total(), |items| {
        let start = Instant::now();
        trace_wave(
            extra_wave(scene, params.seed, phase, specular, items),
            start,
        )
    })?);
    let direct = accumulate(pixels, chunks.iter().map(|c| c.direct.as_slice()));
    let mut surface = SurfacePhotons::default();
    let mut volume = Vec::new();
    let mut cut = 0;
    for c in chunks {
        *times += c.times;
        cut += c.cut;
        surface.append(c.surface);
        volume.extend(c.volume);
    }
    Ok(CameraPass {
        direct,
        surface,
        volume,
        cut,
    })
}

/// The paths of a phase's extra samples `items` ([`SpecularSamples`]): each at its place in
/// its pixel's own well-spread sequence, on its own stream, with an equal share of the pixel's
/// view through specular surfaces.
fn extra_wave(
    scene: &Scene,
    seed: u64,
    phase: u64,
    specular: &SpecularSamples,
    items: &[usize],
) -> Wave<CameraWalk> {
    let mut wave = Wave::with_capacity(items.len());
    for &item in items {
        let (pixel, k) = specular.sample(item);
        let index = sample_index(phase, specular.of_pixel(pixel) as usize, k as usize);
        let at = extra_offset(seed, pixel, index);
        let samples = specular.samples_through_specular(pixel);
        let path = Path {
            rng: Rng::for_item(seed, phase, EXTRA_STREAMS + item as u64),
            weight: Vec3::splat(1.0 / samples),
            medium: scene.media.ambient,
            state: CameraWalk {
                pixel,
                length: 0.0,
                eta_scale: 1.0,
                leaves_photons: false,
                first_flight: None,
                emission_only: true,
                emission_share: 1.0,
                samples,
            },
        };
        wave.push(primary_ray_at(&scene.camera, pixel, at), path);
    }
    wave
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::Camera;
    use crate::render::emitters::{Emitter, EmitterSet};
    use crate::render::medium::{Media, Medium};
    use crate::render::scene::Material;
    use crate::render::tracer::TriangleTracer;

    /// A camera at the origin looking along +z at a wall of `bsdf` at z = 2, lit by a point
    /// light beside the camera; optionally a mirror at z = 2 turned so that it shows a
    /// diffuse floor instead.
    fn wall_scene(bsdf: Bsdf) -> Scene {
        let mut t = TriangleTracer::default();
        let (a, b, c, d) = (
            Vec3::new(-9.0, -9.0, 2.0),
            Vec3::new(-9.0, 9.0, 2.0),
            Vec3::new(9.0, 9.0, 2.0),
            Vec3::new(9.0, -9.0, 2.0),
        );
        t.add_quad(a, b, c, d, 0);
        let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 4, 3).unwrap();
        let light = Emitter::Point {
            position: Vec3::new(0.0, 0.0, 0.5),
            intensity: Vec3::ONE,
        };
        let wall = Material {
            bsdf,
            emission: Vec3::ZERO,
        };
        Scene::new(
            camera,
            vec![wall],
            EmitterSet::new(vec![light]).unwrap(),
            Media::default(),
            t,
        )
        .unwrap()
    }

    /// The camera pass of `phase` without extra samples through specular surfaces.
    fn plain_pass(scene: &Scene, params: &RenderParams, phase: u64) -> CameraPass {
        let none = SpecularSamples::none(scene.pixels(), params.camera_samples_per_pixel());
        camera_pass(scene, params, &none, phase, &mut StageTimes::default()).unwrap()
    }

    #[test]
    fn one_photon_per_sample_with_the_footprint_radius() {
        let scene = wall_scene(Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        });
        let params = RenderParams {
            samples_per_pixel: 2,
            ..RenderParams::default()
        };
        let pass = plain_pass(&scene, &params, 1);
        assert_eq!(pass.surface.len(), 4 * 3 * 2);
        assert!(pass.volume.is_empty());
        for (i, c) in pass.surface.centers.iter().enumerate() {
            let length = Vec3::from(*c).length();
            let want = params.radius_scale * scene.camera.footprint(length);
            let r = pass.surface.radii[i];
            assert!(
                (r - want).abs() <= 1e-5 * want,
                "photon {i}: radius {r}, want {want}"
            );
            assert!((c[2] - 2.0).abs() < 1e-5);
            assert!(pass.surface.photons[i].pixel < 12);
        }
        // Direct light of a point light at distance ~1.5 on a wall of albedo 0.5.
        let centre = pass.direct.iter().map(|d| d.x).fold(0.0f32, f32::max);
        let want = 0.5 / std::f32::consts::PI / (1.5 * 1.5);
        assert!((centre - want).abs() < 0.1 * want, "{centre} vs {want}");
    }

    #[test]
    fn only_one_in_direct_samples_leaves_photons_and_it_stands_for_them_all() {
        let scene = wall_scene(Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        });
        let params = |direct_samples| RenderParams {
            samples_per_pixel: 2,
            direct_samples,
            ..RenderParams::default()
        };
        let pass = |direct_samples| {
            let params = params(direct_samples);
            plain_pass(&scene, &params, 1)
        };
        let (one, four) = (pass(1), pass(4));
        // As many photons either way, and per pixel the same total weight (a pixel's share).
        assert_eq!(one.surface.len(), 4 * 3 * 2);
        assert_eq!(four.surface.len(), one.surface.len());
        let mut weight = [0.0f32; 12];
        for p in &four.surface.photons {
            weight[p.pixel as usize] += p.throughput.x;
        }
        assert!(weight.iter().all(|w| (w - 1.0).abs() < 1e-5), "{weight:?}");
        // Direct light from all eight samples per pixel: over 64 phases the same light as
        // from two (within the sampling noise of a point light's falloff over wide pixels).
        let total = |direct_samples| {
            let params = params(direct_samples);
            (1..=64)
                .map(|phase| {
                    plain_pass(&scene, &params, phase)
                        .direct
                        .iter()
                        .map(|c| c.x as f64)
                        .sum::<f64>()
                })
                .sum::<f64>()
        };
        let (a, b) = (total(1), total(4));
        assert!((a - b).abs() < 0.005 * a, "{a} vs {b}");
    }

    #[test]
    fn photons_shrink_from_phase_to_phase() {
        let scene = wall_scene(Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        });
        let params = RenderParams::default();
        let later = plain_pass(&scene, &params, 64);
        let shrink = 64f32.powf((params.alpha - 1.0) / 2.0);
        for (c, &r) in later.surface.centers.iter().zip(&later.surface.radii) {
            let footprint = scene.camera.footprint(Vec3::from(*c).length());
            let want = params.radius_scale * footprint * shrink;
            assert!((r - want).abs() <= 1e-5 * want, "{r} vs {want}");
        }
    }

    #[test]
    fn volume_photons_get_the_volume_radius_scale() {
        // Dense fog before the wall: nearly every camera ray scatters, at its own distance.
        let fog = Medium {
            sigma_a: Vec3::ZERO,
            sigma_s: Vec3::splat(2.0),
            g: 0.0,
        };
        let scene = wall_scene(Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        })
        .with_media(Media::filling(fog))
        .unwrap();
        let params = RenderParams {
            samples_per_pixel: 16,
            volume_radius_scale: 3.0,
            ..RenderParams::default()
        };
        let pass = plain_pass(&scene, &params, 1);
        assert!(pass.volume.len() > 4 * 3 * 16 / 2, "{}", pass.volume.len());
        let mut near = 0;
        for v in &pass.volume {
            // The camera is at the origin and the wall at z = 2: the photon's ray meets the
            // wall at distance `2 / dir.z`. Photons in the first quarter of the way take the
            // footprint a quarter of the way.
            let t = v.position.length();
            let t_end = 2.0 * t / v.position.z;
            let floor = NEAR_FRACTION * t_end;
            near += usize::from(t < floor);
            let footprint = scene.camera.footprint(t.max(floor));
            let want = 3.0 * params.radius_scale * footprint;
            assert!(
                (v.radius - want).abs() <= 1e-4 * want,
                "{} vs {want} at {t} of {t_end}",
                v.radius
            );
        }
        assert!(near > 0, "no photon near the camera to test the floor with");
    }

    #[test]
    fn specular_surfaces_leave_no_photons_before_the_depth_limit() {
        // A mirror wall facing the camera reflects every ray back past the camera into
        // nothing: no photons at all, and no direct light.
        let scene = wall_scene(Bsdf::Mirror {
            reflectance: Vec3::ONE,
        });
        let params = RenderParams::default();
        let pass = plain_pass(&scene, &params, 1);
        assert_eq!(pass.surface.len(), 0);
        assert!(pass.direct.iter().all(|d| *d == Vec3::ZERO));
    }
}
