//! The wavefront driver: the one bounce loop of the camera pass, the light pass and the path
//! tracer.
//!
//! A wave is a chunk's live paths with their next rays. Each bounce intersects all of the
//! wave's rays in one batch, samples a free flight for every path in a medium, hands each
//! vertex (a scattering in a medium or a surface hit) to the integrator's [`Handler`], traces
//! the shadow rays the handler asked for in one batch, and compacts the paths that go on into
//! the next wave. Misses end their paths (there is no environment light).

use super::film::{primary_ray, PixelGain};
use super::medium::{Flight, Medium};
use super::rng::Rng;
use super::scene::Scene;
use super::stats::{timed, StageTimes};
use super::tracer::{Hit, Ray};
use super::RenderError;
use glam::Vec3;

/// A live path: what the driver reads and scales (its random stream, its weight and its
/// medium), and the integrator's own state `S`.
pub(crate) struct Path<S> {
    pub rng: Rng,
    /// What the path carries, scaled by free flights: throughput (camera paths) or flux
    /// (light paths).
    pub weight: Vec3,
    /// The medium the path is in (`None`: vacuum).
    pub medium: Option<u32>,
    pub state: S,
}

/// Live paths and their rays, in step.
pub(crate) struct Wave<S> {
    rays: Vec<Ray>,
    paths: Vec<Path<S>>,
}

impl<S> Wave<S> {
    pub(crate) fn with_capacity(n: usize) -> Wave<S> {
        Wave {
            rays: Vec::with_capacity(n),
            paths: Vec::with_capacity(n),
        }
    }

    pub(crate) fn push(&mut self, ray: Ray, path: Path<S>) {
        self.rays.push(ray);
        self.paths.push(path);
    }

    fn clear(&mut self) {
        self.rays.clear();
        self.paths.clear();
    }
}

/// The camera paths of the pixel samples `items` (`spp` per pixel) of phase or pass `index`:
/// jittered primary rays, each path with its own random stream, an equal share of its pixel,
/// the ambient medium, and the integrator's state for its pixel and its sample's place among
/// the pixel's `spp`.
pub(crate) fn camera_wave<S>(
    scene: &Scene,
    seed: u64,
    index: u64,
    items: &[usize],
    spp: usize,
    state: impl Fn(u32, usize) -> S,
) -> Wave<S> {
    let mut wave = Wave::with_capacity(items.len());
    for &item in items {
        let rng = Rng::for_item(seed, index, item as u64);
        let (pixel, ray) = primary_ray(&scene.camera, seed, index, item, spp);
        let path = Path {
            rng,
            weight: Vec3::splat(1.0 / spp as f32),
            medium: scene.media.ambient,
            state: state(pixel, item % spp),
        };
        wave.push(ray, path);
    }
    wave
}

/// Shadow rays, each with the gain it adds to its pixel when nothing blocks it.
#[derive(Default)]
struct Shadows {
    rays: Vec<Ray>,
    gains: Vec<PixelGain>,
    blocked: Vec<bool>,
}

impl Shadows {
    /// Traces the rays in one batch, adds the unblocked gains to `out`, and empties itself.
    fn trace(
        &mut self,
        scene: &Scene,
        out: &mut Vec<PixelGain>,
        times: &mut StageTimes,
    ) -> Result<(), RenderError> {
        if self.rays.is_empty() {
            return Ok(());
        }
        self.blocked.clear();
        self.blocked.resize(self.rays.len(), false);
        timed(&mut times.geometry, || {
            scene.tracer.occluded(&self.rays, &mut self.blocked)
        })
        .map_err(RenderError::Trace)?;
        out.extend(
            self.gains
                .iter()
                .zip(&self.blocked)
                .filter(|(_, &b)| !b)
                .map(|(g, _)| *g),
        );
        self.rays.clear();
        self.gains.clear();
        Ok(())
    }
}

/// One vertex's view of the bounce: its depth, the next wave, the shadow batch, the output
/// gains and the stage times.
pub(crate) struct Vertex<'w, S> {
    /// Bounces before this vertex (0: the first hit of the path's first ray).
    pub depth: u32,
    next: &'w mut Wave<S>,
    shadows: &'w mut Shadows,
    pub out: &'w mut Vec<PixelGain>,
    pub times: &'w mut StageTimes,
}

