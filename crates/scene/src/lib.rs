//! Generic scenes (issue 14, in progress): triangle meshes from OBJ files placed on the
//! terrain by a scene file's `[[objects]]` entries. The BVH over the placed triangles and the
//! conservative proxies the GPU module rasterizes follow; see `ARCHITECTURE.md`, "Scenes".
//!
//! The paper's "Conclusion and future work": the method "does not exclude the use of additional
//! spatial subdivision algorithms — this would be useful to accelerate the ray casting of
//! generic scenes".

mod mesh;
mod place;

pub use mesh::{Mesh, MeshError, Texture};
pub use place::{Instance, MAX_COPIES, ObjectSpec, PlaceError, Scatter};
