//! Tile pages packed into atlas images with gutters, as a GPU texture holds
//! them: every tile in a square cell of `R + 2 g` texels, its edge texels
//! repeated `g` times around it (clamp-to-edge), so that bilinear filtering
//! anywhere inside a tile's texel centres never reads another tile.
//!
//! Input: a [`TilePage`] (OCT16 texels, tile by tile) and a gutter width.
//! Output: an [`Atlas`]: the texels row by row, `t = 0` at the top of each
//! tile's cell flipped so that image rows run downwards while tile space's
//! `v` runs up, and the placement of each slot. Memory: `4 (R + 2 g)^2`
//! bytes per tile. Single-threaded.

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

impl Atlas {
    /// Packs `page` in a near-square grid of cells.
    pub fn pack(page: &TilePage, gutter: usize) -> Atlas {
        // The format refuses R = 0; a page built in code gets 1 x 1.
        let r = usize::from(page.resolution).max(1);
        let count = page.tile_count().max(1);
        let cols = (count as f64).sqrt().ceil() as usize;
        let rows = count.div_ceil(cols);
        let c = r + 2 * gutter;
        let (width, height) = (cols * c, rows * c);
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
        Atlas {
            width,
            height,
            cols,
            resolution: r,
            gutter,
            texels,
        }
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
        let a = Atlas::pack(&page, 1);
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
}
