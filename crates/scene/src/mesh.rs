//! Triangle meshes from Wavefront OBJ files (`tobj`): every model of the file merged into one
//! mesh, faces triangulated, one index per corner (positions, normals and UVs indexed
//! together), and the diffuse texture of the first material that names one. Everything is
//! checked on load, so a mesh that loads is safe to place, build a BVH over and shade: indices
//! in range, finite coordinates, at least one face, per-corner arrays of matching length.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

/// A mesh that cannot be loaded: one variant per failure, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The OBJ (or a file it names) cannot be read or parsed.
    #[error("{}: cannot load the OBJ: {cause}", path.display())]
    Obj {
        /// The OBJ file.
        path: PathBuf,
        /// What `tobj` reported.
        cause: tobj::LoadError,
    },
    /// The file parses but is not a usable mesh.
    #[error("{}: {message}", path.display())]
    Bad {
        /// The OBJ file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The material library the OBJ names cannot be read or parsed.
    #[error("{}: cannot load its material library: {cause}", path.display())]
    Material {
        /// The OBJ file.
        path: PathBuf,
        /// What `tobj` reported.
        cause: tobj::LoadError,
    },
    /// The texture its material names cannot be read or decoded.
    #[error("{}: texture {}: {cause}", obj.display(), texture.display())]
    Texture {
        /// The OBJ file.
        obj: PathBuf,
        /// The texture file, as resolved.
        texture: PathBuf,
        /// Why.
        cause: image::ImageError,
    },
}

/// An RGBA8 image, row 0 at the top (`v = 1`).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// `width * height` texels, row-major.
    pub rgba: Vec<[u8; 4]>,
}

impl Texture {
    /// Reads and decodes an image file (PNG, JPEG, TIFF) into RGBA8.
    pub fn load(path: &Path) -> Result<Self, image::ImageError> {
        let img = image::ImageReader::open(path)
            .map_err(image::ImageError::IoError)?
            .with_guessed_format()
            .map_err(image::ImageError::IoError)?
            .decode()?
            .into_rgba8();
        let (width, height) = img.dimensions();
        let rgba = img.pixels().map(|p| p.0).collect();
        Ok(Texture {
            width,
            height,
            rgba,
        })
    }

    /// The texel nearest to `uv` (wrapped into the unit square; `v = 0` is the bottom row, as
    /// OBJ's texture coordinates have it).
    pub fn nearest(&self, uv: Vec2) -> [u8; 4] {
        let wrap = |x: f32| {
            let f = x - x.floor();
            if f.is_finite() { f } else { 0.0 }
        };
        let (u, v) = (wrap(uv.x), wrap(uv.y));
        let x = ((u * self.width as f32) as u32).min(self.width - 1);
        let y = (((1.0 - v) * self.height as f32) as u32).min(self.height - 1);
        self.rgba[(y * self.width + x) as usize]
    }
}

/// A triangle mesh in model units.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Per-vertex normals (as the file gives them, not renormalised), or empty.
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates, or empty.
    pub uvs: Vec<Vec2>,
    /// Triangles: three indices into the vertex arrays each.
    pub triangles: Vec<[u32; 3]>,
    /// The diffuse texture of the file's material, where it names one.
    pub texture: Option<Texture>,
}

