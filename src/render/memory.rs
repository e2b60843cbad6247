//! What a phase needs in memory, estimated at create from the image size and the parameters,
//! so that a renderer too large for its memory limit is refused before any work
//! ([`check`]) instead of failing an allocation halfway through a phase.
//!
//! The estimate is an upper bound of the usual case, not a measurement:
//!
//! - per pixel: the film's sum and a phase's frames (direct light, gathered light, the frame,
//!   the image copy), 12 bytes each;
//! - per camera sample (photon mapping): a camera photon with its centre and radius, twice
//!   (the chunks' lists and the merged one), its gather record, [`STORE_BYTES_PER_PHOTON`]
//!   of photon store, [`EDGE_BYTES_PER_PHOTON`] to find the photons near an edge, and its
//!   direct-light gains;
//! - per camera sample (path tracing): [`PATH_GAINS_PER_SAMPLE`] pixel gains;
//! - the light pass: the chunks in flight at once ([`LIGHT_GROUP_CHUNKS_PER_THREAD`] per
//!   worker, at most all of them) each hold the gains of [`CHUNK`] light paths, [`GATHERS_PER_LIGHT_PATH`] light
//!   hits each, and a hit finds about `pi (radius_scale interior_radius_scale)^2
//!   samples_per_pixel` photons (four times that, for the density policy's larger radii; never
//!   more than all of them);
//! - per camera sample in a scene with a scattering medium: a volume photon (one per sample
//!   and medium segment; counted once), its centre and radius, its store and its sums
//!   ([`VOLUME_BYTES_PER_SAMPLE`]).

use super::film::PixelGain;
use super::params::{RadiusPolicy, RenderParams};
use super::photon::camera_pass::{CameraPhoton, VolumePhoton};
use super::photon::light_pass::LIGHT_GROUP_CHUNKS_PER_THREAD;
use super::photon::photon_map::GatherPhoton;
use super::scene::{InputError, InputFault};
use super::workers::CHUNK;
use crate::store::{self, StoreKind};
use glam::Vec3;
use std::mem::size_of;

/// Store bytes per photon, build scratch included (the hash tree holds about 34 once built,
/// and keeps up to about 64 of scratch arrays for the next phase's build; the hashed grid
/// holds about 68).
pub const STORE_BYTES_PER_PHOTON: u64 = 128;
/// The light pass's running sums of one surface or volume photon: per half of the light paths
/// and per kernel ring, a gain and a count.
pub const RING_SUM_BYTES: u64 = 2 * crate::render::photon::photon_map::RING_COUNT as u64 * (12 + 4);
/// What finding the photons near an edge costs per photon: its index in the pixel lists, its
/// walls, its flags, and its global index in the list of those near an edge.
pub const EDGE_BYTES_PER_PHOTON: u64 = 4 + 8 + 4 + 4;
/// A volume photon's bytes: the record (twice, while the chunks are merged), its centre and
/// radius, its share of the volume store, and its sums per half and ring.
pub const VOLUME_BYTES_PER_SAMPLE: u64 =
    2 * size_of::<VolumePhoton>() as u64 + 16 + STORE_BYTES_PER_PHOTON + RING_SUM_BYTES;
/// Light hits that gather, per light path.
pub const GATHERS_PER_LIGHT_PATH: u64 = 4;
/// Pixel gains per camera sample of the path tracer (one per vertex of a few bounces).
pub const PATH_GAINS_PER_SAMPLE: u64 = 4;

