//! The bidirectional photon pipeline, one phase at a time (architecture page, "Render
//! pipeline"):
//!
//! 1. Camera pass: jittered rays per pixel follow specular bounces. Emission seen directly or
//!    through specular chains counts. At the first non-specular vertex, next-event estimation
//!    adds direct light and a camera photon is stored. Its radius is `radius_scale` pixel
//!    footprints at the path's length, shrunk from phase to phase as `k^((alpha - 1) / 2)`
//!    (Knaus and Zwicker 2011).
//! 2. Store build over the photons' positions and radii.
//! 3. Light pass: paths from the emitters (power-proportional choice, cosine emission). At every
//!    non-specular vertex after the first scattering (the first hit is direct light, already
//!    counted), every camera photon whose sphere contains the hit receives
//!    `throughput * f(wo, wi) * flux / (pi r^2)`. A photon gathers only light that lands on
//!    its side of the surface: the light hit's normal, turned towards where the light came
//!    from, must face the same way as the photon's normal, turned towards the camera. Light
//!    therefore does not leak through a thin wall into the room behind it. Paths continue by
//!    BSDF sampling with Russian roulette; specular vertices are passed through, so caustics
//!    count.
//! 4. Film: the phase image is the camera pass's direct light plus the gathered light over the
//!    number of light paths; the image after k phases is their mean.
//!
//! On the tests' small room and glass-ball scenes, the photon image converges to the path
//! tracer's: the mean away from the light agrees within about 2%, the open floor by the ball
//! within 2%, and the caustic under the ball within 7%.
//!
//! Rays go to the [`Tracer`] in batches (one per chunk of pixels or light paths, per bounce),
//! from rayon's worker threads. Every random number comes from a stream keyed by (seed, phase,
//! pixel or path), and every chunk accumulates into its own buffer, merged in chunk order. The
//! image is therefore the same for any thread count, up to floating-point summation order.

use super::bsdf::{Bsdf, Transport};
use super::camera::Camera;
use super::capture::PhaseCapture;
use super::emitters::EmitterSet;
use super::film::{accumulate, primary_ray, Film, PixelGain};
use super::medium::{Flight, Media};
use super::rng::Rng;
use super::sampling::Frame;
use super::tracer::{Hit, Ray, TraceError, Tracer};
use crate::geom::Segment;
use crate::store::{build_store, BuildError, PhotonStore, StoreParams};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use std::sync::Arc;
use std::time::Instant;

/// A surface material: how it scatters and what it emits (on the side its winding faces).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub bsdf: Bsdf,
    pub emission: Vec3,
}

pub struct Scene<'a> {
    pub camera: Camera,
    pub materials: Vec<Material>,
    pub emitters: EmitterSet,
    pub tracer: &'a dyn Tracer,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderParams {
    pub store: StoreParams,
    pub samples_per_pixel: u32,
    pub light_paths: u32,
    /// Most bounces of a camera or light path.
    pub max_depth: u32,
    /// Russian roulette starts after this many bounces of a light path.
    pub rr_depth: u32,
    /// Initial radius in pixel footprints.
    pub radius_scale: f32,
    /// Progressive radius exponent (Knaus and Zwicker); 2/3 by default.
    pub alpha: f32,
    pub seed: u64,
    /// Worker threads of the renderer; 0 uses rayon's global pool. The image does not depend on
    /// it (up to floating-point summation order).
    pub threads: u32,
    /// How camera photon radii are set (see [`RadiusPolicy`]).
    pub radius_policy: RadiusPolicy,
    /// The paper's parallel option: one store per material, built in parallel largest first; a
    /// light hit gathers only from the store of the material it landed on.
    pub group_by_material: bool,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            store: StoreParams::default(),
            samples_per_pixel: 1,
            light_paths: 100_000,
            max_depth: 16,
            rr_depth: 3,
            radius_scale: 2.0,
            alpha: 2.0 / 3.0,
            seed: 1,
            threads: 0,
            radius_policy: RadiusPolicy::Footprint,
            group_by_material: false,
        }
    }
}

/// How a camera photon's radius is chosen. Both are shrunk from phase to phase the same way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RadiusPolicy {
    /// `radius_scale` pixel footprints at the photon's path length from the camera.
    Footprint,
    /// The paper's recomputation from the local density, done here once the footprint radii
    /// are known. With `n` the number of photons whose footprint spheres contain the photon,
    /// and `k = pi * radius_scale^2 * samples_per_pixel` the count a surface facing the camera
    /// would give, the radius becomes `r * sqrt(k / max(n, 1))`, clamped to `[r / 2, 2 r]`:
    /// larger where photons are sparse (grazing or distant surfaces), smaller where they
    /// crowd.
    Density,
}

