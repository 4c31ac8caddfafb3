//! Offline preprocessing for heightcast — the design card's "mesh-reduction tool that builds
//! max-filtered pyramids offline". `heightcast prep` runs exactly this code.
//!
//! It imports a DEM (and optionally a colour texture), builds the max pyramid of bounding
//! surfaces (paper section 5, made conservative for the bilinear surface: see [`pyramid`]) and
//! the per-cell max mipmap, and writes everything into one pack.
//!
//! ```
//! use hc_field::{Grid, HeightField, Quant};
//! use indicatif::ProgressBar;
//!
//! let q: Vec<u16> = (0..25).map(|i| (i * 7 % 11) as u16).collect();
//! let field = HeightField::new(Grid::from_row_major_u16(5, 5, &q, Quant::IDENTITY, 0), 1.0);
//! let pyramid = hc_prep::build_max_pyramid(&field, &ProgressBar::hidden());
//! assert_eq!(pyramid.len(), 2); // 5x5 -> 3x3 -> 2x2
//! let top = pyramid.level(2).unwrap();
//! assert!(top.get(0, 0) >= 10.0);
//! ```

pub mod mipmap;
pub mod normals;
pub mod pyramid;
pub mod shadows;
pub mod stream;
pub mod tin;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use hc_dem::{ImportOptions, ImportReport, import_heights};
use hc_field::{
    CellMipmap, FieldError, HeightField, MaxPyramid, PackContents, Texture, TextureReport,
    write_pack,
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub use mipmap::build_cell_mipmap;
pub use normals::bake_normals;
pub use pyramid::build_max_pyramid;
pub use shadows::bake_shadows;
pub use stream::{prepare_from, prepare_streamed, prepare_streamed_tiles};
pub use tin::{TinLimit, build_tin};

/// Fields with more samples than this get a progress bar (when stderr is a terminal).
const PROGRESS_MIN_SAMPLES: u64 = 4 << 20;

/// Options of [`prepare`].
#[derive(Clone, Debug, Default)]
pub struct PrepOptions {
    /// How to read the DEM.
    pub import: ImportOptions,
    /// A colour texture to drape over it.
    pub texture: Option<PathBuf>,
    /// Largest texture side kept (larger textures lose their top mip levels).
    pub max_texture_side: Option<u32>,
    /// Show a progress bar for large inputs.
    pub progress: bool,
    /// Bake shadows for this sun into the pack.
    pub bake_shadows: Option<hc_field::Sun>,
    /// Bake normals (per-sample gradients as half floats) into the pack.
    pub bake_normals: bool,
    /// Build a conservative TIN for each of these limits into the pack.
    pub tins: Vec<TinLimit>,
}

/// What [`build_and_write`] bakes into the pack besides the heights and their bounds.
#[derive(Clone, Debug, Default)]
pub struct Bake {
    /// Baked shadows for this sun.
    pub shadows: Option<hc_field::Sun>,
    /// Baked normals.
    pub normals: bool,
    /// A conservative TIN for each limit.
    pub tins: Vec<TinLimit>,
}

/// What [`prepare`] did, with timings.
#[derive(Clone, Debug)]
pub struct PrepReport {
    /// What the import found.
    pub import: Option<ImportReport>,
    /// What texture import did.
    pub texture: Option<TextureReport>,
    /// Levels of the max pyramid.
    pub pyramid_levels: usize,
    /// Levels of the cell mipmap.
    pub mipmap_levels: usize,
    /// Each TIN built: its limit, triangles, error before lifting and largest lift.
    pub tins: Vec<(TinLimit, usize, f32, f32)>,
    /// Size of the written pack.
    pub pack_bytes: u64,
    /// Wall time of each stage.
    pub stages: Vec<(&'static str, Duration)>,
}

/// Imports `input` whole, builds everything in memory and writes the pack to `output`
/// (atomically): the in-memory twin of [`prepare_streamed`] (`heightcast prep`), which writes the
/// same bytes. Nothing is written unless every input is valid.
pub fn prepare(input: &Path, output: &Path, opts: &PrepOptions) -> Result<PrepReport, FieldError> {
    let t = Instant::now();
    let (field, import) = import_heights(input, &opts.import)?;
    prepare_field(field, import, t, input, output, opts)
}

/// [`prepare`] of a mosaic of tiles ([`hc_dem::open_mosaic`]), in memory: the twin of
/// [`prepare_streamed_tiles`].
pub fn prepare_tiles(
    tiles: &[hc_dem::MosaicTile],
    output: &Path,
    opts: &PrepOptions,
) -> Result<PrepReport, FieldError> {
    let t = Instant::now();
    let (field, import) = hc_dem::import_tiles(tiles, &opts.import)?;
    let input = tiles.first().map_or(Path::new("."), |t| t.path.as_path());
    prepare_field(field, import, t, input, output, opts)
}

fn prepare_field(
    field: HeightField,
    import: ImportReport,
    t: Instant,
    input: &Path,
    output: &Path,
    opts: &PrepOptions,
) -> Result<PrepReport, FieldError> {
    let mut stages = vec![("import", t.elapsed())];
    let (texture, tex_report) = load_texture(opts, (field.width(), field.depth()), &mut stages)?;
    let name = input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let source = format!(
        "{name} ({}); cell {}; z-scale {}",
        import.source,
        field.cell(),
        opts.import.z_scale
    );
    let bake = Bake {
        shadows: opts.bake_shadows,
        normals: opts.bake_normals,
        tins: opts.tins.clone(),
    };
    let mut report = build_and_write(
        &field,
        texture.as_ref(),
        &bake,
        source,
        output,
        opts.progress,
    )?;
    report.import = Some(import);
    report.texture = tex_report;
    stages.append(&mut report.stages);
    report.stages = stages;
    Ok(report)
}

/// `opts.texture` loaded for a `size` field (its stage timed into `stages`), if given.
pub(crate) fn load_texture(
    opts: &PrepOptions,
    size: (u32, u32),
    stages: &mut Vec<(&'static str, Duration)>,
) -> Result<(Option<Texture>, Option<TextureReport>), FieldError> {
    let Some(p) = &opts.texture else {
        return Ok((None, None));
    };
    let t = Instant::now();
    let max = opts
        .max_texture_side
        .unwrap_or(hc_field::DEFAULT_MAX_TEXTURE_SIDE);
    let (tex, rep) = hc_dem::load_texture(p, size, max)?;
    stages.push(("texture", t.elapsed()));
    Ok((Some(tex), Some(rep)))
}

/// The baked extras of `bake` for `field`, each stage timed into `stages`.
pub(crate) fn bake_extras(
    field: &HeightField,
    bake: &Bake,
    stages: &mut Vec<(&'static str, Duration)>,
) -> (
    Option<hc_field::ShadowMask>,
    Option<hc_field::NormalMap>,
    Vec<hc_field::Tin>,
) {
    let shadows = bake.shadows.map(|sun| {
        let t = Instant::now();
        let m = bake_shadows(field, sun);
        stages.push(("shadows", t.elapsed()));
        m
    });
    let normals = bake.normals.then(|| {
        let t = Instant::now();
        let m = bake_normals(field);
        stages.push(("normals", t.elapsed()));
        m
    });
    let tins: Vec<hc_field::Tin> = bake
        .tins
        .iter()
        .map(|&limit| {
            let t = Instant::now();
            let tin = build_tin(field, limit);
            stages.push(("tin", t.elapsed()));
            tin
        })
        .collect();
    (shadows, normals, tins)
}

/// Builds pyramid and mipmap for an in-memory field and writes the pack (used by `prepare`
/// and by `heightcast gen -o FILE.hcf`).
pub fn build_and_write(
    field: &HeightField,
    texture: Option<&Texture>,
    bake: &Bake,
    source: String,
    output: &Path,
    progress: bool,
) -> Result<PrepReport, FieldError> {
    let (w, d) = (field.width(), field.depth());
    let bar = if progress && u64::from(w) * u64::from(d) >= PROGRESS_MIN_SAMPLES {
        let bar = ProgressBar::with_draw_target(
            Some(pyramid::pyramid_work(w, d) + mipmap::mipmap_work(w, d)),
            ProgressDrawTarget::stderr(),
        );
        if let Ok(style) =
            ProgressStyle::with_template("{msg:>10} [{bar:40}] {percent:>3}% {elapsed}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut stages = Vec::new();
    let t = Instant::now();
    bar.set_message("pyramid");
    let pyramid: MaxPyramid = build_max_pyramid(field, &bar);
    stages.push(("pyramid", t.elapsed()));
    let t = Instant::now();
    bar.set_message("mipmap");
    let mipmap: CellMipmap = build_cell_mipmap(field, &bar);
    stages.push(("mipmap", t.elapsed()));
    bar.finish_and_clear();
    let (shadows, normals, tins) = bake_extras(field, bake, &mut stages);
    let t = Instant::now();
    let contents = PackContents {
        field,
        pyramid: &pyramid,
        mipmap: &mipmap,
        texture,
        shadows: shadows.as_ref(),
        normals: normals.as_ref(),
        tins: &tins,
        source,
    };
    let pack_bytes = write_pack(output, &contents)?;
    stages.push(("write", t.elapsed()));
    Ok(PrepReport {
        import: None,
        texture: None,
        pyramid_levels: pyramid.len(),
        mipmap_levels: mipmap.len(),
        tins: bake
            .tins
            .iter()
            .zip(&tins)
            .map(|(&l, t)| (l, t.len(), t.max_error, t.max_lift))
            .collect(),
        pack_bytes,
        stages,
    })
}
