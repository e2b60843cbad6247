//! The reference integrator: an unbiased path tracer with next-event estimation and multiple
//! importance sampling (power heuristic), over the same scene, materials and tracer as the
//! photon pipeline. It is the yardstick the photon images are checked against.
//!
//! Emission found by BSDF sampling is weighted against the light-sampling density of that point,
//! which the power-proportional choice makes `pi mean(Le) / P` per unit area
//! ([`EmitterSet::area_pdf_for_radiance`]). Emission seen directly or after a specular bounce is
//! counted in full.
//!
//! The scene may hold homogeneous media ([`PathTracer::set_media`]): free flights are sampled
//! along every ray in a medium, and scattering events sample the light (through the medium's
//! transmittance) and the phase function, weighted by the same heuristic.

use super::bsdf::Transport;
use super::film::{accumulate, primary_ray, Film, PixelGain};
use super::medium::{Flight, Media};
use super::pipeline::{RenderError, RenderParams, Scene};
use super::rng::Rng;
use super::sampling::power_heuristic;
use super::tracer::Hit;
use glam::Vec3;
use rayon::prelude::*;
use std::sync::Arc;

pub struct PathTracer<'a> {
    scene: Scene<'a>,
    params: RenderParams,
    film: Film,
    pool: Option<Arc<rayon::ThreadPool>>,
    media: Media,
}

const CHUNK: usize = 1024;