#[derive(Debug)]
pub enum RenderError {
    Trace(TraceError),
    Store(BuildError),
}

/// A camera photon: a non-specular camera-path vertex with its integration sphere.
#[derive(Clone, Copy, Debug)]
struct CameraPhoton {
    position: Vec3,
    material: u32,
    /// Shading frame, its normal turned towards the camera side.
    frame: Frame,
    wo: Vec3,
    bsdf: Bsdf,
    pixel: u32,
    throughput: Vec3,
    radius: f32,
}

/// What a gather reads of a camera photon, in 32 bytes (two per cache line), so that the
/// light pass reads the big [`CameraPhoton`] only for non-diffuse photons.
#[derive(Clone, Copy)]
struct GatherPhoton {
    /// The shading frame's normal.
    n: Vec3,
    pixel: u32,
    /// Diffuse: `throughput * albedo / pi / (pi r^2)`, the whole response to unit flux.
    weight: Vec3,
    /// `DIFFUSE_ABOVE`, `DIFFUSE_BELOW` (the camera's direction above or below `n`), or `OTHER`.
    kind: u32,
}

const DIFFUSE_ABOVE: u32 = 0;
const DIFFUSE_BELOW: u32 = 1;
const OTHER: u32 = 2;

impl GatherPhoton {
    fn new(c: &CameraPhoton) -> GatherPhoton {
        let (weight, kind) = match c.bsdf {
            Bsdf::Diffuse { albedo } if c.wo.z != 0.0 => (
                c.throughput * (albedo * (1.0 / PI)) * (1.0 / (PI * c.radius * c.radius)),
                if c.wo.z > 0.0 {
                    DIFFUSE_ABOVE
                } else {
                    DIFFUSE_BELOW
                },
            ),
            _ => (Vec3::ZERO, OTHER),
        };
        GatherPhoton {
            n: c.frame.n,
            pixel: c.pixel,
            weight,
            kind,
        }
    }
}

/// The phase's photon store, or one store per material (`group_by_material`).
struct PhotonMap {
    stores: Vec<Box<dyn PhotonStore>>,
    /// Per store, the global index of each of its photons (grouped maps only).
    members: Vec<Vec<u32>>,
    /// Per material, its store (grouped maps only; `u32::MAX` for none).
    by_material: Vec<u32>,
}