impl<S> Vertex<'_, S> {
    /// The path goes on along `ray` in the next bounce.
    pub(crate) fn go_on(&mut self, ray: Ray, path: Path<S>) {
        self.next.push(ray, path);
    }

    /// Adds `gain` to `pixel` unless something blocks `ray` (traced at the end of the bounce).
    pub(crate) fn shadow(&mut self, ray: Ray, pixel: u32, gain: Vec3) {
        self.shadows.rays.push(ray);
        self.shadows.gains.push((pixel, gain));
    }
}

/// An integrator's part of the bounce loop: what happens at each vertex.
pub(crate) trait Handler {
    /// The integrator's own part of a path's state.
    type State;

    /// A path's ray in a medium, before its free flight is sampled (`t_end`: where the ray
    /// meets a surface, or infinity).
    fn in_medium(
        &mut self,
        _v: &mut Vertex<'_, Self::State>,
        _ray: &Ray,
        _t_end: f32,
        _path: &mut Path<Self::State>,
    ) {
    }

    /// Whether paths pass through media to the next surface with the transmittance as their
    /// weight instead of sampling free flights (the handler estimates what scatters along the
    /// way in [`Handler::in_medium`]); such paths never scatter.
    fn tracks_transmittance(&self) -> bool {
        false
    }

    /// The path scattered in `medium` at `t` along `ray`; its weight holds the flight's.
    /// Never called when the handler tracks transmittance.
    fn scattered(
        &mut self,
        _v: &mut Vertex<'_, Self::State>,
        _ray: &Ray,
        _t: f32,
        _medium: &Medium,
        _path: Path<Self::State>,
    ) {
    }

    /// The path's ray reached a surface (after passing through its medium, if any).
    fn surface(
        &mut self,
        v: &mut Vertex<'_, Self::State>,
        ray: &Ray,
        hit: &Hit,
        path: Path<Self::State>,
    );

