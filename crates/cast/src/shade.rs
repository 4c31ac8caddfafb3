//! Shading: surface normals from the bilinear patch, a sun, an elevation colour ramp, and a
//! sky gradient for rays that hit nothing. Only what a frame asks for is computed.

use glam::Vec3;
use hc_field::Sample;
use hc_field::srgb::{from_linear, to_linear};

use crate::params::NormalSource;
use crate::traverse::{CastField, GridRay, Hit};

/// How to colour a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Unit vector towards the sun.
    pub sun: Vec3,
    /// Light that reaches faces turned away from the sun (0..1).
    pub ambient: f32,
    /// Heights mapped to the bottom and top of the colour ramp.
    pub ramp: (f32, f32),
    /// Heights at or below this are water (when the field reaches sea level).
    pub sea_level: Option<f32>,
    /// Where normals come from.
    pub normals: NormalSource,
}

impl Shading {
    /// Sun from the south-east (+x, +z) and 37 degrees up, ramp over the field's height range,
    /// water at sea level when the field has any.
    pub fn for_range(h_min: f32, h_max: f32) -> Self {
        Shading {
            sun: Vec3::new(0.45, 0.6, 0.66).normalize(),
            ambient: 0.25,
            ramp: (h_min.max(0.0).min(h_max), h_max.max(h_min + 1.0)),
            sea_level: (h_min <= 0.0 && h_max > 0.0).then_some(0.0),
            normals: NormalSource::Smooth,
        }
    }
}

/// Linear-light colour ramp: water-level greens, through browns and greys, to snow.
fn ramp(x: f32) -> Vec3 {
    const STOPS: [(f32, [f32; 3]); 5] = [
        (0.0, [0.10, 0.22, 0.08]),
        (0.3, [0.22, 0.30, 0.10]),
        (0.6, [0.30, 0.22, 0.14]),
        (0.85, [0.35, 0.33, 0.32]),
        (1.0, [0.85, 0.87, 0.90]),
    ];
    let x = x.clamp(0.0, 1.0);
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if x <= b {
            let k = (x - a) / (b - a);
            return Vec3::from(ca).lerp(Vec3::from(cb), k);
        }
    }
    Vec3::from(STOPS[4].1)
}

/// Sky colour for a ray direction (linear light).
pub fn sky(d: Vec3) -> Vec3 {
    let k = d.y.clamp(0.0, 1.0).sqrt();
    Vec3::new(0.60, 0.72, 0.85).lerp(Vec3::new(0.18, 0.32, 0.62), k)
}

/// Entries of the colour tables, over [0, 1].
pub const COLOUR_LUT: usize = 4096;

/// The colour tables shading reads instead of computing (each built once, on first use): RGBA8
/// entries are packed little-endian in a `u32` (`[r, g, b, a]` in memory), so the SIMD packets
/// can gather them.
pub struct ColourTables {
    /// [`to_srgb8`]'s table: the sRGB byte of linear `(i + 0.5) / COLOUR_LUT`.
    pub srgb: Box<[u32]>,
    /// The ramp's linear albedo at `i / (COLOUR_LUT - 1)`.
    pub albedo: Box<[[f32; 3]]>,
    /// The ramp's RGBA8 at `i / (COLOUR_LUT - 1)`: the flat colour of a hit.
    pub flat: Box<[u32]>,
    /// The sky's RGBA8 for a direction with `y = i / (COLOUR_LUT - 1)`.
    pub sky: Box<[u32]>,
}

/// The tables.
pub fn tables() -> &'static ColourTables {
    static T: std::sync::OnceLock<ColourTables> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let at = |i: usize| i as f32 / (COLOUR_LUT - 1) as f32;
        let pack = |c: Vec3| {
            u32::from_le_bytes([from_linear(c.x), from_linear(c.y), from_linear(c.z), 255])
        };
        ColourTables {
            srgb: (0..COLOUR_LUT)
                .map(|i| u32::from(from_linear((i as f32 + 0.5) / COLOUR_LUT as f32)))
                .collect(),
            albedo: (0..COLOUR_LUT).map(|i| ramp(at(i)).to_array()).collect(),
            flat: (0..COLOUR_LUT).map(|i| pack(ramp(at(i)))).collect(),
            sky: (0..COLOUR_LUT)
                .map(|i| pack(sky(Vec3::new(0.0, at(i), 0.0))))
                .collect(),
        }
    })
}

