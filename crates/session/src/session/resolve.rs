//! What a configuration resolves to for a pack, before anything is built: the first frame's
//! view, the profile with its level, the camera, the volumes the pack has.

use super::{
    BoundKind, Camera, CameraSpec, DVec3, Effect, Effects, Method, Pack, RenderConfig,
    RenderParams, Session, SessionError, View,
};

impl<'p> Session<'p> {
    /// What `cfg` makes of `pack` before anything is started (no threads, no device): the
    /// first frame's view, the fog distance and the profile with its level resolved. Errors
    /// are those [`Session::new`] would give.
    pub fn resolve(cfg: &RenderConfig, pack: &Pack) -> Result<Resolved, SessionError> {
        cfg.validate()?;
        let field = pack.field();
        let (ex, ez) = field.extent_xz();
        let fog_distance = cfg
            .fog_distance
            .unwrap_or((5.0 * ex.max(ez)).max(1.0) as f32);
        let list: Vec<Effect> = match &cfg.effects {
            Some(l) => l.clone(),
            None if pack.texture().is_some() => {
                vec![Effect::Normals, Effect::Sky, Effect::Texture, Effect::Mip]
            }
            None => vec![Effect::Normals, Effect::Sky],
        };
        let effects = Effects::from_list(&list, fog_distance)?;
        if effects.texture && pack.texture().is_none() {
            return Err(SessionError::NoTexture(cfg.pack.clone()));
        }
        if effects.baked_shadows && pack.shadows().is_none() {
            return Err(SessionError::NoShadowMask(cfg.pack.clone()));
        }
        let mut params = cfg.params.clone();
        let bound = cfg.bound_for(pack);
        // `--level` names a pyramid level only with `--bound pyramid` (a TIN's number or a
        // chunk threshold step otherwise, resolved below).
        if let Some(l) = cfg.level.filter(|_| bound == BoundKind::Pyramid) {
            params.level = l;
        }
        if params.normals == hc_cast::NormalSource::Baked && pack.normals().is_none() {
            return Err(SessionError::NoNormals(cfg.pack.clone()));
        }
        let levels = pack.pyramid().len();
        let side = field.width().max(field.depth());
        let mut level = params.level_for(side, levels);
        if cfg.method.needs_distance()
            && bound == BoundKind::Pyramid
            && (level == 0 || level > levels)
        {
            return Err(SessionError::NoLevel {
                pack: cfg.pack.clone(),
                level,
                levels,
            });
        }
        if bound == BoundKind::Tin {
            let tins = pack.tins();
            level = match cfg.level {
                Some(k) => k,
                None => nearest_tin(tins, pack.pyramid(), level),
            };
            if level == 0 || level > tins.len() {
                return Err(SessionError::NoTin {
                    pack: cfg.pack.clone(),
                    level,
                    tins: tins.len(),
                });
            }
        }
        let (w, h) = cfg.buffer_size();
        let camera = camera_of(&cfg.camera, pack, w, h)?;
        let pyramid_level = level;
        let mut default_step = None;
        if bound == BoundKind::Chunks {
            level = match cfg.level {
                Some(k) => k,
                None => *default_step.insert(chunk_step_for(pack, &camera, level)),
            };
            if level == 0 || level > hc_cast::CHUNK_STEPS || levels == 0 {
                return Err(SessionError::NoChunkStep {
                    pack: cfg.pack.clone(),
                    step: level,
                    steps: hc_cast::CHUNK_STEPS,
                    levels,
                });
            }
        }
        let view = View {
            camera,
            method: cfg.method,
            bound,
            level,
            effects,
            surface: cfg.surface,
            profile: 0,
            supersample: cfg.supersample as u8,
            auto: cfg.auto && cfg.method.needs_distance() && cfg.method != Method::Oracle,
            source: None,
        };
        let auto_pyramid = RenderParams::exact().level_for(side, levels);
        let (auto_level, count) = match bound {
            BoundKind::Pyramid => (auto_pyramid, levels),
            BoundKind::Tin => (
                nearest_tin(pack.tins(), pack.pyramid(), auto_pyramid),
                pack.tins().len(),
            ),
            BoundKind::Chunks => (
                default_step
                    .filter(|_| auto_pyramid == pyramid_level)
                    .unwrap_or_else(|| chunk_step_for(pack, &camera, auto_pyramid)),
                hc_cast::CHUNK_STEPS,
            ),
        };
        let profiles = profile_table(&params).into_iter().map(|p| p.name).collect();
        let mut available = vec![
            Effect::Normals,
            Effect::TracedShadows,
            Effect::Fog,
            Effect::Sky,
        ];
        if pack.texture().is_some() {
            available.extend([Effect::Texture, Effect::Mip]);
        }
        if pack.shadows().is_some() && view.effects.baked_shadows {
            // The mask holds for the sun it was baked for, which the caster takes only when
            // the scene lists baked shadows from the start.
            available.push(Effect::BakedShadows);
        }
        Ok(Resolved {
            view,
            fog_distance,
            auto_level,
            levels: count,
            params,
            profiles,
            available,
        })
    }
}

