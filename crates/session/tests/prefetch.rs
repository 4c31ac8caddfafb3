//! Issue 16's paging aids never change a frame: with `prefetch` (the pages the distance
//! buffer's start cells fall in, asked for) and `resident` (the pack's resident bytes measured)
//! the images are the ones without them; the prefetch asks for pages, each once; the
//! residency is within the pack; and the pack's own paging calls behave.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use hc_field::{Grid, HeightField, Pack, Quant};
use hc_pipeline::Capture;
use hc_session::{CameraSpec, DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};

fn pack(dir: &std::path::Path) -> std::path::PathBuf {
    let t = hc_gen::generate(hc_gen::Kind::Ridged, 257, 257, 9);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(257, 257, &t.decimetres, quant, 4),
        10.0,
    );
    let path = dir.join("p.hcf");
    hc_prep::build_and_write(
        &field,
        None,
        &hc_prep::Bake::default(),
        "prefetch".into(),
        &path,
        false,
    )
    .unwrap();
    path
}

#[test]
fn prefetch_and_residency_leave_frames_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = pack(dir.path());
    let pack = Pack::open(&path).unwrap();
    let top = f64::from(pack.field().height_range().1);
    let mut images = Vec::new();
    for (prefetch, resident) in [(false, false), (true, true)] {
        let mut cfg = RenderConfig::new(&path);
        cfg.method = hc_cast::Method::Hybrid;
        cfg.size = (96, 64);
        cfg.distance = DistanceChoice::Cpu;
        cfg.camera = CameraSpec::LookAt {
            eye: DVec3::new(1280.0, top + 600.0, -400.0),
            target: DVec3::new(1280.0, top * 0.3, 1500.0),
            fov: 50.0,
        };
        cfg.prefetch = prefetch;
        cfg.resident = resident;
        let mut s = Session::new(&cfg, &pack, GpuAccess::Open).unwrap();
        let (mut source, mut sink, mut rec) =
            (s.fixed_source(3), Capture::default(), Recorder::default());
        s.run(&mut source, &mut sink, &mut [&mut rec], RunMode::Sequential)
            .unwrap();
        if prefetch {
            // The first frame asks for its pages; the same view again asks for none.
            assert_eq!(rec.prefetch.len(), 1, "{:?}", rec.prefetch);
            assert!(rec.prefetch[0].0 > 0);
            assert_eq!(rec.resident.len(), 3);
            for &r in &rec.resident {
                assert!(r > 0 && r <= pack.file_len().next_multiple_of(4096), "{r}");
            }
        } else {
            assert!(rec.prefetch.is_empty() && rec.resident.is_empty());
        }
        images.push(sink.rgba.clone());
    }
    assert!(!images[0].is_empty());
    assert!(images[0] == images[1], "prefetching changed the image");
}

#[test]
fn pack_paging_calls() {
    let dir = tempfile::tempdir().unwrap();
    let path = pack(dir.path());
    let pack = Pack::open(&path).unwrap();
    // Every page read: all resident.
    pack.verify().unwrap();
    let r = pack.resident().unwrap();
    let len = pack.file_len();
    assert_eq!(r.file, len);
    assert_eq!(
        r.total,
        len.next_multiple_of(hc_field::pack::page_size() as u64)
    );
    assert!(r.heights >= pack.heights_entry().length);
    // Asking for pages (in range, out of range) and dropping them never fails; what the page
    // cache then holds is the kernel's business (tmpfs keeps everything).
    pack.will_need(0, len).unwrap();
    pack.will_need(len + 10, 100).unwrap();
    pack.evict().unwrap();
    let after = pack.resident().unwrap();
    assert!(after.total <= r.total);
    hc_field::pack::evict_file(&path).unwrap();
    // The pack still reads the same after eviction.
    pack.verify().unwrap();
}
