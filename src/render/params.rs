//! The parameters both integrators run with, and their checks.

use super::scene::InputError;
use crate::store::StoreParams;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderParams {
    pub store: StoreParams,
    pub samples_per_pixel: u32,
    /// Light paths per phase; 0 (the default): one per camera sample, `pixels *
    /// samples_per_pixel * direct_samples` (as pbrt's SPPM does, every camera sample counted,
    /// those that leave no photons too), or in a scene with a scattering medium one per photon
    /// sample, `pixels * samples_per_pixel`. Against one per photon sample, at equal CPU time
    /// (20 / 60 / 180 s): caustic_glass at 128 x 96, whose error is the kernel's blur of the
    /// caustic's focus, 0.84x / 0.74x / 0.88x the RMSE; the Cornell Box the same (0.97x / 0.94x
    /// / 0.96x); the Light Guide the same within its noise (1.00x / 0.99x / 1.02x). In a medium
    /// every light path segment is also a beam query against the volume photons, so light
    /// costs more: `cornell_fog` at 128 x 128 has 1.25x / 1.03x the RMSE at 20 / 60 s with
    /// twice the paths. Far more is worse: on the Light Guide the RMSE at 60 CPU s is 1.2x
    /// higher at 100,000 paths per phase.
    pub light_paths: u32,
    /// Most bounces of a camera or light path: a safety net, since Russian roulette decides
    /// path lengths; paths it cuts are counted ([`RenderStats::paths_cut`](super::RenderStats)).
    pub max_depth: u32,
    /// Russian roulette starts after this many bounces.
    pub rr_depth: u32,
    /// Initial radius in pixel footprints.
    pub radius_scale: f32,
    /// Radius of the photons inside a surface, in multiples of `radius_scale`: those whose
    /// camera photons within two pixels all lie on their surface, away from edges, corners
    /// and occluders. A larger disc there lowers the variance where it adds no edge bias.
    /// 2 by default: on the Cornell Box at 128 x 128 the photon RMSE after 400 phases (four
    /// seeds) is 0.0057 at 1, 0.0048 at 2 and 0.0046 at 3; the Light Guide's and
    /// caustic_glass's are unchanged, as is the bias at the Cornell Box's edges.
    pub interior_radius_scale: f32,
    /// Radius of the volume photons, in multiples of `radius_scale`; their estimate uses
    /// the smallest of three nested balls (a quarter, a half, the whole) that holds
    /// `adaptive_hits` beams of the phase, as a surface photon's does. Light in fog is smooth
    /// except in focused beams, so 4 by default: in `cornell_fog` at 128 x 128 after 256
    /// phases the photon RMSE against Mitsuba 3 (less its light) is 0.0081 at 1, 0.0055 at
    /// 2, 0.0045 at 4 and 0.0044 at 8 (1.0, 1.02, 1.21 and 1.53 times the CPU time); in
    /// `fog_caustic` the noise of the fog above the wall falls 2.5x from 1 to 4 and no
    /// further at 8.
    pub volume_radius_scale: f32,
    /// Camera samples per photon sample: each phase traces `samples_per_pixel *
    /// direct_samples` camera samples per pixel, of which one in `direct_samples` leaves
    /// photons; the others only add what the camera pass sees itself (emission seen directly
    /// or through specular chains, direct light, single scattering), which costs a camera
    /// path and a shadow ray, no photon. 2 by default: at equal phases (256, three seeds) the
    /// photon error less the reference's own per CPU second is 1.75x better on
    /// caustic_glass at 128 x 96 (the light's glints in the ball are pixel sampling) and 1.13x
    /// on the Cornell Box at 128 x 128; the Light Guide (whose error is the light paths')
    /// pays 10% more time for the same error.
    pub direct_samples: u32,
    /// Extra camera samples per phase for what pixels see through specular surfaces, as a
    /// multiple of the phase's camera samples: they go to the pixels whose camera rays meet a
    /// specular surface first, in proportion to that share of each pixel (measured once, by
    /// probe rays), at most 16 per camera sample of a pixel, and add only the emission they
    /// see within 4 bounces past that surface (a lamp's glint in a glass ball, found by pixel
    /// sampling alone); no direct light, photons or light paths. 0: none. 0.25 by default: on
    /// caustic_glass at 128 x 96 and 180 CPU s the RMSE is 0.0095 against 0.0106-0.0169
    /// without (three seeds), and 0.5 is no better there while the Light Guide, whose plate is
    /// glass and shows no light, pays more for it.
    pub specular_samples: f32,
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
    /// Light hits a photon's kernel must hold in a phase for the photon to use a smaller disc
    /// (a half or a quarter of its radius; 0: always the full radius). Where light is
    /// plentiful the kernel shrinks below small features, which removes most of the
    /// kernel's bias there.
    pub adaptive_hits: u32,
    /// The most bytes a phase may need, as [`super::memory`] estimates it at create (photons,
    /// store, light-pass batches, film); a renderer that would need more is refused. 0: no
    /// limit. [`DEFAULT_MEMORY_LIMIT`] by default.
    pub memory_limit: u64,
}

