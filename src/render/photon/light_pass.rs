//! The light pass: paths from the emitters (power-proportional choice, cosine emission). Every
//! light ray after the path's first scattering (light before it is direct light, which the
//! camera pass counts) gathers into the camera photons around where it lands: a photon
//! receives `throughput * f(wo, wi) * flux / A` when the ray lands on a non-specular surface
//! inside the photon's disc, `A` being the area of the disc on the photon's surface (for
//! photons near an edge, measured with probe rays once the phase's hits are in:
//! [`super::coverage`]).
//!
//! A photon gathers only light that lands on its side of the surface: the light hit's normal,
//! turned towards where the light came from, must face the same way as the photon's normal,
//! turned towards the camera. Light therefore does not leak through a thin wall into the room
//! behind it. Paths continue by BSDF sampling with Russian roulette; specular vertices are
//! passed through, so caustics count. In a medium, the whole segment of a path after its
//! first scattering gathers from the volume photons it passes ([`super::beams`]).

use super::beams::{Beam, BeamScratch, Volume};
use super::camera_pass::SurfacePhotons;
use super::coverage;
use super::photon_map::{BatchScratch, GatherKind, GatherPhoton, PhotonMap};
use super::ring_sums::{PhotonGain, RingSums};
use crate::geom::Segment;
use crate::render::bsdf::Transport;
use crate::render::film::PixelGain;
use crate::render::medium::Medium;
use crate::render::params::RenderParams;
use crate::render::rays::{free_ray, offset_ray, shading_frame};
use crate::render::rng::Rng;
use crate::render::scene::Scene;
use crate::render::stats::StageTimes;
use crate::render::tracer::{Hit, Ray};
use crate::render::wavefront::{self, roulette, Handler, Path, Vertex, Wave};
use crate::render::workers::{in_chunk_range, CHUNK};
use crate::render::RenderError;
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// The store queries a light pass made, for a phase capture.
#[derive(Default)]
pub(crate) struct LightQueries {
    /// Where the light pass gathered (one point query each).
    pub points: Vec<[f32; 3]>,
    /// Every light path segment from a vertex to the next hit.
    pub segments: Vec<Segment>,
    /// The segments in media that gathered from volume photons.
    pub beams: Vec<Segment>,
}

impl LightQueries {
    fn append(&mut self, other: LightQueries) {
        self.points.extend(other.points);
        self.segments.extend(other.segments);
        self.beams.extend(other.beams);
    }
}

/// What the light pass gives.
pub(crate) struct LightPass {
    /// Gathered light per pixel, to be divided by the number of light paths.
    pub gathered: Vec<Vec3>,
    /// Photon contributions added.
    pub gathers: u64,
    /// The queries made, with capture on.
    pub queries: Option<LightQueries>,
    /// Light paths cut by the depth limit.
    pub cut: u64,
}

/// What the light pass reads of the phase: the surface photons, their gather records, the
/// photon map and the volume photons.
pub(crate) struct PhaseMaps<'a> {
    pub photons: &'a SurfacePhotons,
    pub map: &'a PhotonMap,
    pub volume: &'a Volume,
}

/// A light path's own state: the flux it started with, the scale of its Russian roulette.
/// Its weight is its flux.
struct LightWalk {
    start: f32,
    /// Which half of the phase's light paths the path belongs to (its index's parity): each
    /// half's hits choose the kernel ring for the other half's estimate.
    half: u32,
}

type LightPath = Path<LightWalk>;

/// A light ray after the path's first scattering that lands on a gathering (non-specular)
/// surface, and gathers from the camera photons around where it lands.
struct Gather {
    /// The half of the light paths it comes from.
    half: u32,
    /// The material it lands on.
    material: u32,
    dir: Vec3,
    /// Where it lands.
    end: Vec3,
    /// The light's side of the surface it lands on.
    lit_side: Vec3,
    flux: Vec3,
}

/// The ring of photon `c`'s disc where light ray `g` lands, if it lands inside the disc, on
/// the photon's side.
fn landing(c: &GatherPhoton, g: &Gather) -> Option<usize> {
    if c.n.dot(g.lit_side) > 0.0 {
        c.ring(g.end)
    } else {
        None
    }
}

