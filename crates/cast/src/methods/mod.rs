//! The traversal methods, one module each, all on the same surface tests.

pub mod coherence;
pub mod naive;
pub mod quadtree;
pub mod raster;
