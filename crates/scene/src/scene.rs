//! A scene's objects, loaded and placed: each entry's mesh (loaded once however many copies
//! it has), its texture, its copies, and the BVH over all of them; and what shading needs at
//! an object hit — the surface normal and the albedo there.

use std::path::Path;

use glam::{DVec3, Vec2, Vec3};

use crate::bvh::{ObjectHit, Placed, SceneBvh};
use crate::{Instance, Mesh, MeshError, ObjectSpec, PlaceError, Texture};

/// Why a scene's objects cannot be loaded: the entry and the file at fault.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A model cannot be loaded.
    #[error("object {index}: {cause}")]
    Mesh {
        /// The entry (1-based).
        index: usize,
        /// What is wrong with its file.
        cause: MeshError,
    },
    /// A texture the entry names cannot be loaded.
    #[error("object {index}: texture {}: {cause}", path.display())]
    Texture {
        /// The entry (1-based).
        index: usize,
        /// The texture file, as resolved.
        path: std::path::PathBuf,
        /// Why.
        cause: image::ImageError,
    },
    /// An entry cannot be placed.
    #[error(transparent)]
    Place(#[from] PlaceError),
}

/// One entry's mesh, texture and copies.
pub struct Object {
    /// The mesh in model units.
    pub mesh: Mesh,
    /// Its texture: the entry's, else its material's.
    pub texture: Option<Texture>,
    /// Its copies.
    pub instances: Vec<Instance>,
}

/// The placed objects of a scene and their BVH.
pub struct Scene {
    /// The objects, in the scene file's order.
    pub objects: Vec<Object>,
    /// The BVH over every copy (`None`: no triangle at all).
    pub bvh: Option<SceneBvh>,
}

/// The surface at an object hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Unit normal in world units, facing the ray (`dot(normal, d) <= 0`).
    pub normal: DVec3,
    /// The texture's texel there (sRGB bytes, as stored; the shading decodes them), or
    /// `None` for an untextured object.
    pub texel: Option<[u8; 4]>,
}

impl Scene {
    /// Loads and places `specs` (paths relative to `base`, the scene file's folder) on a
    /// field of `extent` whose ground is `ground(x, z)`. Errors name the entry and the file.
    pub fn load(
        specs: &[ObjectSpec],
        base: &Path,
        extent: [f64; 2],
        ground: &dyn Fn(f64, f64) -> f64,
    ) -> Result<Scene, SceneError> {
        let mut objects = Vec::with_capacity(specs.len());
        for (i, spec) in specs.iter().enumerate() {
            let index = i + 1;
            spec.validate(index)?;
            let mesh = Mesh::load_obj(&base.join(&spec.model))
                .map_err(|cause| SceneError::Mesh { index, cause })?;
            let texture = match &spec.texture {
                Some(t) => {
                    let path = base.join(t);
                    Some(Texture::load(&path).map_err(|cause| SceneError::Texture {
                        index,
                        path,
                        cause,
                    })?)
                }
                None => mesh.texture.clone(),
            };
            let radius = mesh
                .positions
                .iter()
                .map(|p| f64::from(p.x.hypot(p.z)))
                .fold(0.0, f64::max);
            let instances = spec.place(index, extent, radius, ground)?;
            objects.push(Object {
                mesh,
                texture,
                instances,
            });
        }
        let mut scene = Scene { objects, bvh: None };
        scene.bvh = SceneBvh::build(&scene.placed());
        Ok(scene)
    }

    /// Every object as the BVH functions take them.
    pub fn placed(&self) -> Vec<Placed<'_>> {
        self.objects
            .iter()
            .map(|o| Placed {
                mesh: &o.mesh,
                instances: &o.instances,
            })
            .collect()
    }

    /// The surface at `hit` of a ray along `d`: the mesh's normals blended by the hit's
    /// barycentrics where it has them (else the face's normal), turned to face the ray; the
    /// texture's nearest texel at the blended UVs where there are both.
    pub fn surface(&self, hit: &ObjectHit, d: DVec3) -> SurfacePoint {
        let o = &self.objects[hit.tri.object as usize];
        let inst = &o.instances[hit.tri.instance as usize];
        let [a, b, c] = o.mesh.triangles[hit.tri.triangle as usize].map(|i| i as usize);
        let [u, v] = hit.uv;
        let w = 1.0 - u - v;
        let face = {
            let p = |i: usize| inst.world(o.mesh.positions[i]);
            (p(b) - p(a)).cross(p(c) - p(a)).normalize_or_zero()
        };
        let n = if o.mesh.normals.is_empty() {
            face
        } else {
            let m = &o.mesh.normals;
            let blended: Vec3 = m[a] * w + m[b] * u + m[c] * v;
            let n = inst.world_dir(blended).normalize_or_zero();
            if n == DVec3::ZERO { face } else { n }
        };
        let normal = if n.dot(d) > 0.0 { -n } else { n };
        let texel = match &o.texture {
            Some(t) if !o.mesh.uvs.is_empty() => {
                let uv: Vec2 = o.mesh.uvs[a] * w + o.mesh.uvs[b] * u + o.mesh.uvs[c] * v;
                Some(t.nearest(uv))
            }
            _ => None,
        };
        SurfacePoint { normal, texel }
    }
}
