//! Helpers shared by the cross-crate tests: writers of small DEM fixtures in every format.
//! Test-only code: a failed fixture write should stop the test on the spot.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

/// Path of a bundled real data set under the repository's `data/`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("data")
        .join(name)
}

/// Writes a greyscale PNG of 8 or 16 bits.
pub fn write_png(path: &Path, w: u32, h: u32, samples: &[u16], bits16: bool) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(if bits16 {
        png::BitDepth::Sixteen
    } else {
        png::BitDepth::Eight
    });
    let mut wr = enc.write_header().unwrap();
    let data: Vec<u8> = if bits16 {
        samples.iter().flat_map(|v| v.to_be_bytes()).collect()
    } else {
        samples.iter().map(|&v| v as u8).collect()
    };
    wr.write_image_data(&data).unwrap();
}

/// Writes an RGB PNG (a colour image, not a height map).
pub fn write_rgb_png(path: &Path, w: u32, h: u32) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().unwrap();
    let data: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
    wr.write_image_data(&data).unwrap();
}

/// Sample types for [`write_tiff`].
pub enum TiffSamples<'a> {
    /// Unsigned bytes.
    U8(&'a [u8]),
    /// Unsigned 16-bit.
    U16(&'a [u16]),
    /// Signed 16-bit.
    I16(&'a [i16]),
    /// 32-bit float.
    F32(&'a [f32]),
}

/// Writes a one-channel TIFF, with the GDAL no-data tag when given.
pub fn write_tiff(path: &Path, w: u32, h: u32, samples: TiffSamples<'_>, nodata: Option<&str>) {
    write_tiff_strips(path, w, h, samples, nodata, None);
}

/// [`write_tiff`] with strips of `rows_per_strip` rows (the encoder's choice when `None`).
pub fn write_tiff_strips(
    path: &Path,
    w: u32,
    h: u32,
    samples: TiffSamples<'_>,
    nodata: Option<&str>,
    rows_per_strip: Option<u32>,
) {
    use tiff::encoder::{TiffEncoder, colortype};
    use tiff::tags::Tag;
    let mut file = std::fs::File::create(path).unwrap();
    let mut enc = TiffEncoder::new(&mut file).unwrap();
    macro_rules! put {
        ($ct:ty, $data:expr) => {{
            let mut img = enc.new_image::<$ct>(w, h).unwrap();
            if let Some(nd) = nodata {
                img.encoder().write_tag(Tag::Unknown(42113), nd).unwrap();
            }
            if let Some(n) = rows_per_strip {
                img.rows_per_strip(n).unwrap();
            }
            img.write_data($data).unwrap();
        }};
    }
    match samples {
        TiffSamples::U8(d) => put!(colortype::Gray8, d),
        TiffSamples::U16(d) => put!(colortype::Gray16, d),
        TiffSamples::I16(d) => put!(colortype::GrayI16, d),
        TiffSamples::F32(d) => put!(colortype::Gray32Float, d),
    }
}

/// Writes an ESRI ASCII grid with the given header lines and rows of values.
pub fn write_asc(path: &Path, header: &str, rows: &[Vec<f32>]) {
    let mut s = String::from(header);
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// Writes an SRTM tile of `side` x `side` big-endian i16 samples.
pub fn write_hgt(path: &Path, side: usize, f: impl Fn(usize, usize) -> i16) {
    let mut b = Vec::with_capacity(side * side * 2);
    for r in 0..side {
        for c in 0..side {
            b.extend(f(c, r).to_be_bytes());
        }
    }
    std::fs::write(path, b).unwrap();
}
