//! The reference integrator: an unbiased path tracer with next-event estimation and multiple
//! importance sampling (power heuristic), over the same scene, materials and tracer as the
//! photon pipeline. It is the yardstick the photon images are checked against.
//!
//! Emission found by BSDF sampling is weighted against the light-sampling density of that point,
//! which the power-proportional choice makes `pi mean(Le) / P` per unit area
//! ([`EmitterSet::area_pdf_for_radiance`](super::emitters::EmitterSet::area_pdf_for_radiance)).
//! Emission seen directly or after a specular bounce is counted in full.
//!
//! In the scene's media, free flights are sampled along every ray, and scattering events
//! sample the light (through the medium's transmittance) and the phase function, weighted by
//! the same heuristic.

use super::bsdf::Transport;
use super::film::{accumulate, Film};
use super::medium::Medium;
use super::params::RenderParams;
use super::rays::{free_ray, offset_ray, shading_frame, shadow_ray};
use super::sampling::power_heuristic;
use super::scene::{InputError, Scene};
use super::stats::StageTimes;
use super::tracer::{Hit, Ray};
use super::wavefront::{self, camera_wave, eta_factor, roulette, Handler, Path, Vertex};
use super::workers::{in_chunks, run_phase, worker_pool, ProgressFn};
use super::RenderError;
use glam::Vec3;
use std::sync::Arc;

pub struct PathTracer {
    scene: Scene,
    params: RenderParams,
    film: Film,
    pool: Option<Arc<rayon::ThreadPool>>,
    paths_cut: u64,
    progress: Option<Arc<ProgressFn>>,
}

impl PathTracer {
    /// A path tracer of `scene`; refuses parameters no pass can run with.
    pub fn new(scene: Scene, params: RenderParams) -> Result<PathTracer, InputError> {
        params.check()?;
        super::memory::check(
            scene.pixels(),
            &params,
            false,
            false,
            super::workers::threads(params.threads),
        )?;
        Ok(PathTracer {
            film: Film::new(&scene.camera)?,
            pool: worker_pool(params.threads),
            scene,
            params,
            paths_cut: 0,
            progress: None,
        })
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Paths cut by the depth limit (`max_depth`) over the passes so far; 0 unless the limit
    /// is low enough to bias the image.
    pub fn paths_cut(&self) -> u64 {
        self.paths_cut
    }

    pub fn passes(&self) -> u32 {
        self.film.frames()
    }

    /// The mean radiance of the passes so far.
    pub fn image(&self) -> Vec<Vec3> {
        self.film.image()
    }

    /// The in-pass progress callback, as [`super::Renderer::set_progress`] has it.
    pub fn set_progress(&mut self, progress: Option<Arc<ProgressFn>>) {
        self.progress = progress;
    }

    /// Adds one pass of `samples_per_pixel` paths per pixel.
    pub fn run_pass(&mut self) -> Result<(), RenderError> {
        self.run_pass_index(self.film.frames() as u64 + 1)
    }

    /// Adds the pass with index `pass` (from 1); its random streams come from the index alone.
    pub fn run_pass_index(&mut self, pass: u64) -> Result<(), RenderError> {
        let pass = pass.max(1);
        let total = self.film.pixels() as u64 * self.params.samples_per_pixel.max(1) as u64;
        let (pool, progress) = (self.pool.clone(), self.progress.clone());
        run_phase(pool, progress, total, || self.pass(pass))
    }

    fn pass(&mut self, pass: u64) -> Result<(), RenderError> {
        let (scene, params) = (&self.scene, &self.params);
        let spp = params.samples_per_pixel.max(1) as usize;
        let chunks = in_chunks(self.film.pixels() * spp, |items| {
            let wave = camera_wave(scene, params.seed, pass, items, spp, |pixel, _| {
                RadianceWalk {
                    pixel,
                    bsdf_pdf: None,
                    prev: scene.camera.position,
                    eta_scale: 1.0,
                }
            });
            let mut vertices = PathVertices {
                scene,
                params,
                spp,
                cut: 0,
            };
            let mut out = Vec::new();
            let bounces = params.max_depth + 1;
            let mut times = StageTimes::default();
            let cut = wavefront::trace(scene, &mut vertices, wave, bounces, &mut out, &mut times)?;
            Ok::<_, RenderError>((out, cut + vertices.cut))
        })?;
        let frame = accumulate(self.film.pixels(), chunks.iter().map(|c| c.0.as_slice()));
        self.film.add_frame(&frame);
        self.paths_cut += chunks.iter().map(|c| c.1).sum::<u64>();
        Ok(())
    }
}

/// A path tracer's camera path, its own state. Its weight is its throughput.
struct RadianceWalk {
    pixel: u32,
    /// Solid-angle pdf of the last BSDF or phase sample, or `None` after a specular bounce or
    /// at the camera (emission then counts in full).
    bsdf_pdf: Option<f32>,
    /// The vertex the path left last.
    prev: Vec3,
    /// Radiance compression by refraction so far (see [`eta_factor`]).
    eta_scale: f32,
}

type RadiancePath = Path<RadianceWalk>;

/// The path tracer's part of the bounce loop.
struct PathVertices<'a> {
    scene: &'a Scene,
    params: &'a RenderParams,
    spp: usize,
    /// Paths that reached the depth limit.
    cut: u64,
}