/// The entry of a table over [0, 1] nearest `x` (clamped into [0, 1]).
#[inline(always)]
pub fn lut_index(x: f32) -> usize {
    ((x.clamp(0.0, 1.0) * (COLOUR_LUT - 1) as f32 + 0.5) as usize).min(COLOUR_LUT - 1)
}

/// [`sky`] as RGBA8 from a table over `d.y` (the sky depends on nothing else): one load a
/// pixel instead of a square root, a blend and three sRGB encodings. Within one step of the
/// exact colour (a test keeps it so).
#[inline]
pub fn sky_rgba(dy: f32) -> [u8; 4] {
    tables().sky[lut_index(dy)].to_le_bytes()
}

/// Where a height falls on the colour ramp (0 at its bottom, 1 at its top; not clamped).
#[inline(always)]
pub fn ramp_x(s: &Shading, y: f32) -> f32 {
    (y - s.ramp.0) / (s.ramp.1 - s.ramp.0)
}

/// Whether a hit at height `y` is water.
#[inline(always)]
pub fn is_water(s: &Shading, y: f32) -> bool {
    s.sea_level.is_some_and(|sea| y <= sea + 0.05)
}

/// The colour of a hit at height `y` without normals, texture or fog (flat albedo: the ramp,
/// or water) as RGBA8 from a table over the ramp: within one step of the exact colour.
#[inline]
pub fn flat_rgba(s: &Shading, y: f32) -> [u8; 4] {
    if is_water(s, y) {
        return srgb8(WATER);
    }
    tables().flat[lut_index(ramp_x(s, y))].to_le_bytes()
}

/// The ramp's albedo at height `y` (linear light), from the table.
#[inline]
pub fn albedo(s: &Shading, y: f32) -> Vec3 {
    if is_water(s, y) {
        WATER
    } else {
        Vec3::from_array(tables().albedo[lut_index(ramp_x(s, y))])
    }
}

/// Water's albedo (linear light).
pub const WATER: Vec3 = Vec3::new(0.03, 0.09, 0.16);

/// Linear light to opaque RGBA8 through [`to_srgb8`].
#[inline]
pub fn srgb8(c: Vec3) -> [u8; 4] {
    [to_srgb8(c.x), to_srgb8(c.y), to_srgb8(c.z), 255]
}

/// World-space unit normal of the bilinear patch of the hit's cell at the hit point.
pub fn normal<S: Sample>(f: &CastField<'_, S>, g: &GridRay<f32>, hit: &Hit) -> Vec3 {
    let h = f.h.cell_corners(hit.c, hit.r);
    let (u, v) = g.uv(hit.c, hit.r, hit.t);
    let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let (b, c, e) = (h[1] - h[0], h[2] - h[0], h[0] - h[1] - h[2] + h[3]);
    // dy/dx and dy/dz in world units (grid units are cells).
    let (dx, dz) = ((b + e * v) / f.cell, (c + e * u) / f.cell);
    Vec3::new(-dx, 1.0, -dz).normalize()
}

/// Smooth shading normal at a hit: the gradients at the cell's four samples (central
/// differences), interpolated bilinearly. Continuous across cells, unlike [`normal`], whose
/// patch normals show each cell's facet up close.
pub fn smooth_normal<S: Sample>(f: &CastField<'_, S>, g: &GridRay<f32>, hit: &Hit) -> Vec3 {
    let (u, v) = g.uv(hit.c, hit.r, hit.t);
    let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let (c, r) = (hit.c, hit.r);
    let grad = |c, r| hc_field::vertex_gradient(&f.h, c, r, f.cell);
    blend_gradients(
        [
            grad(c, r),
            grad(c + 1, r),
            grad(c, r + 1),
            grad(c + 1, r + 1),
        ],
        u,
        v,
    )
}

