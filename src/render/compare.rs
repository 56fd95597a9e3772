//! The appearance comparison: two shaded images -> per-pixel CIE ΔE 1976,
//! its statistics, and a false-colour difference image.
//!
//! Input: two [`RgbImage`]s of the same size (linear radiance; the mesh's
//! image first, the scan's second). Output: a [`Diff`] (`8 x width x
//! height` bytes: one `f32` ΔE or coverage code per pixel) and
//! [`DiffStats`]; PNG bytes on request. Memory: the diff plus one sorted
//! copy of the ΔE values for the percentiles. Threads: the per-pixel Lab
//! conversion runs on the rayon pool.
//!
//! ΔE is measured only where both images cover the pixel; pixels covered
//! by one image only are counted, never folded into the mean: a scan with
//! holes must show its holes (`only_mesh / mesh_covered`, the hole
//! fraction), not hide them behind a good average.

use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use super::color::{delta_e76, heat, linear_to_lab};
use super::shade::RgbImage;
use crate::error::{Error, Result};

/// Default full scale of the heat map, ΔE units: 10 is five times the
/// acceptance bound, so an accepted image reads dark and a failing one
/// bright.
pub const HEAT_FULL_SCALE: f32 = 10.0;

/// Colour of pixels only the mesh covers (holes in the scan): red, absent
/// from the heat map's palette.
pub const ONLY_MESH_COLOUR: [u8; 3] = [220, 20, 20];
/// Colour of pixels only the scan covers: light grey.
pub const ONLY_SCAN_COLOUR: [u8; 3] = [200, 200, 200];
/// Colour of pixels neither image covers.
pub const BACKGROUND_COLOUR: [u8; 3] = [0, 0, 0];

/// What one pixel of a comparison holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PixelDiff {
    Neither,
    OnlyMesh,
    OnlyScan,
    /// Both images cover the pixel: their ΔE 1976.
    Both(f32),
}

/// Summary of a comparison. Percentiles are nearest-rank (the smallest
/// value with at least that fraction of the values at or below it); all
/// ΔE figures are `0` when no pixel is covered by both images.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DiffStats {
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
    /// Pixels covered by both images (the ones ΔE is measured on).
    pub both: u64,
    pub only_mesh: u64,
    pub only_scan: u64,
    pub mesh_covered: u64,
    pub scan_covered: u64,
    /// `only_mesh / mesh_covered`: the share of the mesh's pixels the scan
    /// leaves empty.
    pub hole_fraction: f64,
}

/// A per-pixel comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Diff {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<PixelDiff>,
    pub stats: DiffStats,
}

/// Compares the mesh's image with the scan's.
pub fn compare(mesh: &RgbImage, scan: &RgbImage) -> Result<Diff> {
    if (mesh.width, mesh.height) != (scan.width, scan.height)
        || mesh.pixels.len() != scan.pixels.len()
    {
        return Err(Error::Invalid(format!(
            "compare: images of {} x {} and {} x {} pixels; expected equal sizes",
            mesh.width, mesh.height, scan.width, scan.height
        )));
    }
    let pixels: Vec<PixelDiff> = mesh
        .pixels
        .par_iter()
        .zip(&scan.pixels)
        .map(|(a, b)| match (a, b) {
            (None, None) => PixelDiff::Neither,
            (Some(_), None) => PixelDiff::OnlyMesh,
            (None, Some(_)) => PixelDiff::OnlyScan,
            (Some(a), Some(b)) => {
                PixelDiff::Both(delta_e76(linear_to_lab(*a), linear_to_lab(*b)) as f32)
            }
        })
        .collect();
    let stats = statistics(&pixels);
    Ok(Diff {
        width: mesh.width,
        height: mesh.height,
        pixels,
        stats,
    })
}

