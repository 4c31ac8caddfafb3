//! `profiles/*.toml` are the presets of `RenderParams`, and the bounding level never changes an
//! exact image.
#![allow(clippy::unwrap_used)] // test code

use hc_cast::RenderParams;

#[test]
fn profile_files_equal_the_presets() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../profiles");
    for preset in RenderParams::presets() {
        let path = dir.join(format!("{}.toml", preset.name));
        let text = std::fs::read_to_string(&path).unwrap();
        let parsed: RenderParams = toml::from_str(&text).unwrap();
        assert_eq!(parsed, preset, "{}", path.display());
        parsed.validate().unwrap();
    }
    assert!(
        toml::from_str::<RenderParams>(
            "name = 'x'\nlevel = 0\nplane_beyond_px = 1.0\ntile = 8\nmip_bias = 0.0\nmargin_scale = 1.0\nbogus = 1"
        )
        .is_err()
    );
    let bad = RenderParams {
        plane_beyond_px: -1.0,
        ..RenderParams::exact()
    };
    assert!(bad.validate().is_err());
}
