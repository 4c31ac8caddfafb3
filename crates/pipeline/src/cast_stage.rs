//! The cast stage: a frame's tiles on the job system, each cast and shaded by
//! `hc_cast::Frame::render_tile_local` into the tile's own buffer.

use hc_cast::objects::ShadowBound;
use hc_cast::{
    AnyField, Drape, Frame, Kernel, ObjectStart, Objects, RasterStats, RenderParams, Shading,
    TileRaster, with_field,
};
use hc_field::{CellMipmap, HeightField, MaxPyramid, ShadowMask, Texture};
use hc_jobs::{JobError, JobSystem};

use crate::stages::{CastStage, StageError};
use crate::workspace::Workspace;

/// Casts workspaces on a [`JobSystem`] of `cast-i` threads. It holds what does not change
/// from frame to frame (the field, the profile's tile size and reconstruction distance, the
/// texture and shadow mask); everything else comes with the workspace's view.
pub struct TileCaster<'a> {
    field: AnyField<'a>,
    cell: f32,
    extent: [f32; 2],
    jobs: JobSystem,
    /// Render profiles by index (`View::profile`); the first is the one it was made with.
    profiles: Vec<RenderParams>,
    /// Their names, shared with the workspaces that were cast by them.
    names: Vec<std::sync::Arc<str>>,
    shading: Shading,
    texture: Option<&'a Texture>,
    shadow_mask: Option<&'a ShadowMask>,
    kernel: Kernel,
    /// The scene's objects, where their search starts, and where they may shadow the
    /// terrain under this caster's sun.
    objects: Option<(
        std::sync::Arc<hc_scene::Scene>,
        ObjectStart,
        Option<ShadowBound>,
    )>,
    /// The pyramid the `tiles` source rasterizes in the casting jobs, with the field's lowest
    /// height, and its levels as opened (by level number).
    pyramid: Option<&'a MaxPyramid>,
    h_min: f32,
    rasters: Vec<Option<TileRaster<'a>>>,
}

impl<'a> TileCaster<'a> {
    /// A caster of `field` (with its cell `mipmap`) by `params` on `threads` workers.
    pub fn new(
        field: &'a HeightField,
        mipmap: &'a CellMipmap,
        params: RenderParams,
        threads: usize,
    ) -> Result<Self, JobError> {
        let (h_min, h_max) = field.height_range();
        Ok(TileCaster {
            field: AnyField::new(field, mipmap),
            cell: field.cell() as f32,
            extent: [
                (field.width().max(2) - 1) as f32,
                (field.depth().max(2) - 1) as f32,
            ],
            jobs: JobSystem::new("cast", threads)?,
            names: vec![params.name.as_str().into()],
            profiles: vec![params],
            shading: Shading::for_range(h_min, h_max),
            texture: None,
            shadow_mask: None,
            kernel: Kernel::Auto,
            objects: None,
            pyramid: None,
            h_min,
            rasters: Vec::new(),
        })
    }

    /// Lets the casting jobs rasterize their tiles' starts from `pyramid` (the `tiles`
    /// source: frames whose distance buffer says `in_tiles`).
    pub fn with_pyramid(mut self, pyramid: &'a MaxPyramid) -> Self {
        self.rasters = (0..=pyramid.len()).map(|_| None).collect();
        self.pyramid = Some(pyramid);
        self
    }

    /// Opens the level-`level` rasterizer if it is not yet.
    fn open_raster(&mut self, level: usize) -> Result<(), StageError> {
        let Some(pyramid) = self.pyramid else {
            return Err("the frame's starts are to be rasterized in its tiles, but the caster has no pyramid".into());
        };
        let missing = || format!("no pyramid level {level} (levels 1..={})", pyramid.len());
        let slot = self.rasters.get_mut(level).ok_or_else(missing)?;
        if slot.is_none() {
            *slot = TileRaster::new(pyramid, level, self.cell, self.h_min);
        }
        if slot.is_none() {
            return Err(missing().into());
        }
        Ok(())
    }

    /// Casts `scene`'s objects with the terrain, their search starting `from` there;
    /// `proxies` (the distance stage's) bound where they may shadow it. Call it after
    /// anything that sets the sun ([`TileCaster::with_shadow_mask`]).
    pub fn with_objects(
        mut self,
        scene: std::sync::Arc<hc_scene::Scene>,
        from: ObjectStart,
        proxies: &[hc_scene::OrientedBox],
    ) -> Self {
        self.set_objects(scene, from, proxies);
        self
    }

    /// [`TileCaster::with_objects`] on a caster in place (new proxies or a new start).
    pub fn set_objects(
        &mut self,
        scene: std::sync::Arc<hc_scene::Scene>,
        from: ObjectStart,
        proxies: &[hc_scene::OrientedBox],
    ) {
        let bound = ShadowBound::new(proxies, self.shading.sun);
        self.objects = Some((scene, from, bound));
    }

    /// Drapes `texture` (used by frames whose effects list `texture`).
    pub fn with_texture(mut self, texture: &'a Texture) -> Self {
        self.texture = Some(texture);
        self
    }