impl PhotonMap {
    fn build(
        photons: &[CameraPhoton],
        params: &StoreParams,
        materials: usize,
        grouped: bool,
    ) -> Result<PhotonMap, RenderError> {
        let store_of = |idx: &[u32]| {
            let centers: Vec<[f32; 3]> = idx
                .iter()
                .map(|&i| photons[i as usize].position.to_array())
                .collect();
            let radii: Vec<f32> = idx.iter().map(|&i| photons[i as usize].radius).collect();
            build_store(&centers, &radii, params).map_err(RenderError::Store)
        };
        if !grouped {
            let all: Vec<u32> = (0..photons.len() as u32).collect();
            return Ok(PhotonMap {
                stores: vec![store_of(&all)?],
                members: Vec::new(),
                by_material: Vec::new(),
            });
        }
        let mut groups: Vec<(u32, Vec<u32>)> =
            (0..materials as u32).map(|m| (m, Vec::new())).collect();
        for (i, p) in photons.iter().enumerate() {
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
    fn query(&self, material: u32, p: Vec3, found: &mut Vec<u32>, local: &mut Vec<u32>) {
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
    fn stats(&self) -> crate::store::StoreStats {
        self.stores.first().map(|s| s.stats()).unwrap_or_default()
    }
}

/// What one chunk of the camera pass produces.
#[derive(Default)]
struct CameraChunk {
    direct: Vec<PixelGain>,
    photons: Vec<CameraPhoton>,
    volume: Vec<VolumePhoton>,
    times: StageTimes,
}

/// A camera photon in a medium: where a camera path scattered, with its weight (which holds
/// `sigma_s T / pdf` of the flight) and the direction back along the path.
#[derive(Clone, Copy, Debug)]
struct VolumePhoton {
    position: Vec3,
    wo: Vec3,
    medium: u32,
    pixel: u32,
    throughput: Vec3,
    radius: f32,
}

/// What the camera pass gives: direct light per pixel, surface photons, volume photons.
type CameraPass = (Vec<Vec3>, Vec<CameraPhoton>, Vec<VolumePhoton>);

/// A light path segment in a medium that gathers from the volume photons it passes.
struct Beam {
    origin: Vec3,
    dir: Vec3,
    t_end: f32,
    medium: u32,
    flux: Vec3,
}

/// The phase's volume photons and their store (absent when there are none).
struct Volume {
    photons: Vec<VolumePhoton>,
    store: Option<Box<dyn PhotonStore>>,
    /// A sphere holding every volume photon's ball: beams end where they leave it.
    center: Vec3,
    reach: f32,
}

impl Volume {
    fn new(photons: Vec<VolumePhoton>, params: &StoreParams) -> Result<Volume, RenderError> {
        if photons.is_empty() {
            return Ok(Volume {
                photons,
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
            center: (lo + hi) * 0.5,
            reach: (hi - lo).length() * 0.5 + r_max,
        })
    }

    /// How far a beam from `o` can go and still meet a volume photon.
    fn beam_end(&self, o: Vec3, t_end: f32) -> f32 {
        t_end.min((o - self.center).length() + self.reach)
    }
}

/// CPU seconds per stage, in the paper's Table 1 categories, summed over the worker threads
/// (store build: wall time of the parallel build).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Store queries of the light pass.
    pub photon_search: f64,
    /// The light pass apart from search, geometry and luminance: emission, scattering, bookkeeping.
    pub photon_tracing: f64,
    pub store_build: f64,
    /// Time inside the tracer's calls, both passes.
    pub geometry: f64,
    /// BSDF evaluation and accumulation: gathers and next-event estimation.
    pub luminance: f64,
    /// The camera pass apart from geometry and luminance.
    pub camera_pass: f64,
}

impl std::ops::AddAssign for StageTimes {
    fn add_assign(&mut self, o: StageTimes) {
        self.photon_search += o.photon_search;
        self.photon_tracing += o.photon_tracing;
        self.store_build += o.store_build;
        self.geometry += o.geometry;
        self.luminance += o.luminance;
        self.camera_pass += o.camera_pass;
    }
}

/// What the renderer did, summed over its phases.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    pub phases: u32,
    pub camera_photons: u64,
    /// Camera photons in media (not included in `camera_photons`).
    pub volume_photons: u64,
    pub light_paths: u64,
    /// Photon contributions added by the light pass.
    pub gathers: u64,
    pub times: StageTimes,
    /// The last phase's store.
    pub store: crate::store::StoreStats,
}

/// Light paths per chunk: one batch of rays per bounce.
const CHUNK: usize = 1024;

pub struct Renderer<'a> {
    scene: Scene<'a>,
    params: RenderParams,
    film: Film,
    stats: RenderStats,
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Whether phases keep their store workload, and the last phase's when they do.
    capture: bool,
    captured: Option<PhaseCapture>,
    /// The last captured phase's volume photons and beams.
    captured_volume: Option<PhaseCapture>,
    media: Media,
}

/// Runs `f` in `pool`, or in rayon's global pool for none.
pub(crate) fn in_pool<R: Send>(
    pool: Option<Arc<rayon::ThreadPool>>,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// Adds the seconds `f` takes to `seconds`.
fn timed<R>(seconds: &mut f64, f: impl FnOnce() -> R) -> R {
    let t = Instant::now();
    let r = f();
    *seconds += t.elapsed().as_secs_f64();
    r
}

/// A pool of `threads` workers, or none for rayon's global pool.
pub(crate) fn worker_pool(threads: u32) -> Option<Arc<rayon::ThreadPool>> {
    (threads > 0)
        .then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads as usize)
                .build()
                .ok()
                .map(Arc::new)
        })
        .flatten()
}

