//! Building blocks of the bidirectional photon pipeline: random streams keyed by work item
//! ([`rng`]), sampling routines and shading frames ([`sampling`]), and the surface materials
//! ([`bsdf`]).

pub mod bsdf;
pub mod rng;
pub mod sampling;
