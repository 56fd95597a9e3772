//! Where every triangle's tile lives: its resolution, its page and slot,
//! and its texels' place in the bake's accumulation buffer.
//!
//! Input: the low-resolution mesh and a [`Resolution`] rule. Output: a
//! [`Layout`]: per triangle `R` and a [`TileAddress`]; per page its
//! resolution and triangles; the total texel count, known before pass 2 so
//! that [`Layout::check_budget`] can stop a build that would not fit.
//! Memory: 16 bytes per triangle plus 8 per page. Single-threaded, `O(T)`.
//!
//! One triangle per tile, as format 1.0 specifies (section 7.3): the
//! triangle fills the half `u + v <= 1` of its square, so half of the
//! texels are padding. Pairing two triangles that share the diagonal in one
//! square would halve the texel count (what it saves: `R (R - 1) / 2` texels
//! per triangle, 47% at R = 16) but needs a change of the format and a
//! matching that leaves unpaired triangles; the padding is not wasted work
//! for the bake (it holds the field extended across the diagonal, which
//! bilinear filtering on the diagonal reads) and compresses to little
//! (it is smooth). Measured in `docs/bake.md`.
//!
//! Pages group tiles of one resolution, in the mesh's triangle order (the
//! bake sorts triangles along a Morton curve first, so that a page covers
//! one region of the object: one read for a viewer).

use crate::error::{Error, Result};
use crate::format::TileAddress;

/// Largest tile edge, in texels (the format allows 65535; beyond this a
/// finer mesh is the better tool).
pub const MAX_TILE_RES: u16 = 256;

/// Bytes of bake memory per texel: the accumulated normal (or height) and
/// weight, four `f32` (16), and the encoded OCT16 texel the pages hold
/// until they are written (4).
pub const ACCUMULATOR_BYTES: u64 = 20;

/// How tiles are sized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resolution {
    /// Every tile `R x R`.
    Fixed(u16),
    /// Per triangle, the smallest `R` with texels no larger than this
    /// (world units) along both legs of the triangle, clamped to
    /// `1..=MAX_TILE_RES`.
    TexelSize(f64),
    /// [`auto_texel`] for a scan of this many points, resolved by the bake
    /// into a [`Resolution::TexelSize`] before the layout is made.
    Auto(u64),
}

/// One page: tiles of one resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct PageSpec {
    pub id: u32,
    pub resolution: u16,
    /// The triangles of its slots, in slot order.
    pub triangles: Vec<u32>,
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Per triangle: tile edge length.
    pub res: Vec<u16>,
    /// Per triangle: offset of its first texel in the accumulation buffer;
    /// one more entry holds the total.
    pub offset: Vec<u64>,
    pub addresses: Vec<TileAddress>,
    pub pages: Vec<PageSpec>,
}