/// [`smooth_normal`] from the gradients baked into the field (`CastField::normals`): the same
/// blend of the four corners' gradients, each a half float's rounding of what `smooth` computes
/// (`hc_field::NormalMap`); `smooth_normal` itself where the field has none.
pub fn baked_normal<S: Sample>(f: &CastField<'_, S>, g: &GridRay<f32>, hit: &Hit) -> Vec3 {
    let Some(words) = f.normals else {
        return smooth_normal(f, g, hit);
    };
    let (u, v) = g.uv(hit.c, hit.r, hit.t);
    let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let w = f.h.width() as usize;
    let (c, r) = (hit.c as usize, hit.r as usize);
    let at = |c: usize, r: usize| hc_field::decode_gradient(words[r * w + c]);
    blend_gradients(
        [at(c, r), at(c + 1, r), at(c, r + 1), at(c + 1, r + 1)],
        u,
        v,
    )
}

/// The unit normal of the gradient blended bilinearly from the corners' `[g00, g10, g01, g11]`
/// at `(u, v)` in the cell.
#[inline]
fn blend_gradients(g: [(f32, f32); 4], u: f32, v: f32) -> Vec3 {
    let [g00, g10, g01, g11] = g;
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let gx = lerp(lerp(g00.0, g10.0, u), lerp(g01.0, g11.0, u), v);
    let gz = lerp(lerp(g00.1, g10.1, u), lerp(g01.1, g11.1, u), v);
    Vec3::new(-gx, 1.0, -gz).normalize()
}

/// The effects a frame computes ("simulate only the effects a scene calls for"): anything off
/// here is neither computed nor read — the texture is not even handed to the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effects {
    /// Shade from surface normals and the sun (otherwise flat albedo).
    pub normals: bool,
    /// Colour from the pack's texture (otherwise the elevation ramp).
    pub texture: bool,
    /// Choose the texture's mip level from the pixel's footprint (otherwise level 0).
    pub mip: bool,
    /// A shadow ray towards the sun from every lit hit.
    pub traced_shadows: bool,
    /// Shadows baked in preprocessing (the pack's shadow mask), for the sun they were baked for.
    pub baked_shadows: bool,
    /// Exponential fog: distance at which 63% of the colour is fog; `None` = no fog.
    pub fog: Option<f32>,
    /// Sky gradient behind the terrain (otherwise black).
    pub sky: bool,
}

impl Effects {
    /// What plain data supports: normals and sky.
    pub const BASIC: Effects = Effects {
        normals: true,
        texture: false,
        mip: false,
        traced_shadows: false,
        baked_shadows: false,
        fog: None,
        sky: true,
    };

    /// No effect at all (`--effects none`, or an empty list): distances only, no colour work;
    /// the image is black.
    pub const NONE: Effects = Effects {
        normals: false,
        texture: false,
        mip: false,
        traced_shadows: false,
        baked_shadows: false,
        fog: None,
        sky: false,
    };

