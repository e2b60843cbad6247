//! The bidirectional photon pipeline, one phase at a time (architecture page, "Render
//! pipeline"):
//!
//! 1. [`camera_pass`]: camera paths to their first non-specular vertex, where direct light is
//!    estimated and a camera photon stored (in media: volume photons).
//! 2. Store build over the photons' centres and radii ([`photon_map`], [`beams`]).
//! 3. [`light_pass`]: paths from the emitters gather into the photons around their hits, and
//!    in media into the volume photons along their segments.
//! 4. Film: the phase image is the camera pass's direct light plus the gathered light over the
//!    number of light paths; the image after k phases is their mean.
//!
//! On the tests' small room and glass-ball scenes, the photon image converges to the path
//! tracer's: the mean away from the light agrees within about 2%, the open floor by the ball
//! within 2%, and the caustic under the ball within 7%.
//!
//! Rays go to the scene's tracer in batches (one per chunk of pixels or light paths, per
//! bounce), from rayon's worker threads. Every random number comes from a stream keyed by
//! (seed, phase, pixel or path), and every chunk accumulates into its own buffer, merged in
//! chunk order. The image is therefore the same for any thread count, up to floating-point
//! summation order.

pub(crate) mod beams;
pub(crate) mod camera_pass;
pub(crate) mod coverage;
pub(crate) mod light_pass;
pub(crate) mod photon_map;
pub(crate) mod ring_sums;
pub(crate) mod specular_samples;
pub(crate) mod surface_limits;
#[cfg(test)]
pub(crate) mod test_scenes;

use super::capture::PhaseCapture;
use super::film::Film;
use super::memory;
use super::params::{RadiusPolicy, RenderParams};
use super::scene::{InputError, Scene};
use super::stats::{timed, RenderStats, StageTimes};
use super::workers::{run_phase, threads, worker_pool, ProgressFn};
use super::RenderError;
use beams::Volume;
use camera_pass::camera_pass;
use glam::Vec3;
use light_pass::{light_pass, PhaseMaps};
use photon_map::{adapt_radii, PhotonMap};
use specular_samples::SpecularSamples;
use std::sync::Arc;
use std::time::Instant;
use surface_limits::{widen_interior, SurfaceLimits};

/// The photon-mapping renderer: a scene, its parameters, and the image of its phases so far.
pub struct Renderer {
    scene: Scene,
    params: RenderParams,
    film: Film,
    stats: RenderStats,
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Whether phases keep their store workload, and the last phase's when they do.
    capture: bool,
    captured: Option<PhaseCapture>,
    /// The last captured phase's volume photons and beams.
    captured_volume: Option<PhaseCapture>,
    /// Told of the work items done inside each phase; may cancel it.
    progress: Option<Arc<ProgressFn>>,
    /// Every phase's extra samples through specular surfaces, measured before the first.
    specular: Option<SpecularSamples>,
}

