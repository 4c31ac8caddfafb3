//! Generic scenes (issue 14, in progress): triangle meshes from OBJ files placed on the
//! terrain by a scene file's `[[objects]]` entries, and the obvhs BVH over the placed
//! triangles with its exact f64 twin. The joint terrain and object cast and the conservative
//! proxies the GPU module rasterizes follow; see `docs/scenes.md`.
//!
//! The paper's "Conclusion and future work": the method "does not exclude the use of additional
//! spatial subdivision algorithms — this would be useful to accelerate the ray casting of
//! generic scenes".

mod bvh;
mod mesh;
mod place;
mod scene;

pub use bvh::{
    BoxFrame, BvhStats, ObjectHit, OrientedBox, Placed, SceneBvh, TriRef, box_entry,
    oriented_proxies, reference_hit, world_triangles,
};
pub use mesh::{Mesh, MeshError, Texture};
pub use place::{Instance, MAX_COPIES, ObjectSpec, PlaceError, Scatter};
pub use scene::{Object, ProxyKind, Scene, SceneError, SurfacePoint};