    /// Effects from a scene's list of names (`normals`, `texture`, `mip`, `traced-shadows`,
    /// `baked-shadows`, `fog`, `sky`); `fog_distance` is used when `fog` is listed.
    pub fn from_names<'a>(
        names: impl IntoIterator<Item = &'a str>,
        fog_distance: f32,
    ) -> Result<Effects, EffectsError> {
        let list = names
            .into_iter()
            .map(str::parse)
            .collect::<Result<Vec<Effect>, _>>()?;
        Self::from_list(&list, fog_distance)
    }

    /// Effects from a list; `fog_distance` is used when [`Effect::Fog`] is listed.
    pub fn from_list(list: &[Effect], fog_distance: f32) -> Result<Effects, EffectsError> {
        let mut e = Effects::NONE;
        for &x in list {
            e.set(x, true, fog_distance);
        }
        e.check()?;
        Ok(e)
    }

    /// Turns one effect on or off (`fog_distance` when fog is turned on), unchecked.
    pub fn set(&mut self, effect: Effect, on: bool, fog_distance: f32) {
        match effect {
            Effect::Normals => self.normals = on,
            Effect::Texture => self.texture = on,
            Effect::Mip => self.mip = on,
            Effect::TracedShadows => self.traced_shadows = on,
            Effect::BakedShadows => self.baked_shadows = on,
            Effect::Fog => self.fog = on.then_some(fog_distance),
            Effect::Sky => self.sky = on,
        }
    }

    /// Turns `effect` on if it is off and off if it is on, keeping the set valid (shadows need
    /// normals, mip needs the texture: turning one on or the other off follows); whether it
    /// is on now.
    pub fn toggle(&mut self, effect: Effect, fog_distance: f32) -> bool {
        let on = !self.has(effect);
        self.set(effect, on, fog_distance);
        if on {
            if effect == Effect::Mip {
                self.texture = true;
            }
            if matches!(effect, Effect::TracedShadows | Effect::BakedShadows) {
                self.normals = true;
            }
        } else {
            if effect == Effect::Texture {
                self.mip = false;
            }
            if effect == Effect::Normals {
                self.traced_shadows = false;
                self.baked_shadows = false;
            }
        }
        on
    }

    /// Whether `effect` is on.
    pub fn has(&self, effect: Effect) -> bool {
        match effect {
            Effect::Normals => self.normals,
            Effect::Texture => self.texture,
            Effect::Mip => self.mip,
            Effect::TracedShadows => self.traced_shadows,
            Effect::BakedShadows => self.baked_shadows,
            Effect::Fog => self.fog.is_some(),
            Effect::Sky => self.sky,
        }
    }

    /// The effects that are on, in [`Effect::ALL`] order.
    pub fn list(&self) -> impl Iterator<Item = Effect> + '_ {
        Effect::ALL.into_iter().filter(|&x| self.has(x))
    }

    /// Checks that effects which build on others have them.
    pub fn check(&self) -> Result<(), EffectsError> {
        if self.mip && !self.texture {
            return Err(EffectsError::MipNeedsTexture);
        }
        if (self.traced_shadows || self.baked_shadows) && !self.normals {
            return Err(EffectsError::ShadowsNeedNormals);
        }
        Ok(())
    }
}

/// One effect a scene can list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Effect {
    /// Sun shading from smooth surface normals.
    Normals,
    /// Colour from the pack's texture.
    Texture,
    /// Texture mip level from the pixel footprint.
    Mip,
    /// A secondary ray to the sun from every lit hit.
    TracedShadows,
    /// The pack's baked shadow mask.
    BakedShadows,
    /// Exponential fog.
    Fog,
    /// Sky gradient behind the terrain.
    Sky,
}

impl Effect {
    /// Every effect, in the order scenes and help texts list them.
    pub const ALL: [Effect; 7] = [
        Effect::Normals,
        Effect::Texture,
        Effect::Mip,
        Effect::TracedShadows,
        Effect::BakedShadows,
        Effect::Fog,
        Effect::Sky,
    ];
    /// Every effect's name, in [`Effect::ALL`] order.
    pub const NAMES: [&'static str; 7] = [
        "normals",
        "texture",
        "mip",
        "traced-shadows",
        "baked-shadows",
        "fog",
        "sky",
    ];

    /// The effect's name in scene files and on the command line.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

impl std::str::FromStr for Effect {
    type Err = EffectsError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Effect::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| EffectsError::Unknown(s.to_string()))
    }
}

impl<'de> serde::Deserialize<'de> for Effect {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

impl serde::Serialize for Effect {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl std::fmt::Display for Effect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A list of effects that cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EffectsError {
    /// A name that is no effect.
    #[error(
        "unknown effect '{0}' (normals, texture, mip, traced-shadows, baked-shadows, fog, sky)"
    )]
    Unknown(String),
    /// `mip` without `texture`.
    #[error("effect 'mip' needs 'texture'")]
    MipNeedsTexture,
    /// A shadow effect without `normals`.
    #[error("shadow effects need 'normals'")]
    ShadowsNeedNormals,
}

/// Counts of the work effects did in a tile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EffectStats {
    /// Texels read.
    pub texels: u64,
    /// Shadow rays cast.
    pub shadow_rays: u64,
    /// Baked shadow-mask lookups.
    pub mask_reads: u64,
}

/// A texture draped over the field's extent, for sampling.
pub struct Drape<'a> {
    /// The texture and its mips.
    pub texture: &'a hc_field::Texture,
    /// Field extent in grid units (W - 1, D - 1): texture coordinates are position / extent.
    pub extent: [f32; 2],
    /// World size of one pixel per unit of distance along the ray (2 tan(fov/2) / height).
    pub pixel_angle: f32,
    /// Field cell size.
    pub cell: f32,
    /// Added to the mip level chosen from the footprint (log2 units).
    pub mip_bias: f32,
}