impl Renderer {
    /// A renderer of `scene`; refuses parameters no phase can run with
    /// ([`RenderParams::check`]).
    pub fn new(scene: Scene, mut params: RenderParams) -> Result<Renderer, InputError> {
        params.check()?;
        let scattering = scene.media.media.iter().any(|m| m.scatters());
        params.light_paths = params.light_paths_for(scene.pixels(), scattering);
        memory::check(
            scene.pixels(),
            &params,
            true,
            scattering,
            threads(params.threads),
        )?;
        Ok(Renderer {
            film: Film::new(&scene.camera)?,
            progress: None,
            pool: worker_pool(params.threads),
            scene,
            params,
            stats: RenderStats::default(),
            capture: false,
            captured: None,
            captured_volume: None,
            specular: None,
        })
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Counts and stage times over the phases so far.
    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    pub fn phases(&self) -> u32 {
        self.film.frames()
    }

    /// From now on, each phase keeps its camera photons and light-pass queries (for outside
    /// benchmarks of the store); costs memory and a little time, and changes no pixel.
    pub fn set_capture(&mut self, on: bool) {
        self.capture = on;
        if !on {
            self.captured = None;
            self.captured_volume = None;
        }
    }

    /// The workload of the last phase run with capture on.
    pub fn captured(&self) -> Option<&PhaseCapture> {
        self.captured.as_ref()
    }

    /// The volume part of the last phase run with capture on: its volume photons, and as
    /// segment queries the light path segments that gathered from them (no point queries).
    /// `None` when that phase had no volume photons.
    pub fn captured_volume(&self) -> Option<&PhaseCapture> {
        self.captured_volume.as_ref()
    }

    /// The kind of photon store each phase builds.
    pub fn store_kind(&self) -> crate::store::StoreKind {
        self.params.store.kind
    }

    /// The mean radiance of the phases so far, row by row from the top-left pixel.
    pub fn image(&self) -> Vec<Vec3> {
        self.film.image()
    }

    /// From now on, `progress(done, total)` hears inside each phase of the work items (camera
    /// samples and the extra samples through specular surfaces, then light paths) done so
    /// far, after every chunk of them, from the worker threads, one call at a time; returning
    /// true cancels the phase
    /// ([`RenderError::Cancelled`]), whose frame is then dropped. `None` removes it.
    pub fn set_progress(&mut self, progress: Option<Arc<ProgressFn>>) {
        self.progress = progress;
    }

    /// Renders one more phase and adds it to the image: the phase whose index follows the
    /// phases so far.
    pub fn run_phase(&mut self) -> Result<(), RenderError> {
        self.run_phase_index(self.film.frames() as u64 + 1)
    }

    /// Renders the phase with index `phase` (from 1) and adds it to the image. A phase's random
    /// streams and radii come from its index alone, so phases rendered by several renderers,
    /// in any order, sum to the image of running them in sequence.
    pub fn run_phase_index(&mut self, phase: u64) -> Result<(), RenderError> {
        let phase = phase.max(1);
        if self.specular.is_none() {
            let (scene, params) = (&self.scene, &self.params);
            let t = Instant::now();
            let measured = run_phase(self.pool.clone(), None, 0, || {
                SpecularSamples::measure(scene, params)
            })?;
            self.stats.times.camera_pass += t.elapsed().as_secs_f64();
            self.specular = Some(measured);
        }
        let extra = self.specular.as_ref().map_or(0, |s| s.total()) as u64;
        let spp = self.params.camera_samples_per_pixel() as u64;
        let total = self.scene.pixels() as u64 * spp + extra + self.params.light_paths as u64;
        let (pool, progress) = (self.pool.clone(), self.progress.clone());
        run_phase(pool, progress, total, || self.phase(phase))
    }

    fn phase(&mut self, phase: u64) -> Result<(), RenderError> {
        let (scene, params) = (&self.scene, &self.params);
        let mut times = StageTimes::default();
        let specular = self
            .specular
            .as_ref()
            .expect("measured before the first phase");
        let pass = camera_pass(scene, params, specular, phase, &mut times)?;
        let mut surface = pass.surface;
        if params.radius_policy == RadiusPolicy::Density {
            // Builds a store and queries it.
            timed(&mut times.store_build, || adapt_radii(&mut surface, params))?;
        }
        // Where the photons' surfaces end is camera-pass work (it reads the photons of nearby
        // pixels), not the store's: timed apart, so that the store build is the stores alone.
        let (limits, limits_seconds) =
            SurfaceLimits::of_timed(&surface, (scene.camera.width, scene.camera.height));
        widen_interior(&mut surface, &limits, params.interior_radius_scale);
        times.camera_pass += limits_seconds;
        let t = Instant::now();
        let map = PhotonMap::build(
            &surface,
            limits,
            &params.store,
            scene.materials.len(),
            params.group_by_material,
        )?;
        let volume = Volume::new(pass.volume, &params.store)?;
        times.store_build += t.elapsed().as_secs_f64();
        let maps = PhaseMaps {
            photons: &surface,
            map: &map,
            volume: &volume,
        };
        let light = light_pass(scene, params, phase, &maps, self.capture, &mut times)?;

        self.stats.phases += 1;
        self.stats.camera_photons += surface.len() as u64;
        self.stats.volume_photons += volume.photons.len() as u64;
        self.stats.light_paths += params.light_paths as u64;
        self.stats.gathers += light.gathers;
        self.stats.paths_cut += pass.cut + light.cut;
        self.stats.times += times;
        self.stats.store = map.stats();
        let n = params.light_paths.max(1) as f32;
        let frame: Vec<Vec3> = pass
            .direct
            .iter()
            .zip(&light.gathered)
            .map(|(d, g)| *d + *g / n)
            .collect();
        self.film.add_frame(&frame);
        if let Some(q) = light.queries {
            self.captured_volume = (!volume.photons.is_empty()).then(|| PhaseCapture {
                centers: volume.centers,
                radii: volume.radii,
                points: Vec::new(),
                segments: q.beams,
            });
            self.captured = Some(PhaseCapture {
                centers: surface.centers,
                radii: surface.radii,
                points: q.points,
                segments: q.segments,
            });
        }
        Ok(())
    }
}
