//! The texture decoder: a colour image (PNG, JPEG, TIFF) made into a pack's texture.

use std::path::Path;

use hc_field::{FieldError, Result, Texture, TextureReport};

/// Loads a PNG, JPEG or TIFF colour image for a field of `field_size` samples.
///
/// The texture must cover the same area as the field: its aspect ratio must match the
/// field's `(W - 1) : (D - 1)` within 2%.
pub fn load_texture(
    path: &Path,
    field_size: (u32, u32),
    max_side: u32,
) -> Result<(Texture, TextureReport)> {
    let reader =
        image::ImageReader::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let mut reader = reader
        .with_guessed_format()
        .map_err(|e| FieldError::io(path, "cannot read", e))?;
    reader.no_limits();
    let img = reader.decode().map_err(|e| FieldError::Decode {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return Err(FieldError::BadDimensions {
            path: path.to_path_buf(),
            width: w.into(),
            depth: h.into(),
            why: "empty image",
        });
    }
    let (fw, fd) = (
        f64::from(field_size.0.max(2) - 1),
        f64::from(field_size.1.max(2) - 1),
    );
    let (ta, fa) = (f64::from(w) / f64::from(h), fw / fd);
    if (ta / fa - 1.0).abs() > 0.02 {
        return Err(FieldError::unsupported(
            path,
            format!(
                "texture is {w} x {h} (aspect {ta:.3}) but the field is {} x {} samples (aspect {fa:.3}); it must cover the same area",
                field_size.0, field_size.1
            ),
        ));
    }
    let tex = Texture::from_rgba8(w, h, img.into_rgba8().into_raw(), max_side);
    let top = &tex.levels()[0];
    let stored = (top.width(), top.height());
    let action = if stored == (w, h) {
        format!("kept at {w} x {h}")
    } else {
        format!(
            "reduced from {w} x {h} to {} x {} (largest side over {max_side})",
            stored.0, stored.1
        )
    };
    Ok((
        tex,
        TextureReport {
            source_size: (w, h),
            stored_size: stored,
            action,
        },
    ))
}
