//! Where a scene's objects stand: the `[[objects]]` entries of a scene file, and the
//! instances they make on a terrain.
//!
//! ```toml
//! [[objects]]
//! model = "../data/meshes/spot_triangulated.obj"   # relative to the scene file
//! texture = "../data/meshes/spot_texture.png"      # optional: overrides the material's
//! scale = 40.0              # uniform, world units per model unit (default 1)
//! yaw = 30.0                # degrees about +y, right-hand rule (+x turns toward -z); default 0
//! position = [x, z]         # world x/z of the model's origin; its y = the terrain there + lift
//! # or: scatter = { count = 500, seed = 7, min_gap = 2.0 }   # random positions and yaws
//! lift = 0.0                # above the ground (default 0)
//! ```
//!
//! A scattered object's copies keep `min_gap` world units between their footprints (the
//! circles about their origins that hold the scaled model's vertices); positions and yaws are
//! a hash of `(seed, copy)`, so a scene places the same objects on every machine.

use std::path::PathBuf;

use glam::{DVec3, Vec3};

/// One `[[objects]]` entry of a scene file.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// The OBJ file, relative to the scene file.
    pub model: PathBuf,
    /// A texture for the model, relative to the scene file (else its material's, if any).
    pub texture: Option<PathBuf>,
    /// World units per model unit.
    #[serde(default = "one")]
    pub scale: f64,
    /// Degrees about +y (right-hand rule: +x turns toward -z).
    #[serde(default)]
    pub yaw: f64,
    /// World x and z of the model's origin.
    pub position: Option<[f64; 2]>,
    /// Copies at random positions instead.
    pub scatter: Option<Scatter>,
    /// Height of the model's origin above the ground.
    #[serde(default)]
    pub lift: f64,
}

fn one() -> f64 {
    1.0
}

/// Random copies of an object.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scatter {
    /// How many.
    pub count: u32,
    /// Seed of their positions and yaws.
    pub seed: u64,
    /// World units kept free between two copies' footprints.
    #[serde(default)]
    pub min_gap: f64,
}

/// At most this many copies an entry (the BVH holds every copy's triangles).
pub const MAX_COPIES: u32 = 1_000_000;

/// An object entry that cannot be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaceError {
    /// A value out of range, or `position` and `scatter` both or neither.
    #[error("object {index} ({model}): {message}")]
    Bad {
        /// Which entry (1-based).
        index: usize,
        /// Its model, as written.
        model: String,
        /// What is wrong.
        message: String,
    },
}

/// One placed copy of a model: `world = position + R_y(yaw) (scale p)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    /// Where the model's origin stands (world units).
    pub position: DVec3,
    /// Radians about +y, right-hand rule.
    pub yaw: f64,
    /// World units per model unit.
    pub scale: f64,
}

impl Instance {
    /// A model point in world units.
    pub fn world(&self, p: Vec3) -> DVec3 {
        self.world_f64(p.as_dvec3())
    }
    /// [`Instance::world`] of a point given in f64 model units.
    pub fn world_f64(&self, p: DVec3) -> DVec3 {
        let (s, c) = self.yaw.sin_cos();
        let q = p * self.scale;
        // About +y by the right-hand rule: +x goes to (cos, 0, -sin).
        DVec3::new(c * q.x + s * q.z, q.y, -s * q.x + c * q.z) + self.position
    }
    /// A model direction (a normal) in world units, unnormalised (uniform scale keeps normals
    /// normal).
    pub fn world_dir(&self, n: Vec3) -> DVec3 {
        let (s, c) = self.yaw.sin_cos();
        let n = n.as_dvec3();
        DVec3::new(c * n.x + s * n.z, n.y, -s * n.x + c * n.z)
    }
}

