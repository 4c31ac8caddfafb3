//! The scene state a frame is rendered with, and what changed since the frame before.

use hc_cast::{BoundKind, BoundSel, Camera, Effects, Method, SurfaceKind};

/// Everything about the scene that may change from one frame to the next (camera moves,
/// effect toggles, level changes, method). It travels with its workspace, so a colour buffer is
/// always cast with the camera and distance buffer of its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The camera, viewport included.
    pub camera: Camera,
    /// Traversal method.
    pub method: Method,
    /// The kind of bounding volume the distance stage draws.
    pub bound: BoundKind,
    /// Its number: the pyramid level, or the TIN's (`tin[level]`).
    pub level: usize,
    /// Effects to compute.
    pub effects: Effects,
    /// Surface between samples.
    pub surface: SurfaceKind,
    /// The render profile: an index into the cast stage's table (0: the one it was made
    /// with; `TileCaster::with_profiles` adds others).
    pub profile: u8,
    /// Rays a pixel along each axis: the camera's viewport is the image's this many times
    /// each way, and a sink box-filters it back.
    pub supersample: u8,
    /// The method and volume were chosen by `--level auto` (the session's controller sets
    /// them on every such frame; sources that want it mark their views).
    pub auto: bool,
    /// The distance source this frame asks for (`--distance auto` picks one per frame);
    /// `None`: the session's own choice.
    pub source: Option<Source>,
}

/// A distance source a frame may ask for by name ([`View::source`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Source {
    /// The GPU module, where a device runs.
    Vulkan,
    /// The cast jobs rasterize their own tiles' starts from a pyramid level
    /// ([`crate::TilesStage`]).
    Tiles,
}

impl Source {
    /// The name frames' statistics give the source (`distance_source`).
    pub fn name(self) -> &'static str {
        match self {
            Source::Vulkan => "vulkan",
            Source::Tiles => "tiles",
        }
    }
}

impl View {
    /// The bounding volume this view's distance stage draws.
    pub fn bound_sel(&self) -> BoundSel {
        BoundSel {
            kind: self.bound,
            level: self.level,
        }
    }
}

/// What differs from the previous frame's [`View`] (bit set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Changes(u8);

impl Changes {
    /// Nothing changed.
    pub const NONE: Changes = Changes(0);
    /// The eye, heading, pitch or field of view.
    pub const CAMERA: Changes = Changes(1);
    /// The viewport (image size): buffers are resized.
    pub const VIEWPORT: Changes = Changes(2);
    /// The traversal method.
    pub const METHOD: Changes = Changes(4);
    /// The bounding volume (its kind or number).
    pub const LEVEL: Changes = Changes(8);
    /// The effects.
    pub const EFFECTS: Changes = Changes(16);
    /// The surface.
    pub const SURFACE: Changes = Changes(32);
    /// The render profile or the supersampling.
    pub const PROFILE: Changes = Changes(64);
    /// The first frame: everything is new.
    pub const ALL: Changes = Changes(127);

    /// What changed from `prev` to `next` (`prev = None`: the first frame).
    pub fn between(prev: Option<&View>, next: &View) -> Changes {
        let Some(p) = prev else {
            return Changes::ALL;
        };
        let (a, b) = (&p.camera, &next.camera);
        let mut c = 0;
        if a.eye != b.eye || a.yaw != b.yaw || a.pitch != b.pitch || a.fov_y != b.fov_y {
            c |= Self::CAMERA.0;
        }
        if (a.width, a.height) != (b.width, b.height) {
            c |= Self::VIEWPORT.0;
        }
        if p.method != next.method {
            c |= Self::METHOD.0;
        }
        if (p.bound, p.level) != (next.bound, next.level) {
            c |= Self::LEVEL.0;
        }
        if p.effects != next.effects {
            c |= Self::EFFECTS.0;
        }
        if p.surface != next.surface {
            c |= Self::SURFACE.0;
        }
        if (p.profile, p.supersample) != (next.profile, next.supersample) {
            c |= Self::PROFILE.0;
        }
        Changes(c)
    }

    /// Whether every change in `other` is in `self`.
    pub fn contains(self, other: Changes) -> bool {
        self.0 & other.0 == other.0
    }

    /// The names of the changes, for statistics.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        [
            (Self::CAMERA, "camera"),
            (Self::VIEWPORT, "viewport"),
            (Self::METHOD, "method"),
            (Self::LEVEL, "level"),
            (Self::EFFECTS, "effects"),
            (Self::SURFACE, "surface"),
            (Self::PROFILE, "profile"),
        ]
        .into_iter()
        .filter(move |(c, _)| self.contains(*c) && c.0 != 0)
        .map(|(_, n)| n)
    }
}