/// The default memory limit of a renderer: 8 GiB.
pub const DEFAULT_MEMORY_LIMIT: u64 = 8 << 30;

/// The largest `radius_scale`: a radius of this many pixel footprints already covers a
/// large part of any image.
pub const MAX_RADIUS_SCALE: f32 = 1e4;

/// The largest `volume_radius_scale`.
pub const MAX_VOLUME_RADIUS_SCALE: f32 = 16.0;

/// The default `specular_samples`.
pub const DEFAULT_SPECULAR_SAMPLES: f32 = 0.25;

/// The largest `specular_samples`.
pub const MAX_SPECULAR_SAMPLES: f32 = 16.0;

/// The largest `direct_samples`.
pub const MAX_DIRECT_SAMPLES: u32 = 64;

/// The most worker threads a renderer may ask for.
pub const MAX_THREADS: u32 = 1024;

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            store: StoreParams::default(),
            samples_per_pixel: 1,
            light_paths: 0,
            max_depth: 1024,
            rr_depth: 3,
            radius_scale: 1.0,
            interior_radius_scale: 2.0,
            volume_radius_scale: 4.0,
            direct_samples: 2,
            specular_samples: DEFAULT_SPECULAR_SAMPLES,
            alpha: 2.0 / 3.0,
            seed: 1,
            threads: 0,
            radius_policy: RadiusPolicy::Footprint,
            group_by_material: false,
            adaptive_hits: 4,
            memory_limit: DEFAULT_MEMORY_LIMIT,
        }
    }
}

impl RenderParams {
    /// Camera samples per pixel a phase traces: `samples_per_pixel * direct_samples`.
    pub fn camera_samples_per_pixel(&self) -> u32 {
        self.samples_per_pixel
            .max(1)
            .saturating_mul(self.direct_samples.max(1))
    }

    /// The light paths per phase for an image of `pixels` pixels, in a scene with a
    /// `scattering` medium or not: `light_paths`, or when it is 0, one per camera sample
    /// ([`RenderParams::camera_samples_per_pixel`] per pixel), or with a scattering medium one
    /// per photon sample.
    pub fn light_paths_for(&self, pixels: usize, scattering: bool) -> u32 {
        if self.light_paths > 0 {
            return self.light_paths;
        }
        let per_pixel = if scattering {
            self.samples_per_pixel.max(1)
        } else {
            self.camera_samples_per_pixel()
        };
        let samples = pixels as u64 * per_pixel as u64;
        samples.clamp(1, u32::MAX as u64) as u32
    }