fn statistics(pixels: &[PixelDiff]) -> DiffStats {
    let mut values: Vec<f32> = Vec::new();
    let mut s = DiffStats::default();
    for p in pixels {
        match *p {
            PixelDiff::Neither => {}
            PixelDiff::OnlyMesh => s.only_mesh += 1,
            PixelDiff::OnlyScan => s.only_scan += 1,
            PixelDiff::Both(e) => values.push(e),
        }
    }
    s.both = values.len() as u64;
    s.mesh_covered = s.both + s.only_mesh;
    s.scan_covered = s.both + s.only_scan;
    if s.mesh_covered > 0 {
        s.hole_fraction = s.only_mesh as f64 / s.mesh_covered as f64;
    }
    if values.is_empty() {
        return s;
    }
    values.sort_unstable_by(f32::total_cmp);
    let n = values.len();
    let rank = |q: f64| {
        let i = ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
        values.get(i).copied().map_or(0.0, f64::from)
    };
    s.mean = values.iter().map(|&e| f64::from(e)).sum::<f64>() / n as f64;
    s.median = rank(0.5);
    s.p95 = rank(0.95);
    s.max = rank(1.0);
    s
}

impl Diff {
    /// The difference image as 8-bit RGB bytes: ΔE on the heat map of
    /// [`heat`] from 0 to `full_scale`, and the coverage colours
    /// ([`ONLY_MESH_COLOUR`], [`ONLY_SCAN_COLOUR`], [`BACKGROUND_COLOUR`]).
    pub fn heat_map(&self, full_scale: f32) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| match *p {
                PixelDiff::Neither => BACKGROUND_COLOUR,
                PixelDiff::OnlyMesh => ONLY_MESH_COLOUR,
                PixelDiff::OnlyScan => ONLY_SCAN_COLOUR,
                PixelDiff::Both(e) => heat(e, full_scale),
            })
            .collect()
    }
}

/// Writes 8-bit RGB bytes (`3 x width x height`, row major) as a PNG,
/// atomically ([`crate::pipeline::output::OutputFile`]); an existing file
/// is replaced only with `overwrite`.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
    overwrite: bool,
) -> Result<()> {
    let expected = 3 * width as usize * height as usize;
    let found = rgb.len();
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or_else(|| {
        Error::Invalid(format!(
            "{}: {width} x {height} RGB image needs {expected} bytes, found {found}",
            path.display()
        ))
    })?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| Error::Invalid(format!("{}: encoding PNG: {e}", path.display())))?;
    let mut f = crate::pipeline::output::OutputFile::create(path, overwrite, 1 << 16)?;
    f.write_all(png.get_ref())?;
    f.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(pixels: Vec<Option<[f32; 3]>>) -> RgbImage {
        RgbImage {
            width: pixels.len() as u32,
            height: 1,
            pixels,
        }
    }

    /// Identical pixels give 0, coverage differences are counted apart,
    /// and the percentiles follow the nearest-rank definition.
    #[test]
    fn statistics_of_a_known_diff() {
        let grey = |v: f32| Some([v; 3]);
        let a = image(vec![grey(0.2), grey(0.2), grey(0.5), None, grey(0.1), None]);
        let b = image(vec![grey(0.2), grey(0.3), grey(0.5), grey(0.4), None, None]);
        let d = compare(&a, &b).unwrap();
        let s = d.stats;
        assert_eq!((s.both, s.only_mesh, s.only_scan), (3, 1, 1));
        assert_eq!((s.mesh_covered, s.scan_covered), (4, 4));
        assert!((s.hole_fraction - 0.25).abs() < 1e-12);
        let e = delta_e76(linear_to_lab([0.2; 3]), linear_to_lab([0.3; 3]));
        assert!((s.max - e).abs() < 1e-5);
        assert!((s.mean - e / 3.0).abs() < 1e-5);
        assert_eq!(s.median, 0.0);
        assert!((s.p95 - e).abs() < 1e-5);
        assert_eq!(d.heat_map(10.0).len(), 18);
        assert!(compare(&a, &image(vec![None])).is_err());
    }
}