/// The light pass's part of the bounce loop, for one chunk of light paths. Gathers are
/// collected per bounce and answered in two batches (search, then luminance), timed once each.
struct LightVertices<'a> {
    scene: &'a Scene,
    params: &'a RenderParams,
    maps: &'a PhaseMaps<'a>,
    compact: &'a [GatherPhoton],
    pending: Vec<Gather>,
    beams: Vec<Beam>,
    found: Vec<u32>,
    /// Per pending ray, where its photons end in `found`.
    ends: Vec<usize>,
    /// Per pending ray, the material and the point it lands on.
    landings: Vec<(u32, Vec3)>,
    batch: BatchScratch,
    beam_scratch: BeamScratch,
    queries: Option<LightQueries>,
    /// The surface gathers of this chunk.
    hits: Vec<PhotonGain>,
    /// The volume gathers of this chunk.
    volume_hits: Vec<PhotonGain>,
}

impl LightVertices<'_> {
    /// Russian roulette after `rr_depth` bounces, relative to the path's start flux.
    fn survives(&self, path: &mut LightPath, depth: u32) -> bool {
        if depth + 1 < self.params.rr_depth {
            return true;
        }
        let relative = path.weight.max_element() / path.state.start;
        roulette(&mut path.weight, relative, &mut path.rng)
    }

    /// Answers this bounce's light rays: every photon around where a ray lands receives its
    /// share (before the kernel, which is chosen once the phase's hits are known).
    fn gather_surfaces(&mut self, times: &mut StageTimes) {
        let t0 = Instant::now();
        self.found.clear();
        self.ends.clear();
        self.landings.clear();
        self.landings
            .extend(self.pending.iter().map(|g| (g.material, g.end)));
        self.maps.map.query_all(
            &self.landings,
            &mut self.found,
            &mut self.ends,
            &mut self.batch,
        );
        let t1 = Instant::now();
        let mut start = 0;
        let (compact, photons) = (self.compact, self.maps.photons);
        for (g, &end) in self.pending.iter().zip(&self.ends) {
            for &id in &self.found[start..end] {
                if let Some(ring) = landing(&compact[id as usize], g) {
                    Self::add_gain(compact, photons, g, id, ring, &mut self.hits);
                }
            }
            start = end;
        }
        times.photon_search += (t1 - t0).as_secs_f64();
        times.luminance += t1.elapsed().as_secs_f64();
        self.pending.clear();
    }

    /// Adds to `hits` what light ray `g` gives photon `id` in `ring`, if the photon responds
    /// to light from the ray's direction.
    fn add_gain(
        compact: &[GatherPhoton],
        photons: &SurfacePhotons,
        g: &Gather,
        id: u32,
        ring: usize,
        hits: &mut Vec<PhotonGain>,
    ) {
        let c = &compact[id as usize];
        // Diffuse: the response is constant where `wo.z * wi.z > 0`.
        let wi = -g.dir;
        let cos_i = c.n.dot(wi);
        let gain = match c.kind {
            GatherKind::DiffuseAbove if cos_i > 0.0 => c.weight * g.flux,
            GatherKind::DiffuseBelow if cos_i < 0.0 => c.weight * g.flux,
            GatherKind::Other => {
                let p = &photons.photons[id as usize];
                p.throughput * p.bsdf.eval(p.wo, p.frame.to_local(wi)) * g.flux
            }
            _ => return,
        };
        hits.push(PhotonGain {
            id,
            slot: PhotonGain::slot(g.half, ring),
            gain,
        });
    }

    /// Queues the light ray that just landed on the gathering surface `hit` for the bounce's
    /// gathers, when it follows the path's first scattering: light before it is direct
    /// light, which the camera pass counts.
    fn queue(&mut self, depth: u32, ray: &Ray, hit: &Hit, path: &LightPath) {
        if depth == 0 {
            return;
        }
        let dir = Vec3::from(ray.dir);
        let ng = Vec3::from(hit.geometric_normal);
        self.pending.push(Gather {
            half: path.state.half,
            material: hit.material,
            dir,
            end: Vec3::from(hit.position),
            lit_side: if ng.dot(dir) < 0.0 { ng } else { -ng },
            flux: path.weight,
        });
    }
}