impl<'a> Renderer<'a> {
    pub fn new(scene: Scene<'a>, params: RenderParams) -> Renderer<'a> {
        let film = Film::new(&scene.camera);
        let pool = worker_pool(params.threads);
        Renderer {
            scene,
            params,
            film,
            stats: RenderStats::default(),
            pool,
            capture: false,
            captured: None,
            captured_volume: None,
            media: Media::default(),
        }
    }

    /// Counts and stage times over the phases so far.
    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    pub fn phases(&self) -> u32 {
        self.film.frames()
    }

    /// The scene's media, for the phases to come: camera paths scatter in them into volume
    /// photons, and light paths gather from those along their segments (paths start in the
    /// ambient medium).
    pub fn set_media(&mut self, media: Media) {
        self.media = media;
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
        in_pool(self.pool.clone(), || self.phase(phase))
    }

    fn phase(&mut self, phase: u64) -> Result<(), RenderError> {
        let mut times = StageTimes::default();
        let (direct, photons, volume_photons) = self.camera_pass(phase, &mut times)?;
        let mut photons = photons;
        if self.params.radius_policy == RadiusPolicy::Density {
            let t = Instant::now();
            self.adapt_radii(&mut photons)?;
            times.store_build += t.elapsed().as_secs_f64();
        }
        let t = Instant::now();
        let map = PhotonMap::build(
            &photons,
            &self.params.store,
            self.scene.materials.len(),
            self.params.group_by_material,
        )?;
        let volume = Volume::new(volume_photons, &self.params.store)?;
        times.store_build += t.elapsed().as_secs_f64();
        let (gathered, gathers, queries) =
            self.light_pass(phase, &photons, &map, &volume, &mut times)?;
        if let Some(mut q) = queries {
            q.centers = photons.iter().map(|p| p.position.to_array()).collect();
            q.radii = photons.iter().map(|p| p.radius).collect();
            self.captured_volume = (!volume.photons.is_empty()).then(|| PhaseCapture {
                centers: volume
                    .photons
                    .iter()
                    .map(|p| p.position.to_array())
                    .collect(),
                radii: volume.photons.iter().map(|p| p.radius).collect(),
                points: Vec::new(),
                segments: std::mem::take(&mut q.beams),
                beams: Vec::new(),
            });
            self.captured = Some(q);
        }
        self.stats.phases += 1;
        self.stats.camera_photons += photons.len() as u64;
        self.stats.volume_photons += volume.photons.len() as u64;
        self.stats.light_paths += self.params.light_paths as u64;
        self.stats.gathers += gathers;
        self.stats.times += times;
        self.stats.store = map.stats();
        let n = self.params.light_paths.max(1) as f32;
        let frame: Vec<Vec3> = direct
            .iter()
            .zip(&gathered)
            .map(|(d, g)| *d + *g / n)
            .collect();
        self.film.add_frame(&frame);
        Ok(())
    }

    /// The tracer's intersect, timed as geometry.
    fn intersect(
        &self,
        rays: &[Ray],
        hits: &mut [Hit],
        times: &mut StageTimes,
    ) -> Result<(), RenderError> {
        timed(&mut times.geometry, || {
            self.scene.tracer.intersect(rays, hits)
        })
        .map_err(RenderError::Trace)
    }

    /// The tracer's occluded, timed as geometry.
    fn occluded(
        &self,
        rays: &[Ray],
        blocked: &mut [bool],
        times: &mut StageTimes,
    ) -> Result<(), RenderError> {
        timed(&mut times.geometry, || {
            self.scene.tracer.occluded(rays, blocked)
        })
        .map_err(RenderError::Trace)
    }

    /// [`RadiusPolicy::Density`]: rescales every radius by the local photon density.
    fn adapt_radii(&self, photons: &mut [CameraPhoton]) -> Result<(), RenderError> {
        let centers: Vec<[f32; 3]> = photons.iter().map(|p| p.position.to_array()).collect();
        let radii: Vec<f32> = photons.iter().map(|p| p.radius).collect();
        let store =
            build_store(&centers, &radii, &self.params.store).map_err(RenderError::Store)?;
        let k = PI
            * self.params.radius_scale
            * self.params.radius_scale
            * self.params.samples_per_pixel.max(1) as f32;
        let counts: Vec<usize> = centers
            .par_iter()
            .map_init(Vec::new, |found, c| {
                found.clear();
                store.query_point(Vec3::from(*c), found);
                found.len()
            })
            .collect();
        for (p, n) in photons.iter_mut().zip(counts) {
            p.radius *= (k / n.max(1) as f32).sqrt().clamp(0.5, 2.0);
        }
        Ok(())
    }

    fn material(&self, hit: &Hit) -> &Material {
        &self.scene.materials[hit.material as usize]
    }

    /// Direct light per pixel, the surface camera photons, and the volume ones.
    fn camera_pass(&self, phase: u64, times: &mut StageTimes) -> Result<CameraPass, RenderError> {
        let cam = &self.scene.camera;
        let pixels = (cam.width * cam.height) as usize;
        let spp = self.params.samples_per_pixel.max(1) as usize;
        let shrink = (phase as f32).powf((self.params.alpha - 1.0) / 2.0);
        let chunks: Vec<CameraChunk> = (0..pixels * spp)
            .into_par_iter()
            .chunks(CHUNK)
            .map(|items| -> Result<_, RenderError> {
                let mut out = CameraChunk::default();
                let start = Instant::now();
                self.trace_camera_chunk(phase, &items, spp, shrink, &mut out)?;
                out.times.camera_pass =
                    start.elapsed().as_secs_f64() - out.times.geometry - out.times.luminance;
                Ok(out)
            })
            .collect::<Result<_, _>>()?;
        let image = accumulate(pixels, chunks.iter().map(|c| c.direct.as_slice()));
        for c in &chunks {
            *times += c.times;
        }
        let mut photons = Vec::new();
        let mut volume = Vec::new();
        for c in chunks {
            photons.extend(c.photons);
            volume.extend(c.volume);
        }
        Ok((image, photons, volume))
    }

    fn trace_camera_chunk(
        &self,
        phase: u64,
        items: &[usize],
        spp: usize,
        shrink: f32,
        out: &mut CameraChunk,
    ) -> Result<(), RenderError> {
        let CameraChunk {
            direct,
            photons,
            volume,
            times,
        } = out;
        struct Path {
            pixel: u32,
            rng: Rng,
            throughput: Vec3,
            length: f32,
            medium: Option<u32>,
        }
        let cam = &self.scene.camera;
        let mut paths: Vec<Path> = Vec::with_capacity(items.len());
        let mut rays: Vec<Ray> = Vec::with_capacity(items.len());
        for &item in items {
            let mut rng = Rng::for_item(self.params.seed, phase, item as u64);
            let (pixel, ray) = primary_ray(cam, item, spp, &mut rng);
            rays.push(ray);
            paths.push(Path {
                pixel,
                rng,
                throughput: Vec3::splat(1.0 / spp as f32),
                length: 0.0,
                medium: self.media.ambient,
            });
        }
        let mut hits = vec![Hit::MISS; rays.len()];
        let mut shadow: Vec<Ray> = Vec::new();
        let mut shadow_gain: Vec<PixelGain> = Vec::new();
        for depth in 0..=self.params.max_depth {
            if rays.is_empty() {
                break;
            }
            hits.resize(rays.len(), Hit::MISS);
            self.intersect(&rays, &mut hits, times)?;
            let mut next_rays = Vec::new();
            let mut next_paths = Vec::new();
            for ((ray, hit), mut path) in rays.iter().zip(&hits).zip(paths.drain(..)) {
                // In a medium: the path scatters into a volume photon, or passes attenuated.
                let medium = self.media.get(path.medium).copied();
                if let Some(med) = medium {
                    let t_end = if hit.is_hit() { hit.t } else { f32::INFINITY };
                    match med.sample_flight(t_end, path.rng.next_f32()) {
                        Flight::Pass { weight } => path.throughput *= weight,
                        Flight::Scatter { t, weight } => {
                            path.throughput *= weight;
                            let x = Vec3::from(ray.origin) + Vec3::from(ray.dir) * t;
                            let wo = -Vec3::from(ray.dir);
                            path.length += t;
                            // Single scattering by next-event estimation, through the medium.
                            let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
                            let t0 = Instant::now();
                            if let Some(l) = self.scene.emitters.sample_direct(x, u_pick, u_pos) {
                                let f = med.phase(wo, l.wi);
                                shadow.push(shadow_ray(x, l.wi, x + l.wi * l.distance));
                                shadow_gain.push((
                                    path.pixel,
                                    path.throughput * f * l.weight * med.transmittance(l.distance),
                                ));
                            }
                            times.luminance += t0.elapsed().as_secs_f64();
                            volume.push(VolumePhoton {
                                position: x,
                                wo,
                                medium: path.medium.unwrap_or(0),
                                pixel: path.pixel,
                                throughput: path.throughput,
                                radius: (self.params.radius_scale
                                    * self.scene.camera.footprint(path.length)
                                    * shrink)
                                    .max(1e-30),
                            });
                            continue;
                        }
                    }
                }
                if !hit.is_hit() {
                    continue;
                }
                let m = self.material(hit);
                let wo_world = -Vec3::from(ray.dir);
                let p = Vec3::from(hit.position);
                let ng = Vec3::from(hit.geometric_normal);
                path.length += hit.t;
                // Emission seen directly or through specular bounces.
                if ng.dot(wo_world) > 0.0 {
                    direct.push((path.pixel, path.throughput * m.emission));
                }
                let frame = shading_frame(&m.bsdf, hit, wo_world);
                let wo = frame.to_local(wo_world);
                if m.bsdf.is_specular() {
                    if depth == self.params.max_depth {
                        continue;
                    }
                    let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
                    if let Some(s) = m.bsdf.sample(wo, u, uc, Transport::Radiance) {
                        let wi = frame.to_world(s.wi);
                        path.throughput *= s.weight;
                        path.medium = self.media.after_surface(
                            path.medium,
                            hit.material,
                            ng,
                            Vec3::from(ray.dir),
                            wi,
                        );
                        next_rays.push(offset_ray(p, ng, wi, f32::INFINITY));
                        next_paths.push(path);
                    }
                    continue;
                }
                // Next-event estimation of direct light.
                let (u_pick, u_pos) = (path.rng.next_f32(), path.rng.next_2d());
                let t = Instant::now();
                if let Some(l) = self.scene.emitters.sample_direct(p, u_pick, u_pos) {
                    let wi = frame.to_local(l.wi);
                    let f = m.bsdf.eval(wo, wi);
                    if f != Vec3::ZERO {
                        let tr = medium.map_or(Vec3::ONE, |m| m.transmittance(l.distance));
                        shadow.push(shadow_ray(p, ng, p + l.wi * l.distance));
                        shadow_gain
                            .push((path.pixel, path.throughput * f * wi.z.abs() * l.weight * tr));
                    }
                }
                times.luminance += t.elapsed().as_secs_f64();
                photons.push(CameraPhoton {
                    position: p,
                    material: hit.material,
                    frame,
                    wo,
                    bsdf: m.bsdf,
                    pixel: path.pixel,
                    throughput: path.throughput,
                    radius: (self.params.radius_scale
                        * self.scene.camera.footprint(path.length)
                        * shrink)
                        .max(1e-30),
                });
            }
            rays = next_rays;
            paths = next_paths;
        }
        let mut blocked = vec![false; shadow.len()];
        if !shadow.is_empty() {
            self.occluded(&shadow, &mut blocked, times)?;
        }
        direct.extend(
            shadow_gain
                .into_iter()
                .zip(blocked)
                .filter(|(_, b)| !b)
                .map(|(g, _)| g),
        );
        Ok(())
    }

    /// Gathered light per pixel (to be divided by the number of light paths), the number of
    /// photon contributions, and (with capture on) the queries made.
    fn light_pass(
        &self,
        phase: u64,
        photons: &[CameraPhoton],
        store: &PhotonMap,
        volume: &Volume,
        times: &mut StageTimes,
    ) -> Result<(Vec<Vec3>, u64, Option<PhaseCapture>), RenderError> {
        let t = Instant::now();
        let compact: Vec<GatherPhoton> = photons.par_iter().map(GatherPhoton::new).collect();
        times.luminance += t.elapsed().as_secs_f64();
        let compact = &compact[..];
        let n = self.params.light_paths as usize;
        type Chunk = (Vec<PixelGain>, StageTimes, Option<PhaseCapture>);
        let mut chunks: Vec<Chunk> = (0..n)
            .into_par_iter()
            .chunks(CHUNK)
            .map(|items| -> Result<_, RenderError> {
                let (mut out, mut t) = (Vec::new(), StageTimes::default());
                let mut queries = self.capture.then(PhaseCapture::default);
                let start = Instant::now();
                self.trace_light_chunk(
                    phase,
                    &items,
                    (photons, compact, volume),
                    store,
                    &mut out,
                    &mut t,
                    &mut queries,
                )?;
                t.photon_tracing =
                    start.elapsed().as_secs_f64() - t.geometry - t.photon_search - t.luminance;
                Ok((out, t, queries))
            })
            .collect::<Result<_, _>>()?;
        for c in &chunks {
            *times += c.1;
        }
        let gathers = chunks.iter().map(|c| c.0.len() as u64).sum();
        let mut queries = self.capture.then(PhaseCapture::default);
        if let Some(all) = queries.as_mut() {
            for c in &mut chunks {
                all.extend_queries(c.2.take().unwrap_or_default());
            }
        }
        Ok((
            accumulate(self.film.pixels(), chunks.iter().map(|c| c.0.as_slice())),
            gathers,
            queries,
        ))
    }

    #[allow(clippy::too_many_arguments)] // the chunk's inputs and its three outputs
    fn trace_light_chunk(
        &self,
        phase: u64,
        items: &[usize],
        (photons, compact, volume): (&[CameraPhoton], &[GatherPhoton], &Volume),
        store: &PhotonMap,
        out: &mut Vec<(u32, Vec3)>,
        times: &mut StageTimes,
        queries: &mut Option<PhaseCapture>,
    ) -> Result<(), RenderError> {
        struct Path {
            rng: Rng,
            flux: Vec3,
            /// The flux the path started with, the scale of its Russian roulette.
            start: f32,
            medium: Option<u32>,
        }
        // Light paths use streams after the camera pass's (one per path).
        let base = u64::MAX / 2;
        let mut paths = Vec::with_capacity(items.len());
        let mut rays = Vec::with_capacity(items.len());
        for &item in items {
            let mut rng = Rng::for_item(self.params.seed, phase, base + item as u64);
            let e =
                self.scene
                    .emitters
                    .sample_emission(rng.next_f32(), rng.next_2d(), rng.next_2d());
            let ray = match e.normal {
                Some(n) => offset_ray(e.position, n, e.dir, f32::INFINITY),
                None => Ray {
                    origin: e.position.to_array(),
                    tmin: 0.0,
                    dir: e.dir.to_array(),
                    tmax: f32::INFINITY,
                },
            };
            rays.push(ray);
            paths.push(Path {
                rng,
                flux: e.flux,
                start: e.flux.max_element().max(f32::MIN_POSITIVE),
                medium: self.media.ambient,
            });
        }
        let mut hits = vec![Hit::MISS; rays.len()];
        /// A light hit that gathers from the camera photons around it.
        struct Gather {
            material: u32,
            p: Vec3,
            lit_side: Vec3,
            wi: Vec3,
            flux: Vec3,
        }
        let mut pending: Vec<Gather> = Vec::new();
        let mut beams: Vec<Beam> = Vec::new();
        let mut beam_hits = Vec::new();
        let mut beam_ends = Vec::new();
        let mut found = Vec::new();
        let mut ends = Vec::new();
        let mut local = Vec::new();
        for depth in 0..self.params.max_depth {
            if rays.is_empty() {
                break;
            }
            hits.resize(rays.len(), Hit::MISS);
            self.intersect(&rays, &mut hits, times)?;
            let mut next_rays = Vec::new();
            let mut next_paths = Vec::new();
            for ((ray, hit), mut path) in rays.iter().zip(&hits).zip(paths.drain(..)) {
                let medium = self.media.get(path.medium).copied();
                if let Some(med) = medium {
                    let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
                    let t_end = if hit.is_hit() { hit.t } else { f32::INFINITY };
                    // After a first scattering (single scattering is the camera pass's light
                    // sampling), the whole segment gathers from the volume photons it passes.
                    if depth > 0 && volume.store.is_some() && med.scatters() {
                        let beam_end = volume.beam_end(o, t_end);
                        if let Some(q) = queries.as_mut() {
                            q.beams.push(Segment::new(o, d, 0.0, beam_end));
                        }
                        beams.push(Beam {
                            origin: o,
                            dir: d,
                            t_end: beam_end,
                            medium: path.medium.unwrap_or(0),
                            flux: path.flux,
                        });
                    }
                    match med.sample_flight(t_end, path.rng.next_f32()) {
                        Flight::Pass { weight } => path.flux *= weight,
                        Flight::Scatter { t, weight } => {
                            path.flux *= weight;
                            if depth + 1 == self.params.max_depth {
                                continue;
                            }
                            let (wi, _) = med.sample_phase(-d, path.rng.next_2d());
                            if !self.survives(&mut path.flux, path.start, &mut path.rng, depth) {
                                continue;
                            }
                            next_rays.push(Ray {
                                origin: (o + d * t).to_array(),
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
                let m = self.material(hit);
                let wi_world = -Vec3::from(ray.dir);
                let p = Vec3::from(hit.position);
                let ng = Vec3::from(hit.geometric_normal);
                if let Some(q) = queries.as_mut() {
                    let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
                    q.segments.push(Segment::new(o, d, ray.tmin, hit.t));
                    if !m.bsdf.is_specular() && depth > 0 {
                        q.points.push(p.to_array());
                    }
                }
                if !m.bsdf.is_specular() && depth > 0 {
                    // The light's side of this surface.
                    let lit_side = if ng.dot(wi_world) > 0.0 { ng } else { -ng };
                    pending.push(Gather {
                        material: hit.material,
                        p,
                        lit_side,
                        wi: wi_world,
                        flux: path.flux,
                    });
                }
                if depth + 1 == self.params.max_depth {
                    continue;
                }
                let frame = shading_frame(&m.bsdf, hit, wi_world);
                let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
                let Some(s) = m
                    .bsdf
                    .sample(frame.to_local(wi_world), u, uc, Transport::Importance)
                else {
                    continue;
                };
                path.flux *= s.weight;
                if !self.survives(&mut path.flux, path.start, &mut path.rng, depth) {
                    continue;
                }
                let wi = frame.to_world(s.wi);
                path.medium = self.media.after_surface(
                    path.medium,
                    hit.material,
                    ng,
                    Vec3::from(ray.dir),
                    wi,
                );
                next_rays.push(offset_ray(p, ng, wi, f32::INFINITY));
                next_paths.push(path);
            }
            // This bounce's gathers as two batches (search, then luminance), timed once each.
            let t0 = Instant::now();
            found.clear();
            ends.clear();
            for g in &pending {
                store.query(g.material, g.p, &mut found, &mut local);
                ends.push(found.len());
            }
            let t1 = Instant::now();
            let mut start = 0;
            for (g, &end) in pending.iter().zip(&ends) {
                for &id in &found[start..end] {
                    let c = &compact[id as usize];
                    if c.n.dot(g.lit_side) <= 0.0 {
                        continue;
                    }
                    // Diffuse: the response is constant where `wo.z * wi.z > 0`.
                    let cos_i = c.n.dot(g.wi);
                    match c.kind {
                        DIFFUSE_ABOVE if cos_i > 0.0 => out.push((c.pixel, c.weight * g.flux)),
                        DIFFUSE_BELOW if cos_i < 0.0 => out.push((c.pixel, c.weight * g.flux)),
                        OTHER => {
                            let p = &photons[id as usize];
                            let f = p.bsdf.eval(p.wo, p.frame.to_local(g.wi));
                            let kernel = 1.0 / (PI * p.radius * p.radius);
                            out.push((p.pixel, p.throughput * f * g.flux * kernel));
                        }
                        _ => {}
                    }
                }
                start = end;
            }
            times.photon_search += (t1 - t0).as_secs_f64();
            times.luminance += t1.elapsed().as_secs_f64();
            pending.clear();
            if let Some(vstore) = &volume.store {
                self.gather_beams(
                    &beams,
                    vstore.as_ref(),
                    volume,
                    &mut beam_hits,
                    &mut beam_ends,
                    out,
                    times,
                );
            }
            beams.clear();
            rays = next_rays;
            paths = next_paths;
        }
        Ok(())
    }
}

impl Renderer<'_> {
    /// Russian roulette of a light path after `rr_depth` bounces, relative to its start flux;
    /// false when the path ends.
    fn survives(&self, flux: &mut Vec3, start: f32, rng: &mut Rng, depth: u32) -> bool {
        if depth + 1 < self.params.rr_depth {
            return true;
        }
        let survive = (flux.max_element() / start).min(1.0) * 0.95;
        if rng.next_f32() >= survive {
            return false;
        }
        *flux /= survive;
        true
    }

    /// The point-beam estimate (Jarosz et al. 2011) of the light segments `beams` at the
    /// volume photons they pass: a photon whose closest approach to the beam lies on it within
    /// its radius gets `T(t_c) p(wo, -d) flux / (pi r^2)`, times its own weight.
    #[allow(clippy::too_many_arguments)] // the beams, the store and photons, two scratch buffers, the outputs
    fn gather_beams(
        &self,
        beams: &[Beam],
        store: &dyn PhotonStore,
        volume: &Volume,
        found: &mut Vec<crate::geom::SegmentHit>,
        ends: &mut Vec<usize>,
        out: &mut Vec<PixelGain>,
        times: &mut StageTimes,
    ) {
        let t0 = Instant::now();
        found.clear();
        ends.clear();
        for b in beams {
            store.query_segment(&Segment::new(b.origin, b.dir, 0.0, b.t_end), found);
            ends.push(found.len());
        }
        let t1 = Instant::now();
        let mut start = 0;
        for (b, &end) in beams.iter().zip(ends.iter()) {
            let med = &self.media.media[b.medium as usize];
            for h in &found[start..end] {
                let vp = &volume.photons[h.id as usize];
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
        times.photon_search += (t1 - t0).as_secs_f64();
        times.luminance += t1.elapsed().as_secs_f64();
    }
}

/// The shading frame at a hit: for a dielectric, the surface's own orientation (its sign tells
/// entering from leaving); otherwise the normal turned towards `w` (surfaces are two-sided).
pub(crate) fn shading_frame(bsdf: &Bsdf, hit: &Hit, w: Vec3) -> Frame {
    let ns = Vec3::from(hit.shading_normal);
    let ng = Vec3::from(hit.geometric_normal);
    if matches!(bsdf, Bsdf::Dielectric { .. }) {
        return Frame::new(ns);
    }
    Frame::new(if ng.dot(w) < 0.0 { -ns } else { ns })
}

/// How far off a surface at `p` a ray starts, and how far short of a target it stops: large
/// against the rounding of hit points at that magnitude.
fn surface_eps(p: Vec3) -> f32 {
    1e-4 * (1.0 + p.abs().max_element())
}

/// A ray leaving `p` along `dir`, started just off the surface on the side it leaves to.
pub(crate) fn offset_ray(p: Vec3, ng: Vec3, dir: Vec3, tmax: f32) -> Ray {
    let side = if ng.dot(dir) >= 0.0 { ng } else { -ng };
    Ray {
        origin: (p + side * surface_eps(p)).to_array(),
        tmin: 0.0,
        dir: dir.to_array(),
        tmax,
    }
}

/// The shadow ray from the surface at `p` to the light point `q`. It starts off the surface
/// and stops short of `q` by the same kind of margin, measured from where it really starts, so
/// that neither surface occludes it.
pub(crate) fn shadow_ray(p: Vec3, ng: Vec3, q: Vec3) -> Ray {
    let to = q - p;
    let side = if ng.dot(to) >= 0.0 { ng } else { -ng };
    let origin = p + side * surface_eps(p);
    let d = q - origin;
    let len = d.length();
    Ray {
        origin: origin.to_array(),
        tmin: 0.0,
        dir: (d / len).to_array(),
        tmax: (len - surface_eps(q)).max(0.0),
    }
}
