//! Rendering: the bidirectional photon pipeline ([`photon`]) and the reference path tracer
//! ([`path`]) over one [`Scene`], both driven by the same bounce loop ([`wavefront`]).
//!
//! - [`scene`]: the scene (camera, materials, emitters, media, tracer) and its checks;
//! - [`input`]: why an input was refused;
//! - [`params`]: the render parameters and their checks;
//! - [`stats`]: counts and stage times;
//! - [`rng`]: random streams keyed by work item;
//! - [`sampling`]: sampling routines and shading frames;
//! - [`bsdf`]: the surface materials;
//! - [`shading`]: a hit's material, with the texture colour the tracer reports;
//! - [`camera`]: the pinhole camera and pixel footprints;
//! - [`emitters`]: emissive triangles and point lights, chosen by power;
//! - [`medium`]: homogeneous media;
//! - [`film`]: the accumulated image and primary rays;
//! - [`memory`]: a phase's memory, estimated and bounded at create;
//! - [`capture`]: one phase's store workload, for outside benchmarks;
//! - [`tracer`]: the batched ray interface geometry arrives through, and a small exhaustive
//!   triangle tracer for tests.

pub mod bsdf;
pub mod camera;
pub mod capture;
pub mod emitters;
pub mod film;
pub mod input;
pub mod medium;
pub mod memory;
pub mod params;
pub mod path;
pub mod photon;
pub(crate) mod rays;
pub mod rng;
pub mod sampling;
pub mod scene;
pub mod shading;
pub mod stats;
pub mod tracer;
pub(crate) mod wavefront;
pub(crate) mod workers;

pub use input::{InputError, InputFault};
pub use params::{RadiusPolicy, RenderParams};
pub use path::PathTracer;
pub use photon::Renderer;
pub use scene::{Material, Scene};
pub use stats::{RenderStats, StageTimes};
pub use workers::ProgressFn;

use crate::store::BuildError;
use tracer::TraceError;

/// Why a phase (or a path-tracing pass) failed.
#[derive(Debug)]
pub enum RenderError {
    /// The tracer failed a batch, or returned a hit the renderer cannot use.
    Trace(TraceError),
    /// The photon store refused the phase's photons.
    Store(BuildError),
    /// The progress callback cancelled the phase.
    Cancelled,
}

impl From<workers::Cancelled> for RenderError {
    fn from(_: workers::Cancelled) -> RenderError {
        RenderError::Cancelled
    }
}
