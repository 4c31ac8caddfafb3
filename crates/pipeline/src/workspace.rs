//! Workspaces (paper section 6.1): one frame's data, handed from stage to stage by moving
//! ownership of a box, so a swap is a pointer move and nothing is copied or allocated.

use hc_cast::frame_tiles;
use hc_cast::{BYPASS, DistanceBuffer, Tile, TileStats};
use hc_jobs::JobLog;

use crate::view::{Changes, View};

/// A stage's time span in a frame, nanoseconds since the pipeline started (0, 0 when it did
/// not run).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Span {
    /// Start.
    pub start_ns: u64,
    /// End.
    pub end_ns: u64,
}

impl Span {
    /// Its length in milliseconds.
    pub fn ms(&self) -> f64 {
        self.end_ns.saturating_sub(self.start_ns) as f64 * 1e-6
    }
}

/// When each stage worked on this frame and how long it had waited for its input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageTimings {
    /// The distance stage (GPU module, or the `cpu` source).
    pub distance: Span,
    /// The cast stage.
    pub cast: Span,
    /// The display stage.
    pub display: Span,
    /// How long the cast stage waited for this frame after finishing the one before.
    pub cast_idle_ns: u64,
    /// How long the GPU/display thread waited for a cast frame before displaying this one.
    pub gpu_thread_idle_ns: u64,
    /// The distance stage's `submit` call (recording and submitting device work).
    pub submit: Span,
    /// Its `collect` call (waiting for the device, reading the buffer back). Pipelined, the
    /// GPU/display thread shows another frame between the two.
    pub collect: Span,
    /// What the distance stage reported of its work.
    pub detail: DistanceDetail,
}

/// What a distance stage did inside a frame besides its span, as far as it knows (zero where
/// it does not: the `cpu` source waits for no device).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DistanceDetail {
    /// Waiting for the device's fence inside `collect`.
    pub wait_ns: u64,
    /// Copying the device's result into the distance buffer.
    pub readback_ns: u64,
    /// Triangles drawn.
    pub triangles: u64,
    /// Prefetching the pages the frame's rays start in, after the buffer was filled.
    pub prefetch_ns: u64,
    /// Pages it asked for.
    pub prefetch_pages: u64,
    /// Bytes of the pack resident when the buffer was filled, where measured.
    pub resident_bytes: Option<u64>,
}

/// One tile's pixels, in the tile's own row-major order, owned by the tile so that a worker
/// holds it alone while the tile is in flight.
#[derive(Clone, Debug, Default)]
pub struct TileBuf {
    /// Which pixels.
    pub tile: Tile,
    /// RGBA8, `tile.w * tile.h * 4` bytes.
    pub rgba: Vec<u8>,
    /// Hit distance per pixel, -1 for a miss.
    pub t_hit: Vec<f32>,
    /// The tile's own starts, when the `tiles` source rasterizes them in the casting job
    /// (empty until it first does).
    pub starts: Vec<f32>,
    /// What casting it cost.
    pub stats: TileStats,
}

/// A frame's colour (and hit distance) as tiles in job order.
#[derive(Clone, Debug, Default)]
pub struct TiledImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    tile_size: u32,
    columns: bool,
    /// The tiles, in the order the job system hands them out.
    pub tiles: Vec<TileBuf>,
}

impl TiledImage {
    /// Lays the image out for `width x height` in tiles of `size` (full-height strips with
    /// `columns`); keeps the buffers when the layout is unchanged, so a steady state allocates
    /// nothing.
    pub fn layout(&mut self, width: u32, height: u32, size: u32, columns: bool) {
        if (self.width, self.height, self.tile_size, self.columns) == (width, height, size, columns)
            && !self.tiles.is_empty()
        {
            return;
        }
        self.width = width;
        self.height = height;
        self.tile_size = size;
        self.columns = columns;
        self.tiles = frame_tiles(width, height, size, columns)
            .into_iter()
            .map(|tile| {
                let n = (tile.w * tile.h) as usize;
                TileBuf {
                    tile,
                    rgba: vec![0; 4 * n],
                    t_hit: vec![-1.0; n],
                    starts: Vec::new(),
                    stats: TileStats::default(),
                }
            })
            .collect();
    }

    /// Copies the colour into a row-major RGBA8 buffer of `width * height * 4` bytes.
    pub fn write_rgba(&self, out: &mut [u8]) {
        let w = self.width as usize;
        debug_assert!(out.len() >= 4 * w * self.height as usize);
        for tb in &self.tiles {
            let (tw, t) = (tb.tile.w as usize, tb.tile);
            for row in 0..t.h as usize {
                let i = (t.y0 as usize + row) * w + t.x0 as usize;
                out[4 * i..4 * (i + tw)]
                    .copy_from_slice(&tb.rgba[4 * row * tw..4 * (row + 1) * tw]);
            }
        }
    }

