//! # bpm: backward photon mapping
//!
//! Camera photons with integration spheres, stored in the tree of hash tables of Zhdanov et al.
//! ("Using Multilevel Hash Tables to Speed up Rendering", 2023), and queried by points (light
//! hits) and segments (light paths through media).
//!
//! - [`geom`]: boxes, segments and the two exact predicates every store shares.
//! - [`store`]: the [`PhotonStore`] trait and its kinds: [`StoreKind::HashTree`] (the paper's),
//!   [`StoreKind::KdTree`], [`StoreKind::HashedGrid`] and [`StoreKind::BruteForce`] (the oracle).
//! - [`render`]: the bidirectional photon pipeline and the reference path tracer, with their
//!   building blocks (random streams, sampling, materials, camera, emitters, the tracer
//!   interface).
//! - [`ffi`]: the C ABI (`include/bpm.h`).

pub mod ffi;
pub mod geom;
pub mod render;
pub mod store;
#[cfg(test)]
mod test_rng;

pub use geom::{Segment, SegmentHit};
pub use store::{
    build_store, BuildError, PhotonStore, Queries, StoreKind, StoreParams, StoreStats,
};