impl Drape<'_> {
    /// Bilinear sample (linear light) at grid position `(x, z)`, on the mip level that fits a
    /// footprint `t * pixel_angle` wide (or level 0).
    pub fn sample(&self, x: f32, z: f32, t: f32, mip: bool, stats: &mut EffectStats) -> Vec3 {
        let levels = self.texture.levels();
        let top = &levels[0];
        let level = if mip {
            let texel_world = self.extent[0].max(1e-6) * self.cell / top.width() as f32;
            let footprint = t * self.pixel_angle;
            (((footprint / texel_world).max(1.0).log2() + self.mip_bias)
                .round()
                .max(0.0) as usize)
                .min(levels.len() - 1)
        } else {
            0
        };
        let l = &levels[level];
        let (w, h) = (l.width(), l.height());
        let u = (x / self.extent[0].max(1e-6)).clamp(0.0, 1.0) * w as f32 - 0.5;
        let v = (z / self.extent[1].max(1e-6)).clamp(0.0, 1.0) * h as f32 - 0.5;
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = (u - u0, v - v0);
        let at = |i: f32, j: f32| {
            let t = l.texel(
                (i.max(0.0) as u32).min(w - 1),
                (j.max(0.0) as u32).min(h - 1),
            );
            Vec3::new(to_linear(t[0]), to_linear(t[1]), to_linear(t[2]))
        };
        stats.texels += 4;
        let top_row = at(u0, v0).lerp(at(u0 + 1.0, v0), fu);
        let bottom_row = at(u0, v0 + 1.0).lerp(at(u0 + 1.0, v0 + 1.0), fu);
        top_row.lerp(bottom_row, fv)
    }
}

/// Colour of a hit (linear light), with the frame's effects. `shadowed` is asked only when
/// traced shadows are on and the surface faces the sun.
#[allow(clippy::too_many_arguments)]
pub fn shade_hit<S: Sample>(
    f: &CastField<'_, S>,
    s: &Shading,
    fx: &Effects,
    drape: Option<&Drape<'_>>,
    mask: Option<&hc_field::ShadowMask>,
    g: &GridRay<f32>,
    hit: &Hit,
    stats: &mut EffectStats,
    shadowed: impl FnOnce(Vec3) -> bool,
) -> Vec3 {
    let y = g.at(hit.t)[1];
    // Absolute grid coordinates, for the texture and the shadow mask.
    let [x, z] = g.grid_xz(hit.t);
    let albedo = match drape.filter(|_| fx.texture) {
        Some(d) => d.sample(x, z, hit.t, fx.mip, stats),
        None => albedo(s, y),
    };
    let mut colour = if fx.normals {
        let n = match s.normals {
            NormalSource::Smooth => smooth_normal(f, g, hit),
            NormalSource::Cell => normal(f, g, hit),
            NormalSource::Baked => baked_normal(f, g, hit),
        };
        let mut diffuse = n.dot(s.sun).max(0.0);
        if fx.traced_shadows && diffuse > 0.0 {
            stats.shadow_rays += 1;
            if shadowed(n) {
                diffuse = 0.0;
            }
        }
        if let (true, Some(m)) = (fx.baked_shadows, mask)
            && diffuse > 0.0
        {
            stats.mask_reads += 1;
            diffuse *= m.sample(x, z);
        }
        albedo * (s.ambient + (1.0 - s.ambient) * diffuse)
    } else {
        albedo
    };
    if let Some(fog) = fx.fog {
        colour = colour.lerp(FOG, fog_amount(hit.t, fog));
    }
    colour
}

/// The fog's colour (linear light): the sky at the horizon.
pub const FOG: Vec3 = Vec3::new(0.60, 0.72, 0.85);

/// How much of a hit `t` away is fog, for fog of distance `fog`: `1 - e^(-t / fog)`.
#[inline(always)]
pub fn fog_amount(t: f32, fog: f32) -> f32 {
    1.0 - exp_neg(t / fog)
}

