//! A scene's objects, loaded and placed: each entry's mesh (loaded once however many copies
//! it has), its texture, its copies, and the BVH over all of them; and what shading needs at
//! an object hit — the surface normal and the albedo there.

use std::path::Path;

use glam::{DVec3, Vec2, Vec3};

use std::sync::OnceLock;

use crate::bvh::{
    ObjectHit, OrientedBox, Placed, SceneBvh, TriRef, oriented_proxies, reference_hit,
    world_triangles,
};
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

/// Which conservative proxies stand for the objects in the distance stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ProxyKind {
    /// The world boxes of a cut through the scene's BVH.
    Boxes,
    /// Each copy's boxes from its mesh's own BVH, turned with the copy (tighter where the
    /// budget is a few boxes a copy).
    #[default]
    Oriented,
}

impl ProxyKind {
    /// The option's name (`--proxies`).
    pub fn name(self) -> &'static str {
        match self {
            ProxyKind::Boxes => "boxes",
            ProxyKind::Oriented => "oriented",
        }
    }
}

impl std::str::FromStr for ProxyKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "boxes" => Ok(ProxyKind::Boxes),
            "oriented" => Ok(ProxyKind::Oriented),
            _ => Err(format!("unknown proxy kind '{s}' (boxes, oriented)")),
        }
    }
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
    /// Every placed triangle in f64 world units, made on first use (the exact reference's).
    world: OnceLock<Vec<([DVec3; 3], TriRef)>>,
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
        let mut scene = Scene {
            objects,
            bvh: None,
            world: OnceLock::new(),
        };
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

    /// The objects' conservative proxies within `budget` triangles (12 a box): the world
    /// boxes of a cut through the BVH ([`ProxyKind::Boxes`]) or each copy's boxes turned
    /// with it ([`ProxyKind::Oriented`]). Empty when there is no triangle.
    pub fn proxies(&self, kind: ProxyKind, budget: usize) -> Vec<OrientedBox> {
        match (kind, &self.bvh) {
            (_, None) => Vec::new(),
            (ProxyKind::Boxes, Some(b)) => b
                .proxy_boxes(budget)
                .into_iter()
                .map(OrientedBox::from_aabb)
                .collect(),
            (ProxyKind::Oriented, Some(_)) => oriented_proxies(&self.placed(), budget),
        }
    }

    /// Every placed triangle in f64 world units with its reference, in scene order (made on
    /// first use and kept: about 80 bytes a triangle).
    pub fn world(&self) -> &[([DVec3; 3], TriRef)] {
        self.world.get_or_init(|| world_triangles(&self.placed()))
    }

    /// The exact twin of the BVH's [`SceneBvh::intersect`]: every triangle tested in f64,
    /// the nearest hit with `t` in `[t_min, t_max]`, with the hit's barycentrics (for
    /// [`Scene::surface`]).
    pub fn reference_hit(&self, o: DVec3, d: DVec3, t_min: f64, t_max: f64) -> Option<ObjectHit> {
        let (t, tri) = reference_hit(self.world(), o, d, t_min, t_max)?;
        let ob = &self.objects[tri.object as usize];
        let inst = &ob.instances[tri.instance as usize];
        let [a, b, c] = ob.mesh.triangles[tri.triangle as usize]
            .map(|i| inst.world(ob.mesh.positions[i as usize]));
        // Barycentrics of the hit point (the weights of b and c), from the sub-areas.
        let (e1, e2, q) = (b - a, c - a, o + d * t - a);
        let n = e1.cross(e2);
        let nn = n.length_squared();
        let (u, v) = if nn > 0.0 {
            (q.cross(e2).dot(n) / nn, e1.cross(q).dot(n) / nn)
        } else {
            (0.0, 0.0)
        };
        Some(ObjectHit {
            t,
            tri,
            uv: [u as f32, v as f32],
        })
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