    /// Hands the casters the pack's baked normals (read by the `baked` normal source; other
    /// sources never touch their pages).
    pub fn with_normals(mut self, normals: &'a hc_field::NormalMap) -> Self {
        self.field = self.field.with_normals(normals);
        self
    }

    /// Uses a baked shadow mask (frames listing `baked-shadows`); shading then takes the sun it
    /// was baked for, since the mask holds for that sun only.
    pub fn with_shadow_mask(mut self, mask: &'a ShadowMask) -> Self {
        self.shading.sun = glam::Vec3::from(mask.sun().dir());
        self.shadow_mask = Some(mask);
        self
    }

    /// Casts primary rays with `kernel` (the default, [`Kernel::Auto`], is the fastest this
    /// CPU runs; the image is the same).
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// The kernel that casts, as resolved on this CPU.
    pub fn kernel(&self) -> Kernel {
        self.kernel.resolve()
    }

    /// More profiles, indexed by `View::profile` from 1 on (a view naming an index past the
    /// table takes the first).
    pub fn with_profiles(mut self, more: impl IntoIterator<Item = RenderParams>) -> Self {
        for p in more {
            self.names.push(p.name.as_str().into());
            self.profiles.push(p);
        }
        self
    }

    /// The number of worker threads.
    pub fn threads(&self) -> usize {
        self.jobs.threads()
    }

    /// The render parameters it was made with (profile 0).
    pub fn params(&self) -> &RenderParams {
        &self.profiles[0]
    }
}

impl CastStage for TileCaster<'_> {
    fn cast(&mut self, ws: &mut Workspace) -> Result<(), StageError> {
        let view = ws.view;
        let cam = &ws.view.camera;
        let k = usize::from(view.profile);
        let k = if k < self.profiles.len() { k } else { 0 };
        // The `tiles` source: the level each job rasterizes its tile's starts from.
        let tiles_level = ws
            .distance
            .in_tiles
            .filter(|_| view.method.needs_distance());
        if let Some(level) = tiles_level {
            self.open_raster(level)?;
        }
        let params = &self.profiles[k];
        // A shared name, not a copy: nothing is allocated per frame.
        ws.profile_name = Some(self.names[k].clone());
        if view.effects.texture && self.texture.is_none() {
            return Err("effect 'texture' is on but the caster has no texture".into());
        }
        if view.effects.baked_shadows && self.shadow_mask.is_none() {
            return Err("effect 'baked-shadows' is on but the caster has no shadow mask".into());
        }
        ws.color
            .layout(cam.width, cam.height, params.tile, view.method.columns());
        let surface = params.recon(view.surface, cam.fov_y, cam.height, self.cell);
        let drape = match (view.effects.texture, self.texture) {
            (true, Some(texture)) => Some(Drape {
                texture,
                extent: self.extent,
                pixel_angle: (2.0 * (cam.fov_y * 0.5).tan() / f64::from(cam.height)) as f32,
                cell: self.cell,
                mip_bias: params.mip_bias,
            }),
            _ => None,
        };
        let dist = view.method.needs_distance().then_some(&ws.distance);
        let raster = tiles_level
            .and_then(|level| self.rasters[level].as_ref())
            .map(|r| r.frame(cam, params.margin_scale));
        let shadow_mask = self.shadow_mask.filter(|_| view.effects.baked_shadows);
        with_field!(&self.field, f => {
            let frame = Frame {
                field: f,
                cam,
                method: view.method,
                surface,
                dist,
                shading: Shading {
                    normals: params.normals,
                    ..self.shading
                },
                rays: cam.rays(),
                effects: view.effects,
                drape,
                shadow_mask,
                kernel: self.kernel,
                objects: self
                    .objects
                    .as_ref()
                    .map(|(scene, from, shadows)| Objects {
                        scene,
                        from: *from,
                        shadows: shadows.as_ref(),
                    }),
            };
            self.jobs.run(&mut ws.color.tiles, &mut ws.jobs, |_, tb| {
                let Some(raster) = &raster else {
                    tb.stats = frame.render_tile_local(tb.tile, &mut tb.rgba, &mut tb.t_hit);
                    return;
                };
                // The `tiles` source: this tile's starts first, cache-hot, then the casts.
                let start = std::time::Instant::now();
                let mut rs = RasterStats::default();
                // Sized on a tile's first such frame, kept after.
                tb.starts.resize((tb.tile.w * tb.tile.h) as usize, 0.0);
                raster.fill(tb.tile, &mut tb.starts, &mut rs);
                let ns = start.elapsed().as_nanos() as u64;
                tb.stats = frame.render_tile_local_from(
                    tb.tile,
                    Some(&tb.starts),
                    &mut tb.rgba,
                    &mut tb.t_hit,
                );
                tb.stats.nanos += ns;
                tb.stats.start_nanos = ns;
                tb.stats.start_triangles = rs.triangles;
            })?;
        });
        Ok(())
    }
}