    /// The path's ray left the scene (after passing through its medium, if any).
    fn missed(&mut self, _v: &mut Vertex<'_, Self::State>, _ray: &Ray, _path: Path<Self::State>) {}

    /// Called once a bounce's vertices are handled and its shadow rays traced.
    fn bounce_done(
        &mut self,
        _depth: u32,
        _out: &mut Vec<PixelGain>,
        _times: &mut StageTimes,
    ) -> Result<(), RenderError> {
        Ok(())
    }
}

/// Paths that track transmittance ([`Handler::tracks_transmittance`]) go on through a medium
/// for certain where at least this much light gets through; below, with a chance in
/// proportion.
const TRANSMITTANCE_ROULETTE: f32 = 0.5;

/// Traces `wave` through at most `bounces` intersections, handing every vertex to `handler`.
/// Gains go to `out` (the handler's, and the unblocked shadow rays'); time inside the tracer
/// goes to `times.geometry`. Returns how many paths the bounce limit cut: those still going on
/// after the last bounce (Russian roulette decides path lengths; the limit is a safety net).
pub(crate) fn trace<H: Handler>(
    scene: &Scene,
    handler: &mut H,
    mut wave: Wave<H::State>,
    bounces: u32,
    out: &mut Vec<PixelGain>,
    times: &mut StageTimes,
) -> Result<u64, RenderError> {
    let mut next = Wave::with_capacity(wave.rays.len());
    let mut hits: Vec<Hit> = Vec::with_capacity(wave.rays.len());
    let mut shadows = Shadows::default();
    for depth in 0..bounces {
        if wave.rays.is_empty() {
            break;
        }
        hits.clear();
        hits.resize(wave.rays.len(), Hit::MISS);
        timed(&mut times.geometry, || {
            scene.tracer.intersect(&wave.rays, &mut hits)
        })
        .map_err(RenderError::Trace)?;
        let mut v = Vertex {
            depth,
            next: &mut next,
            shadows: &mut shadows,
            out,
            times,
        };
        for ((ray, hit), mut path) in wave.rays.iter().zip(&hits).zip(wave.paths.drain(..)) {
            if let Some(medium) = scene.media.get(path.medium) {
                let t_end = if hit.is_hit() { hit.t } else { f32::INFINITY };
                handler.in_medium(&mut v, ray, t_end, &mut path);
                if handler.tracks_transmittance() {
                    // Past thick media (little transmittance), Russian roulette thins out the
                    // paths instead of keeping every one at a tiny weight.
                    let tr = medium.transmittance(t_end);
                    let keep = (tr.max_element() / TRANSMITTANCE_ROULETTE).min(1.0);
                    if keep < 1.0 && path.rng.next_f32() >= keep {
                        continue;
                    }
                    path.weight *= tr / keep;
                } else {
                    match medium.sample_flight(t_end, path.rng.next_f32()) {
                        Flight::Pass { weight } => path.weight *= weight,
                        Flight::Scatter { t, weight } => {
                            path.weight *= weight;
                            handler.scattered(&mut v, ray, t, medium, path);
                            continue;
                        }
                    }
                }
            }
            if hit.is_hit() {
                handler.surface(&mut v, ray, hit, path);
            } else {
                handler.missed(&mut v, ray, path);
            }
        }
        shadows.trace(scene, out, times)?;
        handler.bounce_done(depth, out, times)?;
        std::mem::swap(&mut wave, &mut next);
        next.clear();
    }
    Ok(wave.rays.len() as u64)
}

/// How a sampled bounce at `bsdf` scales a radiance path's `eta_scale`: refraction into a
/// dielectric compresses radiance by `1 / ior^2` (and leaving it expands it), which Russian
/// roulette must undo so that a path inside glass is not killed for carrying compressed
/// radiance (pbrt's `etaScale`, Mitsuba's `eta`).
pub(crate) fn eta_factor(bsdf: &crate::render::bsdf::Bsdf, wo: Vec3, wi: Vec3) -> f32 {
    match *bsdf {
        crate::render::bsdf::Bsdf::Dielectric { ior, .. } if wo.z * wi.z < 0.0 => {
            if wo.z > 0.0 {
                ior * ior
            } else {
                1.0 / (ior * ior)
            }
        }
        _ => 1.0,
    }
}

/// Russian roulette: the path goes on with probability `0.95 min(1, relative)`, its weight
/// divided by that; false when it ends. `relative` compares the path's weight with what it
/// started with, so that paths are not killed for their share of a pixel or of the flux.
pub(crate) fn roulette(weight: &mut Vec3, relative: f32, rng: &mut Rng) -> bool {
    let survive = relative.min(1.0) * 0.95;
    if rng.next_f32() >= survive {
        return false;
    }
    *weight /= survive;
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::bsdf::Bsdf;
    use crate::render::camera::Camera;
    use crate::render::emitters::{Emitter, EmitterSet};
    use crate::render::medium::Media;
    use crate::render::rays::offset_ray;
    use crate::render::scene::Material;
    use crate::render::tracer::TriangleTracer;

    type Probe = Path<()>;

    /// Bounces straight back at every surface, counts what it sees, and at every hit asks for
    /// a shadow ray to `light` that adds 1 to pixel 0.
    #[derive(Default)]
    struct Recorder {
        hits: Vec<u32>,
        scatters: u32,
        media_rays: u32,
        bounces_done: Vec<u32>,
        passed: Vec<Vec3>,
        light: Vec3,
        tracks: bool,
    }

    impl Handler for Recorder {
        type State = ();
        fn in_medium(&mut self, _: &mut Vertex<'_, ()>, _: &Ray, _: f32, _: &mut Probe) {
            self.media_rays += 1;
        }
        fn scattered(&mut self, _: &mut Vertex<'_, ()>, _: &Ray, _: f32, _: &Medium, _: Probe) {
            self.scatters += 1;
        }
        fn tracks_transmittance(&self) -> bool {
            self.tracks
        }
        fn surface(&mut self, v: &mut Vertex<'_, ()>, ray: &Ray, hit: &Hit, path: Probe) {
            self.hits.push(v.depth);
            self.passed.push(path.weight);
            let p = Vec3::from(hit.position);
            let ng = Vec3::from(hit.geometric_normal);
            v.shadow(
                crate::render::rays::shadow_ray(p, ng, self.light),
                0,
                Vec3::ONE,
            );
            v.go_on(offset_ray(p, ng, -Vec3::from(ray.dir), f32::INFINITY), path);
        }
        fn bounce_done(
            &mut self,
            depth: u32,
            _: &mut Vec<PixelGain>,
            _: &mut StageTimes,
        ) -> Result<(), RenderError> {
            self.bounces_done.push(depth);
            Ok(())
        }
    }

    /// Two facing quads at z = 0 and z = 1, and a blocker quad at x = 5 between z = 0 and 1.
    fn corridor(media: Media) -> Scene {
        let mut t = TriangleTracer::default();
        let quad = |z: f32| {
            [
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(1.0, 1.0, z),
                Vec3::new(-1.0, 1.0, z),
            ]
        };
        let [a, b, c, d] = quad(0.0);
        t.add_quad(a, b, c, d, 0);
        let [a, b, c, d] = quad(1.0);
        t.add_quad(d, c, b, a, 0);
        let camera = Camera::look_at(Vec3::new(0.0, 0.0, 0.5), Vec3::Z, Vec3::Y, 60.0, 1, 1)
            .expect("camera");
        Scene::new(
            camera,
            vec![Material {
                bsdf: Bsdf::Diffuse { albedo: Vec3::ONE },
                emission: Vec3::ZERO,
            }],
            EmitterSet::new(vec![Emitter::Point {
                position: Vec3::new(0.0, 0.0, 0.5),
                intensity: Vec3::ONE,
            }])
            .expect("emitter"),
            media,
            t,
        )
        .expect("scene")
    }

    fn one_path(medium: Option<u32>) -> Wave<()> {
        let mut wave = Wave::with_capacity(1);
        wave.push(
            Ray {
                origin: [0.0, 0.0, 0.5],
                tmin: 0.0,
                dir: [0.0, 0.0, 1.0],
                tmax: f32::INFINITY,
            },
            Probe {
                rng: Rng::for_item(1, 1, 0),
                weight: Vec3::ONE,
                medium,
                state: (),
            },
        );
        wave
    }

    #[test]
    fn a_path_bounces_until_the_bounce_limit() {
        let scene = corridor(Media::default());
        let mut h = Recorder {
            light: Vec3::new(0.0, 0.0, 0.5),
            ..Recorder::default()
        };
        let (mut out, mut times) = (Vec::new(), StageTimes::default());
        let cut = trace(&scene, &mut h, one_path(None), 5, &mut out, &mut times).unwrap();
        assert_eq!(h.hits, vec![0, 1, 2, 3, 4]);
        assert_eq!(cut, 1, "the path was still going when the limit came");
        assert_eq!(h.bounces_done, vec![0, 1, 2, 3, 4]);
        // Every shadow ray reaches the light between the quads.
        assert_eq!(out.len(), 5);
        assert!(times.geometry > 0.0);
    }

    #[test]
    fn shadow_rays_that_are_blocked_add_nothing() {
        let scene = corridor(Media::default());
        // The light lies behind the far quad (z = 1): shadow rays from the near quad (odd
        // bounces) are blocked by it, those from the far quad itself are not.
        let mut h = Recorder {
            light: Vec3::new(0.0, 0.0, 3.0),
            ..Recorder::default()
        };
        let mut out = Vec::new();
        trace(
            &scene,
            &mut h,
            one_path(None),
            4,
            &mut out,
            &mut StageTimes::default(),
        )
        .unwrap();
        assert_eq!(h.hits.len(), 4);
        assert_eq!(out.len(), 2, "{out:?}");
    }

    #[test]
    fn free_flights_scale_the_weight_by_the_transmittance() {
        // A purely absorbing medium: paths never scatter, and arrive attenuated by exp(-s t).
        let absorbing = Medium {
            sigma_a: Vec3::new(0.5, 1.0, 2.0),
            sigma_s: Vec3::ZERO,
            g: 0.0,
        };
        let scene = corridor(Media::filling(absorbing));
        let mut h = Recorder::default();
        let mut out = Vec::new();
        trace(
            &scene,
            &mut h,
            one_path(Some(0)),
            3,
            &mut out,
            &mut StageTimes::default(),
        )
        .unwrap();
        assert_eq!(h.scatters, 0);
        assert_eq!(h.media_rays, 3);
        let first = h.passed[0];
        let want = (-absorbing.sigma_a * 0.5).exp();
        assert!(
            (first - want).abs().max_element() < 1e-4,
            "{first} vs {want}"
        );
    }

    #[test]
    fn paths_that_track_transmittance_pass_with_it_and_roulette_only_below_a_half() {
        // Scattering media: such paths never scatter. Where half or more gets through, every
        // path arrives weighted by the transmittance; below, a share T / 0.5 arrives, each
        // weighted 0.5, so that the mean is still T.
        for (sigma_s, thick) in [(0.8f32, false), (6.4, true)] {
            let fog = Medium {
                sigma_a: Vec3::ZERO,
                sigma_s: Vec3::new(sigma_s, sigma_s, 0.5 * sigma_s),
                g: 0.0,
            };
            let scene = corridor(Media::filling(fog));
            let want = fog.transmittance(0.5);
            let n = 4000;
            let mut wave = Wave::with_capacity(n);
            for i in 0..n {
                let mut one = one_path(Some(0));
                one.paths[0].rng = Rng::for_item(1, 1, i as u64);
                wave.push(one.rays[0], one.paths.pop().unwrap());
            }
            let mut h = Recorder {
                tracks: true,
                ..Recorder::default()
            };
            let mut out = Vec::new();
            trace(
                &scene,
                &mut h,
                wave,
                1,
                &mut out,
                &mut StageTimes::default(),
            )
            .unwrap();
            assert_eq!((h.scatters, h.media_rays), (0, n as u32));
            let mean = h.passed.iter().copied().sum::<Vec3>() / n as f32;
            if thick {
                let keep = want.max_element() / TRANSMITTANCE_ROULETTE;
                let arrived = h.passed.len() as f32 / n as f32;
                assert!(
                    (arrived - keep).abs() < 0.03,
                    "{arrived} arrived, want {keep}"
                );
                let each = want / keep;
                assert!(h
                    .passed
                    .iter()
                    .all(|w| (*w - each).abs().max_element() < 1e-5));
                assert!((mean - want).abs().max_element() < 0.05 * want.max_element());
            } else {
                assert_eq!(h.passed.len(), n);
                assert!(h
                    .passed
                    .iter()
                    .all(|w| (*w - want).abs().max_element() < 1e-6));
            }
        }
    }

    #[test]
    fn refraction_compression_is_undone_for_roulette() {
        use crate::render::bsdf::Transport;
        // A camera path entering glass carries (1 / ior)^2 of its throughput; with the eta
        // factor its roulette sees the whole of it, and leaving again restores the scale.
        let glass = Bsdf::Dielectric {
            ior: 1.5,
            transmittance: Vec3::ONE,
        };
        let wo = Vec3::new(0.0, 0.6, 0.8);
        let mut rng = Rng::for_item(2, 1, 0);
        let refracted = (0..64)
            .filter_map(|_| glass.sample(wo, rng.next_2d(), rng.next_f32(), Transport::Radiance))
            .find(|s| s.wi.z < 0.0)
            .expect("some samples refract");
        let eta = eta_factor(&glass, wo, refracted.wi);
        assert!((eta - 2.25).abs() < 1e-6);
        let relative = refracted.weight.max_element() * eta;
        assert!(
            (relative - 1.0).abs() < 1e-5,
            "throughput x eta = {relative}"
        );
        // Leaving: the way back points into the glass, the way on out of it.
        assert_eq!(eta_factor(&glass, refracted.wi, wo), 1.0 / 2.25);
        let reflected = Vec3::new(0.0, -0.6, 0.8);
        assert_eq!(eta_factor(&glass, wo, reflected), 1.0);
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        assert_eq!(eta_factor(&diffuse, wo, -wo), 1.0);
    }

    #[test]
    fn roulette_keeps_the_expected_weight() {
        let mut rng = Rng::for_item(3, 1, 0);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let mut w = Vec3::splat(0.3);
            if roulette(&mut w, 0.3, &mut rng) {
                sum += w.x as f64;
            }
        }
        let mean = sum / n as f64;
        assert!((mean - 0.3).abs() < 0.005, "mean {mean}");
        let survived = (0..1000)
            .filter(|_| roulette(&mut Vec3::splat(1.0), 5.0, &mut rng))
            .count();
        assert!(
            (900..=990).contains(&survived),
            "0.95 survive at most: {survived}"
        );
    }
}