    /// Copies the hit distances into a row-major buffer of `width * height` values.
    pub fn write_t_hit(&self, out: &mut [f32]) {
        let w = self.width as usize;
        for tb in &self.tiles {
            let (tw, t) = (tb.tile.w as usize, tb.tile);
            for row in 0..t.h as usize {
                let i = (t.y0 as usize + row) * w + t.x0 as usize;
                out[i..i + tw].copy_from_slice(&tb.t_hit[row * tw..(row + 1) * tw]);
            }
        }
    }

    /// The hit distance at pixel `(x, y)` (-1 for a miss), `None` outside the image.
    pub fn t_hit_at(&self, x: u32, y: u32) -> Option<f32> {
        self.tiles.iter().find_map(|tb| {
            let t = tb.tile;
            (x >= t.x0 && x < t.x0 + t.w && y >= t.y0 && y < t.y0 + t.h)
                .then(|| {
                    tb.t_hit
                        .get(((y - t.y0) * t.w + (x - t.x0)) as usize)
                        .copied()
                })
                .flatten()
        })
    }

    /// The colour as a new row-major RGBA8 vector.
    pub fn to_rgba(&self) -> Vec<u8> {
        let mut v = vec![0; 4 * self.width as usize * self.height as usize];
        self.write_rgba(&mut v);
        v
    }

    /// Sums of the tiles' statistics.
    pub fn totals(&self) -> TileStats {
        sum_tiles(&self.tiles)
    }
}

/// Sums of the statistics of `tiles` (a frame's, in any order).
pub fn sum_tiles(tiles: &[TileBuf]) -> TileStats {
    let mut s = TileStats::default();
    for tb in tiles {
        let t = &tb.stats;
        s.rays += t.rays;
        s.hits += t.hits;
        s.work.cells += t.work.cells;
        s.work.tests += t.work.tests;
        s.object_hits += t.object_hits;
        s.object_work.nodes += t.object_work.nodes;
        s.object_work.tests += t.object_work.tests;
        s.object_shadow_work.nodes += t.object_shadow_work.nodes;
        s.object_shadow_work.tests += t.object_shadow_work.tests;
        s.effects.texels += t.effects.texels;
        s.effects.shadow_rays += t.effects.shadow_rays;
        s.effects.mask_reads += t.effects.mask_reads;
        s.nanos += t.nanos;
        s.start_nanos += t.start_nanos;
        s.start_triangles += t.start_triangles;
    }
    s
}

/// One frame's data as it moves through the pipeline: {frame id, camera and the rest of the
/// scene state, viewport, scene changes, distance buffer, colour buffer, stage timings}.
#[derive(Debug)]
pub struct Workspace {
    /// Frame number, from 0.
    pub frame: u64,
    /// The scene state of this frame.
    pub view: View,
    /// What changed since the previous frame.
    pub changes: Changes,
    /// The distance buffer, sized to the viewport (written by the distance stage).
    pub distance: DistanceBuffer,
    /// The colour buffer (written by the cast stage).
    pub color: TiledImage,
    /// When each stage worked on it.
    pub timings: StageTimings,
    /// Per-tile timing of the cast stage.
    pub jobs: JobLog,
    /// The name of the render profile the cast stage used.
    pub profile_name: Option<std::sync::Arc<str>>,
}

impl Workspace {
    /// An empty workspace for `view` (buffers are sized when a frame begins).
    pub fn new(view: View) -> Self {
        Workspace {
            frame: 0,
            view,
            changes: Changes::ALL,
            distance: DistanceBuffer {
                width: 0,
                height: 0,
                t: Vec::new(),
                objects: Vec::new(),
                in_tiles: None,
            },
            color: TiledImage::default(),
            timings: StageTimings::default(),
            jobs: JobLog::default(),
            profile_name: None,
        }
    }

    /// Starts frame `frame` with `view` (the paper's "clear" of a workspace returning from
    /// the display): sizes the distance buffer to the viewport (reallocating only when it
    /// changed) and resets the timings.
    pub fn begin(&mut self, frame: u64, view: View, changes: Changes) {
        self.frame = frame;
        self.view = view;
        self.changes = changes;
        self.timings = StageTimings::default();
        let (w, h) = (view.camera.width, view.camera.height);
        if (self.distance.width, self.distance.height) != (w, h) {
            self.distance = DistanceBuffer::new(w, h);
        }
    }

    /// Marks every pixel BYPASS (for a method that reads no distance buffer, nothing is).
    pub fn clear_distance(&mut self) {
        self.distance.t.fill(BYPASS);
    }
}
