//! The bidirectional photon pipeline ([`pipeline`]), the reference path tracer ([`path`]), and
//! their building blocks:
//!
//! - [`rng`]: random streams keyed by work item;
//! - [`sampling`]: sampling routines and shading frames;
//! - [`bsdf`]: the surface materials;
//! - [`camera`]: the pinhole camera and pixel footprints;
//! - [`emitters`]: emissive triangles and point lights, chosen by power;
//! - [`film`]: the accumulated image and primary rays;
//! - [`tracer`]: the batched ray interface geometry arrives through, and a small exhaustive
//!   triangle tracer for tests.

pub mod bsdf;
pub mod camera;
pub mod capture;
pub mod emitters;
pub mod film;
pub mod medium;
pub mod path;
pub mod pipeline;
pub mod rng;
pub mod sampling;
pub mod tracer;