    /// Refuses values no phase can run with: zero samples or depth, a radius scale that is not
    /// finite and positive, `alpha` outside (0, 1], more than [`MAX_THREADS`] threads.
    pub fn check(&self) -> Result<(), InputError> {
        if self.samples_per_pixel == 0 || self.max_depth == 0 {
            return Err(InputError::out_of_range(format!(
                "samples_per_pixel ({}) and max_depth ({}) must be >= 1",
                self.samples_per_pixel, self.max_depth
            )));
        }
        if !(self.radius_scale.is_finite() && self.radius_scale > 0.0) {
            return Err(InputError::out_of_range(format!(
                "radius_scale {} must be finite and > 0",
                self.radius_scale
            )));
        }
        if !(1.0..=4.0).contains(&self.interior_radius_scale) {
            return Err(InputError::out_of_range(format!(
                "interior_radius_scale {} must be in [1, 4]",
                self.interior_radius_scale
            )));
        }
        if !(1.0..=MAX_VOLUME_RADIUS_SCALE).contains(&self.volume_radius_scale) {
            return Err(InputError::out_of_range(format!(
                "volume_radius_scale {} must be in [1, {MAX_VOLUME_RADIUS_SCALE}]",
                self.volume_radius_scale
            )));
        }
        if !(1..=MAX_DIRECT_SAMPLES).contains(&self.direct_samples) {
            return Err(InputError::out_of_range(format!(
                "direct_samples {} must be in [1, {MAX_DIRECT_SAMPLES}]",
                self.direct_samples
            )));
        }
        if !(0.0..=MAX_SPECULAR_SAMPLES).contains(&self.specular_samples) {
            return Err(InputError::out_of_range(format!(
                "specular_samples {} must be in [0, {MAX_SPECULAR_SAMPLES}]",
                self.specular_samples
            )));
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(InputError::out_of_range(format!(
                "alpha {} must be in (0, 1]",
                self.alpha
            )));
        }
        if self.threads > MAX_THREADS {
            return Err(InputError::out_of_range(format!(
                "threads {} must be <= {MAX_THREADS}",
                self.threads
            )));
        }
        if self.radius_scale > MAX_RADIUS_SCALE {
            return Err(InputError::out_of_range(format!(
                "radius_scale {} must be <= {MAX_RADIUS_SCALE:e} pixel footprints",
                self.radius_scale
            )));
        }
        // The store's parameters in the ranges bpm.h documents (the C ABI checks them too).
        let s = &self.store;
        let store_ok = (0.5..=1e6).contains(&s.grid_cell_scale)
            && (1.0..=1024.0).contains(&s.table_entry_budget)
            && (1..=65_536).contains(&s.overflow_cells)
            && s.threads <= MAX_THREADS;
        if !store_ok {
            return Err(InputError::out_of_range(format!(
                "store parameters out of range: grid_cell_scale {} (0.5..=1e6), table_entry_budget {} (1..=1024), overflow_cells {} (1..=65536), threads {} (0..={MAX_THREADS})",
                s.grid_cell_scale, s.table_entry_budget, s.overflow_cells, s.threads
            )));
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_paths_default_to_one_per_camera_sample_or_per_photon_sample_in_a_medium() {
        let p = RenderParams {
            samples_per_pixel: 3,
            direct_samples: 2,
            ..RenderParams::default()
        };
        assert_eq!(p.light_paths_for(100, false), 600);
        assert_eq!(p.light_paths_for(100, true), 300);
        let set = RenderParams {
            light_paths: 77,
            ..p
        };
        assert_eq!(set.light_paths_for(100, false), 77);
        assert_eq!(set.light_paths_for(100, true), 77);
        // Never zero, never beyond u32.
        assert_eq!(p.light_paths_for(0, false), 1);
        assert_eq!(p.light_paths_for(usize::MAX / 8, false), u32::MAX);
    }

    #[test]
    fn radius_scales_out_of_their_ranges_are_refused() {
        let ok = RenderParams::default();
        assert!(ok.check().is_ok());
        for volume_radius_scale in [0.5, MAX_VOLUME_RADIUS_SCALE * 2.0, f32::NAN] {
            let p = RenderParams {
                volume_radius_scale,
                ..ok
            };
            let e = p.check().unwrap_err();
            assert!(e.message.contains("volume_radius_scale"), "{}", e.message);
        }
        for direct_samples in [0, MAX_DIRECT_SAMPLES + 1] {
            let p = RenderParams {
                direct_samples,
                ..ok
            };
            let e = p.check().unwrap_err();
            assert!(e.message.contains("direct_samples"), "{}", e.message);
        }
        for interior_radius_scale in [0.0, 5.0, f32::INFINITY] {
            let p = RenderParams {
                interior_radius_scale,
                ..ok
            };
            let e = p.check().unwrap_err();
            assert!(e.message.contains("interior_radius_scale"), "{}", e.message);
        }
    }
}
