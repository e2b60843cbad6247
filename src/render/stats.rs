//! What a renderer counts and times, in the paper's Table 1 categories.

use std::time::Instant;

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
    /// Camera and light paths cut by the depth limit (`max_depth`): 0 unless the limit is low
    /// enough to bias the image.
    pub paths_cut: u64,
    pub times: StageTimes,
    /// The last phase's store.
    pub store: crate::store::StoreStats,
}

/// Adds the seconds `f` takes to `seconds`.
pub(crate) fn timed<R>(seconds: &mut f64, f: impl FnOnce() -> R) -> R {
    let t = Instant::now();
    let r = f();
    *seconds += t.elapsed().as_secs_f64();
    r
}