impl Handler for LightVertices<'_> {
    type State = LightWalk;

    fn in_medium(
        &mut self,
        v: &mut Vertex<'_, LightWalk>,
        ray: &Ray,
        t_end: f32,
        path: &mut LightPath,
    ) {
        let depth = v.depth;
        // After a first scattering (single scattering is the camera pass's light sampling),
        // the whole segment gathers from the volume photons it passes.
        let volume = self.maps.volume;
        let scatters = self
            .scene
            .media
            .get(path.medium)
            .is_some_and(Medium::scatters);
        if depth == 0 || volume.store.is_none() || !scatters {
            return;
        }
        let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
        let beam_end = volume.beam_end(o, t_end);
        if let Some(q) = self.queries.as_mut() {
            q.beams.push(Segment::new(o, d, 0.0, beam_end));
        }
        self.beams.push(Beam {
            origin: o,
            dir: d,
            t_end: beam_end,
            medium: path.medium.unwrap_or(0),
            flux: path.weight,
            half: path.state.half,
        });
    }

    fn scattered(
        &mut self,
        v: &mut Vertex<'_, LightWalk>,
        ray: &Ray,
        t: f32,
        medium: &Medium,
        mut path: LightPath,
    ) {
        let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
        let (wi, _) = medium.sample_phase(-d, path.rng.next_2d());
        if !self.survives(&mut path, v.depth) {
            return;
        }
        v.go_on(free_ray(o + d * t, wi), path);
    }

    /// A light ray that leaves the scene gathers nothing.
    fn missed(&mut self, _: &mut Vertex<'_, LightWalk>, _: &Ray, _: LightPath) {}

    fn surface(
        &mut self,
        v: &mut Vertex<'_, LightWalk>,
        ray: &Ray,
        hit: &Hit,
        mut path: LightPath,
    ) {
        let scene = self.scene;
        let m = &crate::render::shading::material_at(scene, hit);
        let wi_world = -Vec3::from(ray.dir);
        let p = Vec3::from(hit.position);
        let ng = Vec3::from(hit.geometric_normal);
        if let Some(q) = self.queries.as_mut() {
            let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
            q.segments.push(Segment::new(o, d, ray.tmin, hit.t));
            if v.depth > 0 && !m.bsdf.is_specular() {
                q.points.push(p.to_array());
            }
        }
        if !m.bsdf.is_specular() {
            self.queue(v.depth, ray, hit, &path);
        }
        let frame = shading_frame(&m.bsdf, hit, wi_world);
        let (u, uc) = (path.rng.next_2d(), path.rng.next_f32());
        let Some(s) = m
            .bsdf
            .sample(frame.to_local(wi_world), u, uc, Transport::Importance)
        else {
            return;
        };
        path.weight *= s.weight;
        if !self.survives(&mut path, v.depth) {
            return;
        }
        let wi = frame.to_world(s.wi);
        path.medium =
            scene
                .media
                .after_surface(path.medium, hit.material, ng, Vec3::from(ray.dir), wi);
        v.go_on(offset_ray(p, ng, wi, f32::INFINITY), path);
    }

    fn bounce_done(
        &mut self,
        _depth: u32,
        _out: &mut Vec<PixelGain>,
        times: &mut StageTimes,
    ) -> Result<(), RenderError> {
        self.gather_surfaces(times);
        let volume = self.maps.volume;
        let t0 = Instant::now();
        let searched = volume.gather(
            &self.beams,
            &self.scene.media,
            &mut self.beam_scratch,
            &mut self.volume_hits,
        );
        if volume.store.is_some() {
            let all = t0.elapsed().as_secs_f64();
            times.photon_search += searched.as_secs_f64();
            times.luminance += all - searched.as_secs_f64();
        }
        self.beams.clear();
        Ok(())
    }
}

/// What one chunk of light paths gives.
struct LightChunk {
    times: StageTimes,
    queries: Option<LightQueries>,
    /// Paths cut by the depth limit.
    cut: u64,
    /// The surface photons' and the volume photons' hits.
    hits: Vec<PhotonGain>,
    volume_hits: Vec<PhotonGain>,
}

