//! Scene files (`configs/*.toml`): which pack, what effects, the fog, where the camera is.
//!
//! ```toml
//! pack = "../out/puget_sound.hcf"          # relative to the scene file
//! effects = ["normals", "sky", "fog"]      # not listed = not computed, not loaded
//! fog_distance = 800000.0                  # default: five times the field's larger extent
//! [camera]
//! eye = [81920.0, 86000.0, 213000.0]
//! target = [81920.0, 2190.0, 73700.0]
//! fov = 45.0
//! [[objects]]                              # any number; paths relative to the scene file
//! model = "../data/meshes/spot_triangulated.obj"
//! scale = 40.0                             # world units per model unit
//! yaw = 30.0                               # degrees about +y (+x turns toward -z)
//! position = [81920.0, 73700.0]            # x, z; y = the ground there + lift
//! # or: scatter = { count = 500, seed = 7, min_gap = 2.0 }
//! ```

use std::path::{Path, PathBuf};

use hc_cast::Effect;

use crate::error::SessionError;

/// A scene file's contents.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// The pack, relative to the scene file.
    pub pack: PathBuf,
    /// Effects to compute; anything not listed is neither computed nor loaded.
    pub effects: Vec<Effect>,
    /// Fog distance (world units) when `fog` is listed.
    pub fog_distance: Option<f32>,
    /// The camera.
    pub camera: Option<SceneCamera>,
    /// Objects on the terrain (`[[objects]]`; schema: `hc_scene::ObjectSpec`).
    #[serde(default)]
    pub objects: Vec<hc_scene::ObjectSpec>,
}

/// A scene's camera.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneCamera {
    /// Eye (world units).
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Vertical field of view in degrees (default 45).
    #[serde(default = "default_fov")]
    pub fov: f64,
}

fn default_fov() -> f64 {
    45.0
}

impl SceneFile {
    /// Reads and checks a scene file; errors name it.
    pub fn load(path: &Path) -> Result<Self, SessionError> {
        let text = std::fs::read_to_string(path).map_err(|cause| SessionError::Scene {
            path: path.to_path_buf(),
            cause,
        })?;
        let s: SceneFile = toml::from_str(&text).map_err(|e| SessionError::SceneSyntax {
            path: path.to_path_buf(),
            message: e.message().to_string(),
        })?;
        if let Some(f) = s.fog_distance
            && !(f > 0.0 && f.is_finite())
        {
            return Err(SessionError::SceneSyntax {
                path: path.to_path_buf(),
                message: format!("fog_distance must be positive, got {f}"),
            });
        }
        if let Some(c) = &s.camera
            && (c.eye == c.target || !c.eye.iter().chain(&c.target).all(|v| v.is_finite()))
        {
            return Err(SessionError::SceneSyntax {
                path: path.to_path_buf(),
                message: "camera: eye and target must be two finite points".into(),
            });
        }
        Ok(s)
    }

    /// The pack's path, resolved against the scene file at `scene_path`.
    pub fn pack_path(&self, scene_path: &Path) -> PathBuf {
        scene_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.pack)
    }
}