impl<'a> PathTracer<'a> {
    pub fn new(scene: Scene<'a>, params: RenderParams) -> PathTracer<'a> {
        let film = Film::new(&scene.camera);
        let pool = super::pipeline::worker_pool(params.threads);
        PathTracer {
            scene,
            params,
            film,
            pool,
            media: Media::default(),
        }
    }

    /// The scene's media, for the passes to come (paths start in the ambient one).
    pub fn set_media(&mut self, media: Media) {
        self.media = media;
    }

    pub fn passes(&self) -> u32 {
        self.film.frames()
    }

    /// The mean radiance of the passes so far.
    pub fn image(&self) -> Vec<Vec3> {
        self.film.image()
    }

    /// Adds one pass of `samples_per_pixel` paths per pixel.
    pub fn run_pass(&mut self) -> Result<(), RenderError> {
        self.run_pass_index(self.film.frames() as u64 + 1)
    }

    /// Adds the pass with index `pass` (from 1); its random streams come from the index alone.
    pub fn run_pass_index(&mut self, pass: u64) -> Result<(), RenderError> {
        let pass = pass.max(1);
        super::pipeline::in_pool(self.pool.clone(), || self.pass(pass))
    }

    fn pass(&mut self, pass: u64) -> Result<(), RenderError> {
        let spp = self.params.samples_per_pixel.max(1) as usize;
        let items = self.film.pixels() * spp;
        let chunks: Vec<Vec<PixelGain>> = (0..items)
            .into_par_iter()
            .chunks(CHUNK)
            .map(|chunk| self.trace_chunk(pass, &chunk, spp))
            .collect::<Result<_, _>>()?;
        let frame = accumulate(self.film.pixels(), chunks.iter().map(Vec::as_slice));
        self.film.add_frame(&frame);
        Ok(())
    }

    fn trace_chunk(
        &self,
        pass: u64,
        items: &[usize],
        spp: usize,
    ) -> Result<Vec<PixelGain>, RenderError> {
        struct Path {
            pixel: u32,
            rng: Rng,
            throughput: Vec3,
            /// Solid-angle pdf of the last BSDF sample, or `None` after a specular bounce or at
            /// the camera (emission then counts in full).
            bsdf_pdf: Option<f32>,
            prev: Vec3,
            medium: Option<u32>,
        }
        let cam = &self.scene.camera;
        let em = &self.scene.emitters;
        let mut out = Vec::new();
        let mut paths = Vec::with_capacity(items.len());
        let mut rays = Vec::with_capacity(items.len());
        for &item in items {
            let mut rng = Rng::for_item(self.params.seed, pass, item as u64);
            let (pixel, ray) = primary_ray(cam, item, spp, &mut rng);
            rays.push(ray);
            paths.push(Path {
                pixel,
                rng,
                throughput: Vec3::splat(1.0 / spp as f32),
                bsdf_pdf: None,
                prev: cam.position,
                medium: self.media.ambient,
            });
        }
        let mut hits = vec![Hit::MISS; rays.len()];
        for depth in 0..=self.params.max_depth {
            if rays.is_empty() {
                break;
            }
            hits.resize(rays.len(), Hit::MISS);
            self.scene
                .tracer
                .intersect(&rays, &mut hits)
                .map_err(RenderError::Trace)?;
            let mut shadow = Vec::new();
            let mut shadow_gain = Vec::new();
            let mut next_rays = Vec::new();
            let mut next_paths = Vec::new();
            for ((ray, hit), mut path) in rays.iter().zip(&hits).zip(paths.drain(..)) {
                // Transmittance to a light through the path's medium (1 without one); shadow
                // rays stop at every surface, so they never cross into another medium.
                let medium = self.media.get(path.medium).copied();
                let transmit = |d: f32| medium.map_or(Vec3::ONE, |m| m.transmittance(d));
                if let Some(med) = &medium {
                    let t_end = if hit.is_hit() { hit.t } else { f32::INFINITY };
                    match med.sample_flight(t_end, path.rng.next_f32()) {
                        Flight::Pass { weight } => path.throughput *= weight,
                        Flight::Scatter { t, weight } => {
                            path.throughput *= weight;
                            if depth == self.params.max_depth {
                                continue;
                            }
                            let x = Vec3::from(ray.origin) + Vec3::from(ray.dir) * t;
                            let wo = -Vec3::from(ray.dir);
                            // Light sampling through the medium, weighted against phase sampling.
                            let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
                            if let Some(l) = em.sample_direct(x, u_pick, u_pos) {
                                let f = med.phase(wo, l.wi);
                                let w = if l.pdf.is_finite() {
                                    power_heuristic(l.pdf, f)
                                } else {
                                    1.0
                                };
                                shadow.push(super::pipeline::shadow_ray(
                                    x,
                                    l.wi,
                                    x + l.wi * l.distance,
                                ));
                                shadow_gain.push((
                                    path.pixel,
                                    path.throughput
                                        * f
                                        * l.weight
                                        * w
                                        * med.transmittance(l.distance),
                                ));
                            }
                            let (wi, pdf) = med.sample_phase(wo, path.rng.next_2d());
                            path.bsdf_pdf = Some(pdf);
                            if !self.roulette(&mut path.throughput, &mut path.rng, depth, spp) {
                                continue;
                            }
                            path.prev = x;
                            next_rays.push(super::tracer::Ray {
                                origin: x.to_array(),
                                tmin: 0.0,
                                dir: wi.to_array(),
                                tmax: f32::INFINITY,
                            });
                            next_paths.push(path);
                            continue;
                        }
                    }
                }
                if !hit.is_hit() {
                    continue;
                }
                let m = &self.scene.materials[hit.material as usize];
                let wo_world = -Vec3::from(ray.dir);
                let p = Vec3::from(hit.position);
                let ng = Vec3::from(hit.geometric_normal);
                // Emission, weighted against light sampling after a non-specular bounce.
                let cos_l = ng.dot(wo_world);
                if cos_l > 0.0 && m.emission != Vec3::ZERO {
                    let w = match path.bsdf_pdf {
                        None => 1.0,
                        Some(pdf_b) => {
                            let pdf_l = em.area_pdf_for_radiance(m.emission)
                                * (p - path.prev).length_squared()
                                / cos_l;
                            power_heuristic(pdf_b, pdf_l)
                        }
                    };
                    out.push((path.pixel, path.throughput * m.emission * w));
                }
                if depth == self.params.max_depth {
                    continue;
                }
                let frame = super::pipeline::shading_frame(&m.bsdf, hit, wo_world);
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
                            shadow.push(super::pipeline::shadow_ray(p, ng, p + l.wi * l.distance));
                            shadow_gain.push((
                                path.pixel,
                                path.throughput
                                    * f
                                    * wi.z.abs()
                                    * l.weight
                                    * w
                                    * transmit(l.distance),
                            ));
                        }
                    }
                }
                let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
                let Some(s) = m.bsdf.sample(wo, u, uc, Transport::Radiance) else {
                    continue;
                };
                path.throughput *= s.weight;
                path.bsdf_pdf = (!s.specular).then_some(s.pdf);
                if !self.roulette(&mut path.throughput, &mut path.rng, depth, spp) {
                    continue;
                }
                path.prev = p;
                let wi_world = frame.to_world(s.wi);
                path.medium = self.media.after_surface(
                    path.medium,
                    hit.material,
                    ng,
                    Vec3::from(ray.dir),
                    wi_world,
                );
                next_rays.push(super::pipeline::offset_ray(p, ng, wi_world, f32::INFINITY));
                next_paths.push(path);
            }
            let mut blocked = vec![false; shadow.len()];
            if !shadow.is_empty() {
                self.scene
                    .tracer
                    .occluded(&shadow, &mut blocked)
                    .map_err(RenderError::Trace)?;
            }
            out.extend(
                shadow_gain
                    .into_iter()
                    .zip(blocked)
                    .filter(|(_, b)| !b)
                    .map(|(g, _)| g),
            );
            rays = next_rays;
            paths = next_paths;
        }
        Ok(out)
    }

    /// Russian roulette after `rr_depth` bounces; false when the path ends. It plays on the
    /// path's own throughput, not on its share of the pixel (`1 / spp`), which would kill
    /// almost every path and leave rare fireflies.
    fn roulette(&self, throughput: &mut Vec3, rng: &mut Rng, depth: u32, spp: usize) -> bool {
        if depth + 1 < self.params.rr_depth {
            return true;
        }
        let survive = (throughput.max_element() * spp as f32).min(1.0) * 0.95;
        if rng.next_f32() >= survive {
            return false;
        }
        *throughput /= survive;
        true
    }
}