/// Light-path chunks in flight per worker thread: their gains are the light pass's memory.
pub(crate) const LIGHT_GROUP_CHUNKS_PER_THREAD: usize = 4;

/// Runs the light pass of phase `phase` over the phase's maps.
pub(crate) fn light_pass(
    scene: &Scene,
    params: &RenderParams,
    phase: u64,
    maps: &PhaseMaps<'_>,
    capture: bool,
    times: &mut StageTimes,
) -> Result<LightPass, RenderError> {
    let t = Instant::now();
    let mut compact: Vec<GatherPhoton> = maps
        .photons
        .photons
        .par_iter()
        .zip(maps.photons.radii.par_iter())
        .zip(maps.photons.centers.par_iter())
        .zip(maps.map.walls().par_iter())
        .map(|(((c, &r), &center), &walls)| {
            GatherPhoton::new(c, Vec3::from(center), r).with_walls(walls)
        })
        .collect();
    times.luminance += t.elapsed().as_secs_f64();
    let n = params.light_paths as usize;
    // Light paths use streams after the camera pass's (one per path).
    let base = u64::MAX / 2;
    let run_chunk = |items: &[usize]| -> Result<_, RenderError> {
        let start = Instant::now();
        let mut wave = Wave::with_capacity(items.len());
        for &item in items {
            let mut rng = Rng::for_item(params.seed, phase, base + item as u64);
            let e = scene
                .emitters
                .sample_emission(rng.next_f32(), rng.next_2d(), rng.next_2d());
            let ray = match e.normal {
                Some(n) => offset_ray(e.position, n, e.dir, f32::INFINITY),
                None => free_ray(e.position, e.dir),
            };
            let path = LightPath {
                rng,
                weight: e.flux,
                medium: scene.media.ambient,
                state: LightWalk {
                    start: e.flux.max_element().max(f32::MIN_POSITIVE),
                    half: (item % 2) as u32,
                },
            };
            wave.push(ray, path);
        }
        let mut vertices = LightVertices {
            scene,
            params,
            maps,
            compact: &compact,
            pending: Vec::new(),
            beams: Vec::new(),
            found: Vec::new(),
            ends: Vec::new(),
            landings: Vec::new(),
            batch: BatchScratch::default(),
            beam_scratch: BeamScratch::default(),
            queries: capture.then(LightQueries::default),
            hits: Vec::new(),
            volume_hits: Vec::new(),
        };
        let (mut out, mut t) = (Vec::new(), StageTimes::default());
        let bounces = params.max_depth;
        let cut = wavefront::trace(scene, &mut vertices, wave, bounces, &mut out, &mut t)?;
        t.photon_tracing =
            start.elapsed().as_secs_f64() - t.geometry - t.photon_search - t.luminance;
        // Light paths add to pixels through the photons only: `out` stays empty.
        debug_assert!(out.is_empty());
        Ok(LightChunk {
            times: t,
            queries: vertices.queries,
            cut,
            hits: vertices.hits,
            volume_hits: vertices.volume_hits,
        })
    };
    // Chunks run in groups of a few per worker; each group's surface and volume hits are
    // added to their photons' sums, in chunk order, and then dropped:
    // memory does not grow with the light paths, and the sums are those of one pass over all
    // chunks in order.
    let group = LIGHT_GROUP_CHUNKS_PER_THREAD * rayon::current_num_threads().max(1);
    let (mut gathered, mut gathers, mut cut) = (vec![Vec3::ZERO; scene.pixels()], 0u64, 0u64);
    let mut surface = RingSums::new(compact.len());
    let mut volume = RingSums::new(maps.volume.photons.len());
    let mut queries = capture.then(LightQueries::default);
    let chunk_count = n.div_ceil(CHUNK);
    for first in (0..chunk_count).step_by(group) {
        let chunks = in_chunk_range(n, first..(first + group).min(chunk_count), run_chunk)?;
        for c in chunks {
            gathers += (c.volume_hits.len() + c.hits.len()) as u64;
            cut += c.cut;
            *times += c.times;
            surface.add(&c.hits);
            volume.add(&c.volume_hits);
            if let Some(all) = queries.as_mut() {
                all.append(c.queries.unwrap_or_default());
            }
        }
    }
    // The share of each ring on the photon's surface, for the photons near an edge that
    // gathered light: their estimates divide by it.
    let t = Instant::now();
    let lit_edges: Vec<u32> = maps
        .map
        .edges()
        .iter()
        .copied()
        .filter(|&id| surface.has_hits(id as usize))
        .collect();
    coverage::measure(
        scene,
        maps.photons,
        &mut compact,
        &lit_edges,
        params.seed,
        phase,
    )?;
    times.geometry += t.elapsed().as_secs_f64();
    let t = Instant::now();
    let wanted = params.adaptive_hits;
    surface.finish(
        wanted,
        |id| compact[id].pixel,
        |id, ring| compact[id].ring_area(ring),
        &mut gathered,
    );
    maps.volume.finish(&volume, wanted, &mut gathered);
    times.luminance += t.elapsed().as_secs_f64();
    Ok(LightPass {
        gathered,
        gathers,
        queries,
        cut,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_scenes::{
        corridor, feature_under_a_ceiling, map_of, photons, square_photons,
    };
    use super::*;
    use crate::render::bsdf::Bsdf;
    use crate::render::photon::camera_pass::CameraPhoton;
    use crate::render::sampling::Frame;
    use crate::store::StoreParams;
    use std::f32::consts::PI;

    #[test]
    fn light_lands_only_on_the_photons_of_its_side() {
        let scene = corridor();
        let params = RenderParams {
            light_paths: 20_000,
            max_depth: 2,
            // One photon and one phase: the full disc, whose estimate has the least noise.
            adaptive_hits: 0,
            ..RenderParams::default()
        };
        let surface = photons();
        let map = map_of(&surface, 2);
        let volume = Volume::new(Vec::new(), &StoreParams::default()).unwrap();
        let maps = PhaseMaps {
            photons: &surface,
            map: &map,
            volume: &volume,
        };
        let pass = light_pass(&scene, &params, 1, &maps, true, &mut StageTimes::default()).unwrap();
        let n = params.light_paths as f32;
        let (lit, other) = (pass.gathered[0].x / n, pass.gathered[1].x);
        assert!(lit > 0.0 && pass.gathers > 0);
        assert_eq!(other, 0.0, "no light through the floor");
        // With max_depth 2 a gathered path has bounced once, off the ceiling: the floor's
        // one-bounce radiance under the light is L = (rho / pi) E1, with E1 the integral over
        // the ceiling of its radiance (rho / pi) 0.5 / (s^2 + 1/4)^(3/2) times
        // 2 pi s / (s^2 + 1)^2 ds: E1 = 0.3877, L = 0.0617 (the kernel's blur lowers it a
        // little).
        let want = 0.0617;
        assert!(
            (lit - want).abs() < 0.1 * want,
            "one-bounce radiance {lit}, want {want}"
        );
        let q = pass.queries.unwrap();
        assert!(q.points.len() as u64 * 2 >= pass.gathers);
        assert!(q.segments.len() >= params.light_paths as usize);
        assert!(q.beams.is_empty());
    }

    #[test]
    fn a_disc_over_the_edge_of_a_small_feature_keeps_its_density() {
        // Photon 0 at the square's centre, photon 1 on its edge: half of photon 1's disc is
        // beyond the square, where the light passes on down to the floor. Over the whole
        // disc's area its landings would give it about half of photon 0's estimate; over the
        // part on the square, which its probes measure, the same.
        let scene = feature_under_a_ceiling();
        let params = RenderParams {
            light_paths: 200_000,
            max_depth: 2,
            adaptive_hits: 0,
            ..RenderParams::default()
        };
        // The pixel beyond sees the floor, behind the square's plane: the square's photons
        // are near its edge.
        let surface = square_photons(Vec3::new(1.5, 0.0, 0.0));
        let map = map_of(&surface, 3);
        let volume = Volume::new(Vec::new(), &StoreParams::default()).unwrap();
        let maps = PhaseMaps {
            photons: &surface,
            map: &map,
            volume: &volume,
        };
        let pass =
            light_pass(&scene, &params, 1, &maps, false, &mut StageTimes::default()).unwrap();
        let (centre, edge) = (pass.gathered[0].x, pass.gathered[1].x);
        assert!(centre > 0.0);
        // The one-bounce irradiance falls off by under 2% from the centre to the edge.
        let ratio = edge / centre;
        assert!((ratio - 1.0).abs() < 0.08, "edge / centre {ratio}");
    }

    /// A photon of radius 1 at the origin, facing +z, with unit diffuse weight.
    fn unit_photon() -> GatherPhoton {
        let c = CameraPhoton {
            material: 0,
            frame: Frame::new(Vec3::Z),
            wo: Vec3::Z,
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(std::f32::consts::PI),
            },
            pixel: 0,
            throughput: Vec3::ONE,
        };
        GatherPhoton::new(&c, Vec3::ZERO, 1.0)
    }

    /// `n` hits of unit gain at uniform points of the disc of radius `a`, alternating halves.
    fn hits_in_disc(photon: &GatherPhoton, n: usize, a: f32, rng: &mut Rng) -> Vec<PhotonGain> {
        (0..n)
            .map(|k| {
                let [u, v] = rng.next_2d();
                let (r, phi) = (a * u.sqrt(), 2.0 * PI * v);
                let p = Vec3::new(r * phi.cos(), r * phi.sin(), 0.0);
                let ring = photon.ring(p).unwrap() as u32;
                PhotonGain {
                    id: 0,
                    slot: 3 * (k as u32 % 2) + ring,
                    gain: Vec3::ONE,
                }
            })
            .collect()
    }

    #[test]
    fn a_small_lit_feature_keeps_its_density_with_the_adaptive_kernel() {
        // Light lands only on a spot a fifth of the photon's radius across (a dot, a caustic):
        // the full disc spreads it over 25 times its area, the adaptive one over the quarter
        // radius disc, which holds the whole spot.
        let photon = unit_photon();
        let mut rng = Rng::for_item(5, 1, 0);
        let hits = hits_in_disc(&photon, 2000, 0.2, &mut rng);
        let density = 2000.0 / (PI * 0.2 * 0.2);
        let estimate = |wanted| {
            let mut g = vec![Vec3::ZERO];
            let mut sums = RingSums::new(1);
            sums.add(&hits);
            sums.finish(wanted, |_| 0, |_, ring| photon.ring_area(ring), &mut g);
            g[0].x
        };
        let full = estimate(0);
        let adaptive = estimate(4);
        assert!(
            (full - 2000.0 / PI).abs() < 1e-2 * full,
            "full disc: {full}"
        );
        // The quarter disc (radius 0.25) holds the spot: 0.64 of the spot's density.
        let want = density * (0.2f32 * 0.2) / (0.25 * 0.25);
        assert!(
            (adaptive - want).abs() < 1e-2 * want,
            "{adaptive} vs {want}"
        );
    }

    #[test]
    fn the_adaptive_choice_adds_no_bias_on_a_uniform_density() {
        // Hits of a uniform density over the whole disc, a handful per phase: the mean of the
        // adaptive estimates over many phases is the density, although each phase's choice of
        // disc depends on its (random) hit counts.
        let photon = unit_photon();
        let mut rng = Rng::for_item(9, 1, 0);
        let (phases, mut sum) = (20_000, 0.0f64);
        for _ in 0..phases {
            // Poisson-like counts: 0 to 16 hits, 8 on average.
            let n = (rng.next_f32() * 17.0) as usize;
            let hits = hits_in_disc(&photon, n, 1.0, &mut rng);
            let mut g = vec![Vec3::ZERO];
            let mut sums = RingSums::new(1);
            sums.add(&hits);
            sums.finish(4, |_| 0, |_, ring| photon.ring_area(ring), &mut g);
            sum += g[0].x as f64;
        }
        let mean = sum / phases as f64;
        let want = 8.0 / std::f64::consts::PI;
        assert!((mean - want).abs() < 0.02 * want, "mean {mean} vs {want}");
    }
}
