//! Synthetic streams for the panes' tests: frames with chosen stage times, laid out in time as
//! the pipeline lays them out (distance N+1 beside cast N beside display N-1).

use hc_pipeline::{FrameRecord, Spans, TileRecord, WorkerShare, bound_of};

/// Frame `k` of a pipelined stream whose stages take `distance`, `cast` and `display` ms:
/// a 64 x 48 image in twelve 16 x 16 tiles on two workers, the last tile stolen, the
/// top-right tile the slowest.
pub fn frame(k: u64, distance: f64, cast: f64, display: f64) -> FrameRecord {
    let period = cast.max(distance + display);
    let t0 = k as f64 * period;
    let cast_start = t0 + period;
    // Shown by the GPU/display thread between frame k+2's submit and its collect.
    let display_start = cast_start + period + 0.2 * distance;
    let collect_start = t0 + (0.4 * distance).max(0.2 * distance + display);
    let mut tiles = Vec::new();
    let per = cast * 1000.0 / 6.0; // six tiles a worker
    let mut at = [0u64; 2];
    for i in 0..12u32 {
        let worker = (i % 2) as u16;
        let slow = i == 3;
        let us = if slow { per * 1.5 } else { per * 0.9 } as u64;
        let start = at[worker as usize];
        at[worker as usize] += us;
        tiles.push(TileRecord {
            x0: (i % 4) * 16,
            y0: (i / 4) * 16,
            w: 16,
            h: 16,
            start_us: start,
            end_us: start + us,
            worker,
            stolen: i == 11,
            rays: 256,
            cells: if slow { 256 * 40 } else { 256 * 10 },
        });
    }
    let busy = |w: u16| {
        tiles
            .iter()
            .filter(|t| t.worker == w)
            .map(TileRecord::ms)
            .sum::<f64>()
    };
    let workers = vec![
        WorkerShare {
            jobs: 6,
            steals: 0,
            busy_ms: busy(0),
        },
        WorkerShare {
            jobs: 6,
            steals: 1,
            busy_ms: busy(1),
        },
    ];
    let cells = tiles.iter().map(|t| t.cells).sum();
    FrameRecord {
        frame: k,
        pipelined: true,
        method: "raster".into(),
        level: 4,
        volume: hc_cast::BoundKind::Pyramid,
        auto: false,
        profile: 0,
        profile_name: Some("exact".into()),
        size: [64, 48],
        changes: if k == 0 {
            vec!["camera".into()]
        } else {
            vec![]
        },
        effects: vec!["normals".into(), "sky".into()],
        distance_source: "vulkan".into(),
        device: Some("llvmpipe (LLVM 15.0.6, 256 bits)".into()),
        device_cpu: true,
        distance_ms: distance,
        cast_ms: cast,
        display_ms: display,
        cast_idle_ms: period - cast,
        gpu_thread_idle_ms: period - distance - display,
        interval_ms: period,
        latency_ms: 2.0 * period + display,
        bound: bound_of(distance, cast, display, true),
        rays: 64 * 48,
        hits: 64 * 40,
        cells,
        tests: cells,
        object_hits: 0,
        object_nodes: 0,
        object_tests: 0,
        object_shadow_nodes: 0,
        steals: 1,
        utilisation: (busy(0) + busy(1)) / (2.0 * cast),
        triangles: 120_000,
        tile_starts_ms: 0.0,
        tile_starts_triangles: 0,
        wait_ms: (t0 + distance * 0.9 - collect_start).max(0.0),
        readback_ms: distance * 0.1,
        prefetch_ms: 0.0,
        prefetch_pages: 0,
        resident_bytes: None,
        spans: Spans {
            distance: [t0, t0 + distance],
            cast: [cast_start, cast_start + cast],
            display: [display_start, display_start + display],
            submit: [t0, t0 + distance * 0.2],
            collect: [collect_start, t0 + distance],
        },
        workers,
        tiles,
    }
}

/// `n` frames of one stream.
pub fn stream(n: u64, distance: f64, cast: f64, display: f64) -> Vec<FrameRecord> {
    (0..n).map(|k| frame(k, distance, cast, display)).collect()
}

/// The buffer's rows as strings (symbols only: styles are checked where they matter).
pub fn rows(buf: &ratatui::buffer::Buffer) -> Vec<String> {
    let area = buf.area;
    (0..area.height)
        .map(|y| {
            (0..area.width)
                .map(|x| buf[(x, y)].symbol())
                .collect::<String>()
        })
        .collect()
}