/// `ln 2` in two parts for [`exp_neg`]'s reduction (the high part exact in few bits).
pub(crate) const LN2_HI: f32 = 0.693_359_4;
/// The low part.
pub(crate) const LN2_LO: f32 = -2.121_944_4e-4;
/// Cephes' `expf` polynomial, highest degree first.
pub(crate) const EXP_P: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    0.5,
];

/// `e^(-x)` for `x >= 0`, within 2 ulp of the exact value (0 past `x = 87`, where it would be
/// subnormal): Cody and Waite's reduction by `ln 2` in two parts and Cephes' degree-7
/// polynomial for `expf`. Written as plain f32 operations in a fixed order (no fused
/// multiply-add, no library call), so the SIMD packets' fog (`crate::packet`) is its exact
/// twin, where `f32::exp` is whatever the platform's libm does.
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    let v = (-x).clamp(-87.0, 0.0);
    let n = (v * std::f32::consts::LOG2_E + 0.5).floor();
    let r = (v - n * LN2_HI) - n * LN2_LO;
    let z = r * r;
    let mut p = EXP_P[0];
    for c in &EXP_P[1..] {
        p = p * r + c;
    }
    let e = ((p * z + r) + 1.0) * f32::from_bits(((n as i32 + 127) as u32) << 23);
    if x > 87.0 { 0.0 } else { e }
}

/// Linear light to an 8-bit sRGB channel through a 4096-entry table (three `powf` a pixel
/// cost as much as casting a short ray). Within one step of
/// [`hc_field::srgb::from_linear`].
#[inline]
pub fn to_srgb8(x: f32) -> u8 {
    tables().srgb[srgb_index(x)] as u8
}

/// The entry of [`ColourTables::srgb`] for linear `x`.
#[inline(always)]
pub fn srgb_index(x: f32) -> usize {
    (x.clamp(0.0, 1.0) * (COLOUR_LUT as f32 - 1.0)) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_tables_are_within_one_step() {
        let s = Shading::for_range(-20.0, 300.0);
        let cases = [0.0f32, 1e-4, 0.5, 0.9999, 1.0, -3.0, 7.0];
        for i in 0..=20000 {
            let x = if i < cases.len() {
                cases[i]
            } else {
                (i as f32 - 1000.0) / 18000.0
            };
            let d = Vec3::new(0.3, x, -0.2);
            let (want, got) = (sky(d), sky_rgba(x));
            for k in 0..3 {
                assert!(
                    from_linear(want[k]).abs_diff(got[k]) <= 1,
                    "sky at {x}: {want:?} vs {got:?}"
                );
            }
            let y = -20.0 + 320.0 * x;
            let want = shade_hit_flat(&s, y);
            let got = flat_rgba(&s, y);
            for k in 0..3 {
                assert!(
                    from_linear(want[k]).abs_diff(got[k]) <= 1,
                    "flat at {y}: {want:?} vs {got:?}"
                );
            }
        }
    }

    /// The exact flat colour, without normals, texture or fog.
    fn shade_hit_flat(s: &Shading, y: f32) -> Vec3 {
        if is_water(s, y) {
            WATER
        } else {
            ramp(ramp_x(s, y))
        }
    }

    #[test]
    fn exp_neg_is_within_two_ulp() {
        let ulp = |a: f32, b: f32| (a.to_bits() as i64 - b.to_bits() as i64).abs();
        let mut x = 0.0f32;
        while x < 87.0 {
            let want = (-f64::from(x)).exp() as f32;
            let got = exp_neg(x);
            assert!(ulp(want, got) <= 2, "e^-{x}: {want} vs {got}");
            x = (x * 1.0007).max(x + 1e-6);
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(88.0), 0.0);
        assert_eq!(exp_neg(f32::INFINITY), 0.0);
        assert!(fog_amount(0.0, 5.0) == 0.0 && (fog_amount(5.0, 5.0) - 0.632_120_5).abs() < 1e-6);
    }

    #[test]
    fn srgb_table_is_within_one_step() {
        for i in 0..=10000 {
            let x = i as f32 / 10000.0;
            assert!(to_srgb8(x).abs_diff(from_linear(x)) <= 1, "{x}");
        }
    }
}