/// The bytes a phase (`photon`) or a path-tracing pass over `pixels` pixels needs at most, in
/// the usual case, with `threads` worker threads, in a scene with a scattering medium
/// (`scattering`) or without; saturates instead of overflowing.
pub fn phase_bytes(
    pixels: u64,
    params: &RenderParams,
    photon: bool,
    scattering: bool,
    threads: u64,
) -> u64 {
    let spp = params.samples_per_pixel.max(1) as u64;
    let samples = pixels.saturating_mul(spp);
    let pixel = 5 * size_of::<Vec3>() as u64;
    let gain = size_of::<PixelGain>() as u64;
    if !photon {
        return pixels
            .saturating_mul(3 * size_of::<Vec3>() as u64)
            .saturating_add(samples.saturating_mul(PATH_GAINS_PER_SAMPLE * gain));
    }
    // Per photon: the record, its centre and radius (twice, while the chunks are merged), its
    // gather record, its share of the store, its surface limits, the light pass's sums per
    // half and ring, two gains for each of its camera samples.
    let volume = if scattering {
        VOLUME_BYTES_PER_SAMPLE
    } else {
        0
    };
    let per_sample = 2 * (size_of::<CameraPhoton>() as u64 + 16)
        + size_of::<GatherPhoton>() as u64
        + STORE_BYTES_PER_PHOTON
        + EDGE_BYTES_PER_PHOTON
        + RING_SUM_BYTES
        + 2 * gain * params.direct_samples.max(1) as u64
        + extra_sample_gains(params) * gain
        + volume;
    // Photons inside a surface may have the larger radius.
    let r = (params.radius_scale * params.interior_radius_scale) as f64;
    let density = if params.radius_policy == RadiusPolicy::Density {
        4.0
    } else {
        1.0
    };
    let found = (std::f64::consts::PI * r * r * spp as f64 * density)
        .ceil()
        .min(samples as f64)
        .max(1.0) as u64;
    let in_flight = threads
        .max(1)
        .saturating_mul(LIGHT_GROUP_CHUNKS_PER_THREAD as u64 * CHUNK as u64)
        .min(params.light_paths as u64);
    let light = in_flight
        .saturating_mul(GATHERS_PER_LIGHT_PATH)
        .saturating_mul(found.saturating_mul(gain));
    pixels
        .saturating_mul(pixel)
        .saturating_add(samples.saturating_mul(per_sample))
        .saturating_add(light)
}

/// Gains per photon sample of the extra samples through specular surfaces (`specular_samples`
/// per camera sample): one per emissive vertex each meets, on either branch of a split at
/// glass; three are counted, for the few that meet lamps.
fn extra_sample_gains(params: &RenderParams) -> u64 {
    let per_photon_sample = params.specular_samples as f64 * params.direct_samples.max(1) as f64;
    (3.0 * per_photon_sample).ceil() as u64
}

/// Refuses a renderer whose phases would hold more camera photons than its store can take
/// (`TooLarge`), or need more than `params.memory_limit` bytes (`OutOfMemory`; 0 is no
/// limit). `threads` is the renderer's worker count; `scattering`: whether the scene has a
/// scattering medium.
pub fn check(
    pixels: usize,
    params: &RenderParams,
    photon: bool,
    scattering: bool,
    threads: usize,
) -> Result<(), InputError> {
    let samples = (pixels as u64).saturating_mul(params.samples_per_pixel.max(1) as u64);
    if photon {
        let limit = match params.store.kind {
            StoreKind::HashTree => store::hash_tree::MAX_PHOTONS,
            _ => store::MAX_PHOTONS,
        } as u64;
        if samples > limit {
            return Err(InputError::too_large(format!(
                "{pixels} pixels x {} samples per pixel give up to {samples} camera photons a phase, more than the {:?} store holds ({limit})",
                params.samples_per_pixel, params.store.kind
            )));
        }
    }
    let need = phase_bytes(pixels as u64, params, photon, scattering, threads as u64);
    if params.memory_limit != 0 && need > params.memory_limit {
        return Err(InputError::new(
            InputFault::OutOfMemory,
            format!(
                "a phase of {pixels} pixels x {} samples per pixel (radius_scale {}) needs about {:.2} GiB, more than the memory limit of {:.2} GiB",
                params.samples_per_pixel,
                params.radius_scale,
                need as f64 / (1u64 << 30) as f64,
                params.memory_limit as f64 / (1u64 << 30) as f64
            ),
        ));
    }
    Ok(())
}