/// SplitMix64: the scatter's only source of randomness.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A uniform number in `[0, 1)` from a hash.
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl ObjectSpec {
    /// Checks the entry (`index` is its 1-based place in the scene, for messages).
    pub fn validate(&self, index: usize) -> Result<(), PlaceError> {
        let bad = |message: String| PlaceError::Bad {
            index,
            model: self.model.display().to_string(),
            message,
        };
        if !(self.scale > 0.0 && self.scale.is_finite()) {
            return Err(bad(format!("scale must be positive, got {}", self.scale)));
        }
        if !self.yaw.is_finite() || !self.lift.is_finite() {
            return Err(bad("yaw and lift must be finite".into()));
        }
        match (&self.position, &self.scatter) {
            (Some(_), Some(_)) => Err(bad("give position or scatter, not both".into())),
            (None, None) => Err(bad("give position = [x, z] or scatter = { ... }".into())),
            (Some(p), None) if !p.iter().all(|v| v.is_finite()) => {
                Err(bad("position must be finite".into()))
            }
            (None, Some(s)) if s.count == 0 || s.count > MAX_COPIES => Err(bad(format!(
                "scatter count must be 1..={MAX_COPIES}, got {}",
                s.count
            ))),
            (None, Some(s)) if !(s.min_gap >= 0.0 && s.min_gap.is_finite()) => Err(bad(format!(
                "scatter min_gap must be zero or more, got {}",
                s.min_gap
            ))),
            _ => Ok(()),
        }
    }

    /// The copies of this entry on a field of `extent` (world x and z, from 0) whose ground
    /// height at world `(x, z)` is `ground(x, z)`. `radius` is the model's footprint radius
    /// in model units (the largest horizontal distance of a vertex from its origin). A
    /// `position` outside the field, or a scatter that cannot keep its gap, is an error.
    pub fn place(
        &self,
        index: usize,
        extent: [f64; 2],
        radius: f64,
        ground: &dyn Fn(f64, f64) -> f64,
    ) -> Result<Vec<Instance>, PlaceError> {
        self.validate(index)?;
        let bad = |message: String| PlaceError::Bad {
            index,
            model: self.model.display().to_string(),
            message,
        };
        let at = |x: f64, z: f64, yaw: f64| Instance {
            position: DVec3::new(x, ground(x, z) + self.lift, z),
            yaw,
            scale: self.scale,
        };
        if let Some([x, z]) = self.position {
            if !(0.0..=extent[0]).contains(&x) || !(0.0..=extent[1]).contains(&z) {
                return Err(bad(format!(
                    "position [{x}, {z}] is outside the field (0..{} x 0..{})",
                    extent[0], extent[1]
                )));
            }
            return Ok(vec![at(x, z, self.yaw.to_radians())]);
        }
        let Some(s) = self.scatter else {
            return Err(bad("give position = [x, z] or scatter = { ... }".into()));
        };
        // Rejection sampling on a grid of cells no smaller than the spacing, so a candidate is
        // checked against the copies of its 3x3 cells only; no more cells than about four a
        // copy, so a small gap on a large field costs no more memory than the copies.
        let spacing = 2.0 * radius * self.scale + s.min_gap;
        let per_copy = (extent[0] * extent[1] / (4.0 * f64::from(s.count))).sqrt();
        let cell = spacing
            .max(per_copy)
            .max(extent[0].max(extent[1]) / 4096.0)
            .max(1e-9);
        let (gw, gd) = (
            (extent[0] / cell).ceil().max(1.0) as usize,
            (extent[1] / cell).ceil().max(1.0) as usize,
        );
        let mut grid: Vec<Vec<u32>> = if spacing > 0.0 {
            vec![Vec::new(); gw * gd]
        } else {
            Vec::new()
        };
        let slot = |x: f64, z: f64| {
            let c = ((x / cell) as usize).min(gw - 1);
            let r = ((z / cell) as usize).min(gd - 1);
            (c, r)
        };
        let mut out: Vec<Instance> = Vec::with_capacity(s.count as usize);
        let tries = 64 * u64::from(s.count);
        let mut k = 0u64;
        while out.len() < s.count as usize {
            if k >= tries {
                return Err(bad(format!(
                    "scatter placed only {} of {} copies {} apart on this field",
                    out.len(),
                    s.count,
                    spacing
                )));
            }
            let h = mix(s.seed ^ mix(k));
            k += 1;
            let x = unit(h) * extent[0];
            let z = unit(mix(h)) * extent[1];
            let yaw = unit(mix(h ^ 0x5CA7)) * std::f64::consts::TAU;
            if spacing > 0.0 && !grid.is_empty() {
                let (c, r) = slot(x, z);
                let near = (r.saturating_sub(1)..(r + 2).min(gd)).any(|rr| {
                    (c.saturating_sub(1)..(c + 2).min(gw)).any(|cc| {
                        grid[rr * gw + cc].iter().any(|&j| {
                            let p = out[j as usize].position;
                            (p.x - x).hypot(p.z - z) < spacing
                        })
                    })
                });
                if near {
                    continue;
                }
                grid[r * gw + c].push(out.len() as u32);
            }
            out.push(at(x, z, yaw));
        }
        Ok(out)
    }
}