impl PathVertices<'_> {
    /// Russian roulette after `rr_depth` bounces. It plays on the path's own throughput, not
    /// on its share of the pixel (`1 / spp`), which would kill almost every path and leave
    /// rare fireflies, and not on the radiance compression of refraction, which would kill
    /// paths inside glass.
    fn survives(&self, path: &mut RadiancePath, depth: u32) -> bool {
        if depth + 1 < self.params.rr_depth {
            return true;
        }
        let relative = path.weight.max_element() * self.spp as f32 * path.state.eta_scale;
        roulette(&mut path.weight, relative, &mut path.rng)
    }

    /// Transmittance over `d` in the path's medium (1 without one). Shadow rays stop at every
    /// surface, so they never cross into another medium.
    fn transmittance(&self, path: &RadiancePath, d: f32) -> Vec3 {
        self.scene
            .media
            .get(path.medium)
            .map_or(Vec3::ONE, |m| m.transmittance(d))
    }
}

impl Handler for PathVertices<'_> {
    type State = RadianceWalk;

    fn scattered(
        &mut self,
        v: &mut Vertex<'_, RadianceWalk>,
        ray: &Ray,
        t: f32,
        medium: &Medium,
        mut path: RadiancePath,
    ) {
        // The last vertex a path may have gives only emission (none in a medium).
        if v.depth == self.params.max_depth {
            self.cut += 1;
            return;
        }
        let x = Vec3::from(ray.origin) + Vec3::from(ray.dir) * t;
        let wo = -Vec3::from(ray.dir);
        // Light sampling through the medium, weighted against phase sampling.
        let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
        if let Some(l) = self.scene.emitters.sample_direct(x, u_pick, u_pos) {
            let f = medium.phase(wo, l.wi);
            let w = if l.pdf.is_finite() {
                power_heuristic(l.pdf, f)
            } else {
                1.0
            };
            v.shadow(
                shadow_ray(x, l.wi, x + l.wi * l.distance),
                path.state.pixel,
                path.weight * f * l.weight * w * medium.transmittance(l.distance),
            );
        }
        let (wi, pdf) = medium.sample_phase(wo, path.rng.next_2d());
        path.state.bsdf_pdf = Some(pdf);
        if !self.survives(&mut path, v.depth) {
            return;
        }
        path.state.prev = x;
        v.go_on(free_ray(x, wi), path);
    }

    fn surface(
        &mut self,
        v: &mut Vertex<'_, RadianceWalk>,
        ray: &Ray,
        hit: &Hit,
        mut path: RadiancePath,
    ) {
        let (scene, em) = (self.scene, &self.scene.emitters);
        let m = &crate::render::shading::material_at(scene, hit);
        let wo_world = -Vec3::from(ray.dir);
        let p = Vec3::from(hit.position);
        let ng = Vec3::from(hit.geometric_normal);
        // Emission, weighted against light sampling after a non-specular bounce.
        let cos_l = ng.dot(wo_world);
        if cos_l > 0.0 && m.emission != Vec3::ZERO {
            let w = match path.state.bsdf_pdf {
                None => 1.0,
                Some(pdf_b) => {
                    let pdf_l = em.area_pdf_for_radiance(m.emission)
                        * (p - path.state.prev).length_squared()
                        / cos_l;
                    power_heuristic(pdf_b, pdf_l)
                }
            };
            v.out.push((path.state.pixel, path.weight * m.emission * w));
        }
        if v.depth == self.params.max_depth {
            self.cut += 1;
            return;
        }
        let frame = shading_frame(&m.bsdf, hit, wo_world);
        let wo = frame.to_local(wo_world);
        if !m.bsdf.is_specular() {
            // Light sampling, weighted against BSDF sampling.
            let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
            if let Some(l) = em.sample_direct(p, u_pick, u_pos) {
                let wi = frame.to_local(l.wi);
                let f = m.bsdf.eval(wo, wi);
                if f != Vec3::ZERO {
                    let w = if l.pdf.is_finite() {
                        power_heuristic(l.pdf, m.bsdf.pdf(wo, wi))
                    } else {
                        1.0
                    };
                    let gain = path.weight
                        * f
                        * wi.z.abs()
                        * l.weight
                        * w
                        * self.transmittance(&path, l.distance);
                    v.shadow(
                        shadow_ray(p, ng, p + l.wi * l.distance),
                        path.state.pixel,
                        gain,
                    );
                }
            }
        }
        let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
        let Some(s) = m.bsdf.sample(wo, u, uc, Transport::Radiance) else {
            return;
        };
        path.weight *= s.weight;
        path.state.bsdf_pdf = (!s.specular).then_some(s.pdf);
        path.state.eta_scale *= eta_factor(&m.bsdf, wo, s.wi);
        if !self.survives(&mut path, v.depth) {
            return;
        }
        path.state.prev = p;
        let wi_world = frame.to_world(s.wi);
        path.medium =
            scene
                .media
                .after_surface(path.medium, hit.material, ng, Vec3::from(ray.dir), wi_world);
        v.go_on(offset_ray(p, ng, wi_world, f32::INFINITY), path);
    }
}
