//! The bundled real DEMs import and pack as their documentation says.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use hc_dem::{ImportOptions, import_heights};
use hc_field::Pack;
use hc_tests::data;

#[test]
fn puget_sound_is_a_1025_square_of_decimetres() {
    let opts = ImportOptions {
        cell: Some(160.0),
        z_scale: 0.1,
        ..Default::default()
    };
    let (f, rep) = import_heights(&data("ps_height_1k.png"), &opts).unwrap();
    assert_eq!((f.width(), f.depth()), (1025, 1025));
    assert_eq!(rep.nodata_found, 0);
    let (lo, hi) = f.grid().min_max();
    // Sea level to Mount Rainier (4392 m).
    assert!((0.0..1.0).contains(&lo), "{lo}");
    assert!((4300.0..4400.0).contains(&hi), "{hi}");
}

#[test]
fn half_dome_is_geographic_and_resampled_to_square_cells() {
    let dir = tempfile::tempdir().unwrap();
    let (f, rep) = import_heights(&data("half_dome_ned.asc"), &ImportOptions::default()).unwrap();
    assert_eq!(rep.source_size, (1027, 875));
    assert!(rep.resampled.is_some());
    assert!((f.cell() - 24.48).abs() < 0.05, "{}", f.cell());
    let (lo, hi) = f.grid().min_max();
    // Yosemite Valley floor (~1200 m) to above Half Dome (2695 m) and the rim peaks.
    assert!(
        (1100.0..1300.0).contains(&lo) && (2690.0..3700.0).contains(&hi),
        "{lo} {hi}"
    );
    // A hard case: steps of over 500 m between neighbouring samples.
    let g = f.grid();
    let mut steepest = 0.0f32;
    for r in 0..f.depth() {
        for c in 1..f.width() {
            steepest = steepest.max((g.get(c, r) - g.get(c - 1, r)).abs());
        }
    }
    assert!(steepest > 100.0, "steepest step {steepest}");
    let out = dir.path().join("hd.hcf");
    hc_prep::build_and_write(
        &f,
        None,
        &hc_prep::Bake::default(),
        "hd".into(),
        &out,
        false,
    )
    .unwrap();
    let pack = Pack::open(&out).unwrap();
    assert_eq!(pack.field().depth(), f.depth());
    pack.verify().unwrap();
}
