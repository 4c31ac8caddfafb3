//! Prefetching what a frame will read (issue 16): the distance buffer says where each pixel's
//! ray starts, so the pages of the heights those start cells lie in are known before the cast
//! reads them. They are handed to the kernel (`madvise(WILLNEED)` on each run of consecutive
//! pages) as soon as the distance stage finishes, while the cast stage is still on the frame
//! before, so that on a cold or moving camera the casters' page faults find the pages on their
//! way in instead of reading them one fault at a time.
//!
//! Each page is asked for once (a bit per page of the pack), and again only after
//! `FORGET_AFTER` frames, so a camera that keeps its view costs little more than the walk
//! over the buffer; runs closer than `MERGE_GAP` pages go in one call.
//!
//! The bounds (pyramid, cell mipmap) need no prefetch: `Pack::open` reads them all to check
//! their checksums, so they are resident from the start.

use hc_cast::{BYPASS, DistanceBuffer, INSIDE};
use hc_field::{Pack, TileLayout};
use hc_pipeline::View;

/// Pixels sampled along each axis: every second pixel (start cells of neighbouring pixels
/// share pages).
const STRIDE: u32 = 2;

/// Runs of pages closer than this are asked for as one (fewer calls; the pages between are
/// read ahead too).
const MERGE_GAP: u64 = 4;

/// Frames after which pages asked for once are asked for again (they may have been evicted).
const FORGET_AFTER: u32 = 64;

/// The prefetcher of a pack's heights.
pub(crate) struct Prefetch<'p> {
    pack: &'p Pack,
    offset: u64,
    bytes: u64,
    layout: TileLayout,
    size: (u32, u32),
    cell: f64,
    page: u64,
    pages: Vec<u64>,
    /// A bit per page of the pack: asked for already (within the last `FORGET_AFTER` frames).
    asked: Vec<u64>,
    frames: u32,
}

/// What one frame's prefetch did.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PrefetchStats {
    /// Pages asked for.
    pub pages: u64,
    /// Time it took on the distance thread.
    pub ns: u64,
}

impl<'p> Prefetch<'p> {
    pub(crate) fn new(pack: &'p Pack) -> Self {
        let e = pack.heights_entry();
        let g = pack.field().grid();
        Prefetch {
            pack,
            offset: e.offset,
            bytes: g.kind().bytes() as u64,
            layout: g.layout(),
            size: (g.width(), g.depth()),
            cell: pack.field().cell(),
            page: hc_field::pack::page_size() as u64,
            pages: Vec::new(),
            asked: vec![
                0;
                (pack.file_len() / hc_field::pack::page_size() as u64 / 64 + 1) as usize
            ],
            frames: 0,
        }
    }

    /// Asks for the pages of the start cells of `view`'s rays in `dist`.
    pub(crate) fn run(&mut self, view: &View, dist: &DistanceBuffer) -> PrefetchStats {
        let t0 = std::time::Instant::now();
        let (w, d) = self.size;
        if w < 2 || d < 2 || dist.width == 0 {
            return PrefetchStats::default();
        }
        let rays = view.camera.rays();
        let sx = f64::from(view.camera.width) / f64::from(dist.width);
        let sy = f64::from(view.camera.height) / f64::from(dist.height);
        self.pages.clear();
        self.frames += 1;
        if self.frames.is_multiple_of(FORGET_AFTER) {
            self.asked.fill(0);
        }
        let (cmax, rmax) = (f64::from(w - 2), f64::from(d - 2));
        for py in (0..dist.height).step_by(STRIDE as usize) {
            for px in (0..dist.width).step_by(STRIDE as usize) {
                let t = dist.t[(py * dist.width + px) as usize];
                if t == BYPASS || t.is_nan() {
                    continue;
                }
                let t = if t == INSIDE { 0.0 } else { f64::from(t) };
                let ray = rays.ray_f64(
                    ((f64::from(px) + 0.5) * sx) as u32,
                    ((f64::from(py) + 0.5) * sy) as u32,
                );
                let p = ray.o + ray.d * t;
                let (c, r) = (
                    (p.x / self.cell).floor().clamp(0.0, cmax) as u32,
                    (p.z / self.cell).floor().clamp(0.0, rmax) as u32,
                );
                // The cell's four corners: its sample and the one diagonally across.
                for (c, r) in [(c, r), (c + 1, r + 1)] {
                    let at = self.offset + self.layout.index(c, r) as u64 * self.bytes;
                    let page = at / self.page;
                    let (word, bit) = ((page / 64) as usize, 1u64 << (page % 64));
                    if self.asked[word] & bit == 0 {
                        self.asked[word] |= bit;
                        self.pages.push(page);
                    }
                }
            }
        }
        self.pages.sort_unstable();
        let mut k = 0;
        while k < self.pages.len() {
            let first = self.pages[k];
            let mut last = first;
            while k + 1 < self.pages.len() && self.pages[k + 1] <= last + MERGE_GAP {
                k += 1;
                last = self.pages[k];
            }
            // Advisory: a refusal only loses the head start.
            let _ = self
                .pack
                .will_need(first * self.page, (last - first + 1) * self.page);
            k += 1;
        }
        PrefetchStats {
            pages: self.pages.len() as u64,
            ns: t0.elapsed().as_nanos() as u64,
        }
    }
}