/// The chunk threshold step `--bound chunks` takes without `--level`: the one whose plan for
/// `camera` draws nearest as many triangles (by ratio) as pyramid level `level` has, the
/// budget the size rule gives (1 where the pack has no pyramid).
pub fn chunk_step_for(pack: &Pack, camera: &Camera, level: usize) -> usize {
    let pyramid = pack.pyramid();
    let f = pack.field();
    let Some(grid) = hc_cast::ChunkGrid::new(pyramid, f.cell() as f32, pack.header().h_min) else {
        return 1;
    };
    let target = pyramid.level(level).map_or(2.0, |g| {
        2.0 * f64::from(g.width().max(2) - 1) * f64::from(g.depth().max(2) - 1)
    });
    let mut chunks = hc_cast::BoundChunks::new(grid);
    (1..=hc_cast::CHUNK_STEPS)
        .map(|step| {
            chunks.replan(camera, step);
            let t = chunks.top_triangles().max(1) as f64;
            (step, (t / target).ln().abs())
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(1, |(step, _)| step)
}

/// What a configuration resolves to for a pack ([`Session::resolve`]).
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The first frame's view.
    pub view: View,
    /// The fog distance the effects use.
    pub fog_distance: f32,
    /// The render profile, its level resolved.
    pub params: RenderParams,
    /// The level the size rule gives this pack (the viewer's "auto"; with `--bound tin`, the
    /// TIN nearest in triangles to it).
    pub auto_level: usize,
    /// How many volumes of the view's kind the pack has (pyramid levels, or TINs).
    pub levels: usize,
    /// The names of the profiles `View::profile` indexes.
    pub profiles: Vec<String>,
    /// The effects frames may switch on for this pack (what it has data for).
    pub available: Vec<Effect>,
}

/// The profiles frames may switch between: `own` first, then the presets of another name.
pub(super) fn profile_table(own: &RenderParams) -> Vec<RenderParams> {
    let mut t = vec![own.clone()];
    t.extend(
        RenderParams::presets()
            .into_iter()
            .filter(|p| p.name != own.name),
    );
    t
}

/// The camera of `spec` for `pack` at `w x h` pixels.
pub(super) fn camera_of(
    spec: &CameraSpec,
    pack: &Pack,
    w: u32,
    h: u32,
) -> Result<Camera, SessionError> {
    match *spec {
        CameraSpec::LookAt { eye, target, fov } => {
            Camera::look_at(eye, target, fov, w, h).ok_or(SessionError::EyeIsTarget)
        }
        CameraSpec::Pose {
            eye,
            yaw,
            pitch,
            fov,
        } => Ok(Camera {
            eye,
            yaw: yaw.to_radians(),
            pitch: pitch.to_radians(),
            fov_y: fov.to_radians(),
            width: w,
            height: h,
        }),
        CameraSpec::Default { fov } => {
            let (ex, ez) = pack.field().extent_xz();
            let hdr = pack.header();
            let (h_min, h_max) = (f64::from(hdr.h_min), f64::from(hdr.h_max));
            let centre = DVec3::new(ex / 2.0, (h_min + h_max) / 2.0, ez * 0.45);
            let span = ex.max(ez);
            let eye = DVec3::new(ex * 0.5, h_max + 0.5 * span, ez / 2.0 + 0.8 * span);
            Camera::look_at(eye, centre, fov, w, h).ok_or(SessionError::EyeIsTarget)
        }
    }
}

/// The number of the TIN whose triangle count is nearest (by ratio) to pyramid level `level`'s
/// surface; 0 when the pack has none.
pub(super) fn nearest_tin(
    tins: &[hc_field::Tin],
    pyramid: &hc_field::MaxPyramid,
    level: usize,
) -> usize {
    let want = pyramid.level(level).map_or(2.0, |g| {
        2.0 * f64::from(g.width().saturating_sub(1).max(1))
            * f64::from(g.depth().saturating_sub(1).max(1))
    });
    let off = |t: &hc_field::Tin| (t.len().max(1) as f64 / want).ln().abs();
    tins.iter()
        .enumerate()
        .min_by(|a, b| off(a.1).total_cmp(&off(b.1)))
        .map_or(0, |(k, _)| k + 1)
}