impl Layout {
    /// Sizes every triangle's tile (`legs[t]` = lengths of the edges
    /// `p1 - p0` and `p2 - p0`, the tile's u and v axes) and groups the
    /// tiles into pages of at most `page_texels` texels (at least one tile).
    pub fn new(legs: &[[f32; 2]], rule: Resolution, page_texels: u64) -> Result<Layout> {
        let res: Vec<u16> = match rule {
            Resolution::Fixed(r) => {
                if r == 0 || r > MAX_TILE_RES {
                    return Err(Error::Invalid(format!(
                        "tile resolution {r}: expected 1 to {MAX_TILE_RES} texels"
                    )));
                }
                vec![r; legs.len()]
            }
            Resolution::TexelSize(s) => {
                if !(s > 0.0 && s.is_finite()) {
                    return Err(Error::Invalid(format!(
                        "--texel-size {s}: expected a positive length"
                    )));
                }
                legs.iter().map(|l| res_for(*l, s)).collect()
            }
            Resolution::Auto(_) => {
                return Err(Error::Invalid(
                    "automatic tile resolution must be resolved to a texel size first".into(),
                ))
            }
        };
        let mut offset = Vec::with_capacity(res.len() + 1);
        let mut total = 0u64;
        for &r in &res {
            offset.push(total);
            total += u64::from(r) * u64::from(r);
        }
        offset.push(total);

        // Pages: per resolution, consecutive triangles, up to the texel cap.
        let mut addresses = vec![TileAddress::NONE; res.len()];
        let mut pages: Vec<PageSpec> = Vec::new();
        let mut open: std::collections::BTreeMap<u16, usize> = Default::default();
        for (t, &r) in res.iter().enumerate() {
            let per_tile = u64::from(r) * u64::from(r);
            let cap = (page_texels / per_tile).max(1) as usize;
            let page = match open.get(&r) {
                Some(&p) if pages[p].triangles.len() < cap => p,
                _ => {
                    let id = pages.len() as u32;
                    pages.push(PageSpec {
                        id,
                        resolution: r,
                        triangles: Vec::new(),
                    });
                    open.insert(r, id as usize);
                    id as usize
                }
            };
            addresses[t] = TileAddress {
                page: page as u32,
                slot: pages[page].triangles.len() as u32,
            };
            pages[page].triangles.push(t as u32);
        }
        Ok(Layout {
            res,
            offset,
            addresses,
            pages,
        })
    }

    /// Texels of all tiles.
    pub fn texels(&self) -> u64 {
        self.offset.last().copied().unwrap_or(0)
    }

    /// Bake memory for the tiles: [`ACCUMULATOR_BYTES`] per texel.
    pub fn bytes(&self) -> u64 {
        self.texels() * ACCUMULATOR_BYTES
    }

    /// Fails, before any point is read, when the tiles need more than
    /// `budget` bytes, naming the largest setting of the same kind that fits.
    pub fn check_budget(&self, legs: &[[f32; 2]], rule: Resolution, budget: u64) -> Result<()> {
        let need = self.bytes();
        if need <= budget {
            return Ok(());
        }
        let fits = |r: Resolution| {
            Layout::new(legs, r, u64::MAX)
                .map(|l| l.bytes() <= budget)
                .unwrap_or(false)
        };
        let advice = match rule {
            Resolution::Fixed(r) => match (1..r).rev().find(|&x| fits(Resolution::Fixed(x))) {
                Some(x) => format!("--tile-res {x} fits"),
                None => "not even 1 x 1 tiles fit: use a coarser mesh".into(),
            },
            Resolution::Auto(_) => "a larger --texel-size".into(),
            Resolution::TexelSize(s) => match smallest_fitting_texel(legs, budget, s) {
                Some(t) => format!("--texel-size {t:.6e} fits"),
                None => "not even 1 x 1 tiles fit: use a coarser mesh".into(),
            },
        };
        Err(Error::Invalid(format!(
            "the normal-map tiles need {need} bytes ({} triangles, {} texels of {} bytes), \
             more than the memory budget of {budget} bytes: {advice}, or raise --memory-budget \
             to at least {need}",
            self.res.len(),
            self.texels(),
            ACCUMULATOR_BYTES
        )))
    }
}

