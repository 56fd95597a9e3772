//! Tile pages packed into atlas images with gutters, as a GPU texture holds
//! them: every tile in a square cell of `R + 2 g` texels, its edge texels
//! repeated `g` times around it (clamp-to-edge), so that bilinear filtering
//! anywhere inside a tile's texel centres never reads another tile.
//!
//! Input: a [`TilePage`] (OCT16 texels, tile by tile) and a gutter width.
//! Output: an [`Atlas`]: the texels row by row, `t = 0` at the top of each
//! tile's cell flipped so that image rows run downwards while tile space's
//! `v` runs up, and the placement of each slot. Memory: `4 (R + 2 g)^2`
//! bytes per tile, and at most [`MAX_ATLAS_TEXELS`] texels in all: an
//! atlas is sized from counts an untrusted file declares, so its size is
//! checked before anything is allocated. Single-threaded.

use crate::format::TilePage;

/// A page's tiles as one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Atlas {
    pub width: usize,
    pub height: usize,
    /// Tiles per atlas row.
    pub cols: usize,
    pub resolution: usize,
    pub gutter: usize,
    /// OCT16 texels, row by row from the top.
    pub texels: Vec<[u16; 2]>,
}

/// The most texels one atlas may have: 2^26 (an 8192 x 8192 image, 256 MiB
/// of OCT16 texels, about 2.5 GiB while `ivga extract` turns it into PNG
/// and EXR). A limit of this tool, not of the format: ivga's own pages
/// hold 2^18 texels (`bake::build::Params::page_texels`), but a page may
/// declare up to 4 GiB of texels, or a gutter may multiply small tiles.
pub const MAX_ATLAS_TEXELS: u64 = 1 << 26;

/// Tiles per atlas row for `count` tiles: `ceil(sqrt(count))`.
pub(crate) fn columns(count: u64) -> u64 {
    let mut c = (count as f64).sqrt().ceil() as u64;
    // `sqrt` of a large `u64` rounds; step to the exact ceiling.
    while c > 1 && (c - 1).saturating_mul(c - 1) >= count {
        c -= 1;
    }
    while c.saturating_mul(c) < count {
        c += 1;
    }
    c
}

impl Atlas {
    /// Width and height in texels of the atlas of `count` tiles of
    /// `r x r` with `gutter`, computed without overflow (`None` past
    /// `u64`); `(0, 0)` for no tiles.
    pub fn size_for(count: u64, r: u16, gutter: usize) -> Option<(u64, u64)> {
        if count == 0 {
            return Some((0, 0));
        }
        let cols = columns(count);
        let rows = count.div_ceil(cols);
        let c = u64::from(r.max(1)).checked_add(2u64.checked_mul(gutter as u64)?)?;
        Some((cols.checked_mul(c)?, rows.checked_mul(c)?))
    }

    /// Texels of that atlas, `u64::MAX` where it overflows.
    pub fn texels_for(count: u64, r: u16, gutter: usize) -> u64 {
        Atlas::size_for(count, r, gutter)
            .and_then(|(w, h)| w.checked_mul(h))
            .unwrap_or(u64::MAX)
    }

    /// Packs `page` in a near-square grid of cells; `None` when the atlas
    /// would have more than [`MAX_ATLAS_TEXELS`] texels (callers that
    /// report why check [`Atlas::texels_for`] first). A page of no tiles
    /// gives an empty (0 x 0) atlas.
    pub fn pack(page: &TilePage, gutter: usize) -> Option<Atlas> {
        // The format refuses R = 0; a page built in code gets 1 x 1.
        let r = usize::from(page.resolution).max(1);
        let count = page.tile_count();
        if Atlas::texels_for(count as u64, page.resolution, gutter) > MAX_ATLAS_TEXELS {
            return None;
        }
        let cols = (columns(count as u64) as usize).max(1);
        let rows = count.div_ceil(cols);
        let c = r + 2 * gutter;
        let (width, height) = if count == 0 {
            (0, 0)
        } else {
            (cols * c, rows * c)
        };
        let mut texels = vec![[32768u16, 32768]; width * height];
        for slot in 0..page.tile_count() {
            let Some(tile) = page.tile(slot) else {
                continue;
            };
            let (ox, oy) = ((slot % cols) * c, (slot / cols) * c);
            for y in 0..c {
                // Image row y of the cell shows tile row t, v upwards.
                let t = (c - 1 - y).saturating_sub(gutter).min(r - 1);
                for x in 0..c {
                    let s = x.saturating_sub(gutter).min(r - 1);
                    if let Some(&q) = tile.get(t * r + s) {
                        texels[(oy + y) * width + ox + x] = q;
                    }
                }
            }
        }
        Some(Atlas {
            width,
            height,
            cols,
            resolution: r,
            gutter,
            texels,
        })
    }