impl Mesh {
    /// Loads `path`; every problem is an error naming the file.
    pub fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
        let bad = |message: String| MeshError::Bad {
            path: path.to_path_buf(),
            message,
        };
        // `tobj` reads the file by path; a missing file would be reported by it too, but this
        // says so plainly.
        if !path.is_file() {
            return Err(bad("no such file".into()));
        }
        let options = tobj::LoadOptions {
            single_index: true,
            triangulate: true,
            ignore_points: true,
            ignore_lines: true,
        };
        let (models, materials) =
            tobj::load_obj(path, &options).map_err(|cause| MeshError::Obj {
                path: path.to_path_buf(),
                cause,
            })?;
        let mut mesh = Mesh {
            positions: Vec::new(),
            normals: Vec::new(),
            uvs: Vec::new(),
            triangles: Vec::new(),
            texture: None,
        };
        // Normals and UVs are kept only when every model has them.
        let all_normals = models.iter().all(|m| !m.mesh.normals.is_empty());
        let all_uvs = models.iter().all(|m| !m.mesh.texcoords.is_empty());
        let mut material = None;
        for model in &models {
            let m = &model.mesh;
            let name = &model.name;
            if m.positions.len() % 3 != 0 {
                return Err(bad(format!("model {name}: positions not in threes")));
            }
            let n = m.positions.len() / 3;
            if all_normals && m.normals.len() != 3 * n {
                return Err(bad(format!(
                    "model {name}: {} normal components for {n} vertices",
                    m.normals.len()
                )));
            }
            if all_uvs && m.texcoords.len() != 2 * n {
                return Err(bad(format!(
                    "model {name}: {} texture coordinates for {n} vertices",
                    m.texcoords.len()
                )));
            }
            if m.indices.len() % 3 != 0 {
                return Err(bad(format!("model {name}: a face is not a triangle")));
            }
            let base = mesh.positions.len();
            if base + n > u32::MAX as usize {
                return Err(bad("more than 2^32 vertices".into()));
            }
            for (i, p) in m.positions.chunks_exact(3).enumerate() {
                let v = Vec3::new(p[0], p[1], p[2]);
                if !v.is_finite() {
                    return Err(bad(format!(
                        "model {name}: vertex {} is not finite ({v})",
                        i + 1
                    )));
                }
                mesh.positions.push(v);
            }
            if all_normals {
                for (i, p) in m.normals.chunks_exact(3).enumerate() {
                    let v = Vec3::new(p[0], p[1], p[2]);
                    if !v.is_finite() {
                        return Err(bad(format!("model {name}: normal {} is not finite", i + 1)));
                    }
                    mesh.normals.push(v);
                }
            }
            if all_uvs {
                for (i, p) in m.texcoords.chunks_exact(2).enumerate() {
                    let v = Vec2::new(p[0], p[1]);
                    if !v.is_finite() {
                        return Err(bad(format!(
                            "model {name}: texture coordinate {} is not finite",
                            i + 1
                        )));
                    }
                    mesh.uvs.push(v);
                }
            }
            for t in m.indices.chunks_exact(3) {
                let mut tri = [0u32; 3];
                for (k, &i) in t.iter().enumerate() {
                    if i as usize >= n {
                        return Err(bad(format!(
                            "model {name}: index {} past its {n} vertices",
                            i + 1
                        )));
                    }
                    tri[k] = (base + i as usize) as u32;
                }
                mesh.triangles.push(tri);
            }
            if material.is_none() {
                material = m.material_id;
            }
        }
        if mesh.triangles.is_empty() {
            return Err(bad("no faces".into()));
        }
        // The diffuse texture of the first material that names one. A material library the
        // file names but that cannot be read is an error, like a missing texture.
        let materials = match materials {
            Ok(m) => m,
            Err(cause) if names_mtllib(path) => {
                return Err(MeshError::Material {
                    path: path.to_path_buf(),
                    cause,
                });
            }
            Err(_) => Vec::new(),
        };
        let texture = material
            .and_then(|i| materials.get(i))
            .into_iter()
            .chain(materials.iter())
            .find_map(|m| m.diffuse_texture.clone());
        if let Some(name) = texture {
            let file = path.parent().unwrap_or(Path::new(".")).join(name.trim());
            mesh.texture = Some(Texture::load(&file).map_err(|cause| MeshError::Texture {
                obj: path.to_path_buf(),
                texture: file,
                cause,
            })?);
        }
        Ok(mesh)
    }

    /// The smallest box holding every vertex: (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }
}

/// Whether the OBJ at `path` names a material library (an `mtllib` statement).
fn names_mtllib(path: &Path) -> bool {
    std::fs::read_to_string(path).is_ok_and(|text| {
        text.lines().any(|l| {
            l.trim_start()
                .strip_prefix("mtllib")
                .is_some_and(|r| r.starts_with(char::is_whitespace))
        })
    })
}