/// The smallest texel size of at least `from` whose tiles fit `budget`
/// bytes, or `None` when not even 1 x 1 tiles fit. The byte count falls
/// monotonically as texels grow: bisection on a log scale.
pub fn smallest_fitting_texel(legs: &[[f32; 2]], budget: u64, from: f64) -> Option<f64> {
    let fits = |t: f64| {
        Layout::new(legs, Resolution::TexelSize(t), u64::MAX).is_ok_and(|l| l.bytes() <= budget)
    };
    if fits(from) {
        return Some(from);
    }
    let longest = legs.iter().flat_map(|l| *l).fold(0f32, f32::max) as f64;
    let top = longest.max(from) * (1.0 + 1e-6);
    if !fits(top) {
        return None;
    }
    let (mut lo, mut hi) = (from, top);
    for _ in 0..60 {
        let mid = (lo * hi).sqrt();
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    // Printed with 7 significant digits: round up past that.
    Some(hi * (1.0 + 1e-6))
}

/// The default texel size, as a fraction of the mean point spacing
/// `sqrt(area / points)`. Measured on the 2M-point generated statue (cells
/// of 0.02, `docs/bake.md`): 0.5 gives a median error of 0.15 deg and a 95th
/// percentile of 3.1 deg for 80 MB of asset, 0.75 gives 0.21 / 4.4 deg for
/// 37 MB, 1.0 gives 0.27 / 5.8 deg for 22 MB; 0.7 keeps the 95th
/// percentile under 5 deg with a margin.
pub const AUTO_TEXEL_SPACINGS: f64 = 0.7;

/// The default texel size: [`AUTO_TEXEL_SPACINGS`] times the mean spacing
/// of `points` spread over `area`, so that the tiles resolve what the scan
/// resolves, made coarser if needed to fit `budget`. `None` when nothing
/// fits.
pub fn auto_texel(legs: &[[f32; 2]], area: f64, points: u64, budget: u64) -> Option<f64> {
    let spacing = (area / points.max(1) as f64).sqrt();
    let t = if spacing > 0.0 && spacing.is_finite() {
        AUTO_TEXEL_SPACINGS * spacing
    } else {
        f64::from(legs.iter().flat_map(|l| *l).fold(0f32, f32::max)).max(f64::MIN_POSITIVE)
    };
    smallest_fitting_texel(legs, budget, t)
}

/// The tile edge for legs `l` at texel size `s`.
fn res_for(l: [f32; 2], s: f64) -> u16 {
    let longest = f64::from(l[0].max(l[1]));
    let r = (longest / s).ceil();
    if r.is_finite() {
        r.clamp(1.0, f64::from(MAX_TILE_RES)) as u16
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_resolution_pages_and_offsets() {
        let legs = vec![[1.0, 1.0]; 5];
        let l = Layout::new(&legs, Resolution::Fixed(4), 32).unwrap();
        assert_eq!(l.texels(), 80);
        assert_eq!(l.offset, vec![0, 16, 32, 48, 64, 80]);
        assert_eq!(l.pages.len(), 3, "two tiles per 32-texel page");
        assert_eq!(l.addresses[3], TileAddress { page: 1, slot: 1 });
        assert_eq!(l.pages[2].triangles, vec![4]);
    }

    #[test]
    fn texel_size_sizes_by_the_longer_leg() {
        let legs = vec![[1.0, 0.25], [0.1, 0.1], [1e9, 1.0], [0.0, 0.0]];
        let l = Layout::new(&legs, Resolution::TexelSize(0.125), 1 << 20).unwrap();
        assert_eq!(l.res, vec![8, 1, MAX_TILE_RES, 1]);
        let rs: Vec<u16> = l.pages.iter().map(|p| p.resolution).collect();
        assert_eq!(rs, vec![8, 1, MAX_TILE_RES]);
        assert_eq!(l.addresses[3], TileAddress { page: 1, slot: 1 });
    }

    #[test]
    fn over_budget_names_what_fits() {
        let legs = vec![[1.0, 1.0]; 1000];
        let l = Layout::new(&legs, Resolution::Fixed(16), 1 << 20).unwrap();
        let budget = 1000 * 8 * 8 * ACCUMULATOR_BYTES + 5;
        let e = l
            .check_budget(&legs, Resolution::Fixed(16), budget)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--tile-res 8 fits"), "{e}");

        let rule = Resolution::TexelSize(1.0 / 16.0);
        let l = Layout::new(&legs, rule, 1 << 20).unwrap();
        let e = l.check_budget(&legs, rule, budget).unwrap_err().to_string();
        assert!(e.contains("--texel-size 1.25"), "{e}");
        assert!(l.check_budget(&legs, rule, l.bytes()).is_ok());
        assert!(Layout::new(&legs, Resolution::Fixed(0), 1).is_err());
        assert!(Layout::new(&legs, Resolution::TexelSize(f64::NAN), 1).is_err());
    }
}