    /// The atlas texel (column, row from the top) holding texel `(s, t)` of
    /// `slot`.
    pub fn position(&self, slot: usize, s: usize, t: usize) -> (usize, usize) {
        let c = self.resolution + 2 * self.gutter;
        let (ox, oy) = ((slot % self.cols) * c, (slot / self.cols) * c);
        (
            ox + self.gutter + s,
            oy + self.gutter + (self.resolution - 1 - t),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gutters_repeat_the_edge_texels() {
        let r = 3u16;
        let page = TilePage {
            page: 0,
            resolution: r,
            texels: (0..2 * 9).map(|i| [i as u16, 0]).collect(),
        };
        let a = Atlas::pack(&page, 1).expect("a small atlas");
        assert_eq!((a.width, a.height, a.cols), (10, 5, 2));
        for slot in 0..2 {
            for t in 0..3 {
                for s in 0..3 {
                    let (x, y) = a.position(slot, s, t);
                    assert_eq!(a.texels[y * a.width + x][0] as usize, slot * 9 + t * 3 + s);
                }
            }
        }
        // Slot 1's cell starts at x = 5; its gutter column x = 5 repeats s = 0,
        // its top gutter row repeats t = 2, the corner repeats (0, 2).
        let at = |x: usize, y: usize| a.texels[y * a.width + x][0] as usize;
        assert_eq!(at(5, 2), 9 + 3);
        assert_eq!(at(6, 0), 9 + 6);
        assert_eq!(at(5, 0), 9 + 6);
        assert_eq!(at(9, 4), 9 + 2);
    }

    /// Issue 22 item 9: a page of no tiles at resolution 65535 (which the
    /// format allows: its payload is the 16-byte header) made `pack`
    /// allocate one 65537^2 cell, 17 GB; it is now an empty atlas, and a
    /// page whose atlas passes the limit is refused before allocation.
    #[test]
    fn empty_page_at_max_resolution_allocates_nothing() {
        let page = TilePage {
            page: 0,
            resolution: u16::MAX,
            texels: Vec::new(),
        };
        let a = Atlas::pack(&page, 1).expect("an empty atlas");
        assert_eq!((a.width, a.height, a.texels.len()), (0, 0, 0));
        assert_eq!(Atlas::texels_for(0, u16::MAX, 64), 0);
        // One tile of 65535^2 with a gutter of 1: 65537^2 texels.
        assert_eq!(Atlas::texels_for(1, u16::MAX, 1), 65537 * 65537);
        assert!(Atlas::texels_for(1, u16::MAX, 1) > MAX_ATLAS_TEXELS);
        // 2^18 tiles of 1 x 1 with a gutter of 64: 129^2 each.
        assert_eq!(Atlas::texels_for(1 << 18, 1, 64), (1 << 18) * 129 * 129);
        assert_eq!(Atlas::texels_for(u64::MAX, u16::MAX, usize::MAX), u64::MAX);
        // One texel, but a gutter that makes its cell 10001^2 > 2^26.
        let small = TilePage {
            page: 0,
            resolution: 1,
            texels: vec![[0, 0]],
        };
        assert!(Atlas::pack(&small, 5000).is_none());
        assert!(Atlas::pack(&small, 64).is_some());
    }

    #[test]
    fn columns_are_the_exact_ceiling_of_the_square_root() {
        for n in 1..2000u64 {
            let c = columns(n);
            assert!(c * c >= n && (c - 1) * (c - 1) < n, "{n}: {c}");
        }
        assert_eq!(columns(u64::MAX), 1 << 32);
    }
}
