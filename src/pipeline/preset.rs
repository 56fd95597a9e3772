//! `--preset draft|default|high`: one name for every knob of a build
//! (mesh resolution, texel size, mesh codec) and of its lighting (paths a
//! grid vertex, grid memory), chosen from the measured size/appearance
//! curve (docs/bench/curve.md, `tools/bench/asset_curve.sh`).
//!
//! Input: a [`Preset`]; output: its [`Knobs`], plain values that the CLI
//! turns into the stages' parameters wherever the user gave no knob of
//! their own, and a [`Record`] stored in the asset's `META.params.preset`
//! so that a later stage (and a person) can tell what the asset was built
//! as. No I/O, no threads, a few bytes.
//!
//! The mesh resolution is a number of points a triangle rather than a cell
//! size or a triangle count, so that a preset means the same on a
//! 100 000-point bunny and on a billion-point statue: the sampling pass
//! that resolves `--triangles` counts the scan's points and turns
//! `points / points_per_triangle` (clamped) into a cell size from the
//! scan's own extent ([`crate::simplify::build::Resolution::Density`]).
//! Tiles are a fixed `R x R` a triangle for the same reason: texels a point
//! are then `R^2 / points_per_triangle` whatever the scan's size, and so is
//! the asset's size relative to the scan's.

use serde::Serialize;

use crate::bake::layout::{Resolution as TileResolution, ACCUMULATOR_BYTES};
use crate::format::tiles::codec::TexelCodec;
use crate::pipeline::asset::MeshChoice;
use crate::simplify::build::{Density, Resolution};

/// A named set of knobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// A quick look: a quarter of the default's triangles, 2 x 2 tiles,
    /// a quarter of its light paths.
    Draft,
    /// The curve's pick: at most 10% of the binary scan's size with a
    /// close-up mean ΔE at most 1 (docs/bench/curve.md).
    #[default]
    Default,
    /// Near-lossless, for archiving: texels at the scan's point spacing.
    High,
}

/// The compact mesh's grid step, in cells: each vertex moves at most
/// `step x sqrt(3) / 2`, 0.34% of a cell, far below the clustering's own
/// error (docs/format-sizes.md); every preset uses it.
pub const COMPACT_STEP_CELLS: f64 = 1.0 / 256.0;

/// The default preset's tile edge, texels.
pub const DEFAULT_TILE_RES: u16 = 8;

/// What a preset sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knobs {
    /// The mesh resolution (see the module documentation).
    pub density: Density,
    /// How the bake sizes the tiles.
    pub tiles: TileResolution,
    /// How the tile pages store their texels.
    pub tile_codec: TexelCodec,
    /// How the asset stores its mesh.
    pub mesh: MeshChoice,
    /// `ivga light`'s settings for an asset of this preset.
    pub light: LightKnobs,
}

/// The lighting a preset implies: `ivga light --preset` takes these where
/// `--samples` and `--grid-budget` are not given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LightKnobs {
    /// Paths a grid vertex (`--samples`).
    pub samples: u32,
    /// The most memory one grid may take, MiB (`--grid-budget`): the grid's
    /// resolution follows the object's size, capped by this.
    pub grid_budget_mib: u64,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Draft, Preset::Default, Preset::High];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Draft => "draft",
            Preset::Default => "default",
            Preset::High => "high",
        }
    }

    /// The knobs; every value comes from docs/bench/curve.md (mesh and
    /// tiles) or docs/light.md (paths and grids).
    pub fn knobs(self) -> Knobs {
        let compact = MeshChoice::Compact {
            step_cells: COMPACT_STEP_CELLS,
        };
        // The floor keeps small scans above the simplification's "too
        // few triangles to make a surface" refusal; the ceiling keeps the
        // clustering's cell table (192 bytes a cell, about one cell for
        // two triangles) under 1 GiB on a billion-point scan.
        let density = |points_per_triangle| Density {
            points_per_triangle,
            min_triangles: 2_000,
            max_triangles: 10_000_000,
        };
        match self {
            Preset::Draft => Knobs {
                density: density(160.0),
                tiles: TileResolution::Fixed(2),
                tile_codec: TexelCodec::LocalOct8,
                mesh: compact,
                light: LightKnobs {
                    samples: 256,
                    grid_budget_mib: 64,
                },
            },
            Preset::Default => Knobs {
                density: density(40.0),
                tiles: TileResolution::Fixed(DEFAULT_TILE_RES),
                // In the interpolated vertex normal's frame, 8 bits: a
                // fraction of OCT16's bytes at the same close-up ΔE
                // (docs/bench/curve.md).
                tile_codec: TexelCodec::LocalOct8,
                mesh: compact,
                light: LightKnobs {
                    samples: 1024,
                    grid_budget_mib: 256,
                },
            },
            Preset::High => Knobs {
                density: density(10.0),
                // Texels at 0.7 of the point spacing: every point has a
                // texel of its own (docs/bake.md).
                tiles: TileResolution::Auto(0),
                // OCT16's precision, in the local frame that zstd shrinks.
                tile_codec: TexelCodec::LocalOct16,
                mesh: compact,
                light: LightKnobs {
                    samples: 4096,
                    grid_budget_mib: 1024,
                },
            },
        }
    }

    /// The mesh resolution of the knobs as the simplification takes it.
    pub fn resolution(self) -> Resolution {
        Resolution::Density(self.knobs().density)
    }

    /// [`Preset::resolution`] with its triangle ceiling lowered so that the
    /// preset's fixed-size tiles fit the bake's memory budget (`budget`
    /// bytes, [`ACCUMULATOR_BYTES`] a texel) on any scan: without it, a
    /// billion points at 40 a triangle ask for 10 million 8 x 8 tiles,
    /// 12.8 GB of accumulators, and the bake refuses. The ceiling fills
    /// half the budget with tiles: the other half covers the sampling
    /// pass's estimate of the triangle count, which overshoots on detailed
    /// surfaces at large counts, and the bake's per-triangle structures
    /// (the mesh, the locator, the tree), so that the whole bake stays
    /// near the budget (docs/bench/scale.md). Presets with automatic
    /// texels fit the budget by coarsening the texels instead and keep
    /// their ceiling.
    pub fn resolution_within(self, budget: u64) -> Resolution {
        let mut d = self.knobs().density;
        if let TileResolution::Fixed(r) = self.knobs().tiles {
            let texels_a_triangle = u64::from(r) * u64::from(r);
            let fit = budget / 2 / (texels_a_triangle * ACCUMULATOR_BYTES);
            d.max_triangles = d.max_triangles.min(fit.max(d.min_triangles));
        }
        Resolution::Density(d)
    }
}

/// `META.params.preset`: the preset an asset was built with and the
/// lighting it implies. Knobs the user overrode are listed by name; the
/// values actually used are in `params.simplify` and `params.bake`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Record {
    pub name: Preset,
    pub overridden: Vec<&'static str>,
    pub light: LightKnobs,
}

impl Record {
    pub fn new(preset: Preset, overridden: Vec<&'static str>) -> Record {
        Record {
            name: preset,
            overridden,
            light: preset.knobs().light,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At every scan size the default preset's tiles fit the default
    /// 2 GiB bake budget, and below the ceiling the budget changes nothing.
    #[test]
    fn fixed_tiles_fit_the_budget_at_any_size() {
        let budget = 2u64 << 30;
        for p in Preset::ALL {
            let Resolution::Density(d) = p.resolution_within(budget) else {
                unreachable!()
            };
            if let TileResolution::Fixed(r) = p.knobs().tiles {
                let texels = d.triangles(u64::MAX) * u64::from(r) * u64::from(r);
                assert!(texels * ACCUMULATOR_BYTES <= budget / 2, "{}", p.name());
            }
            // 2 million points: far below any ceiling.
            assert_eq!(
                d.triangles(2_000_000),
                p.knobs().density.triangles(2_000_000),
                "{}",
                p.name()
            );
        }
        let Resolution::Density(d) = Preset::Default.resolution_within(budget) else {
            unreachable!()
        };
        assert_eq!(d.triangles(1_000_000_000), 838_860);
        // A budget too small for the floor keeps the floor (the bake then
        // refuses with the resolution that would fit).
        let Resolution::Density(d) = Preset::Default.resolution_within(1 << 20) else {
            unreachable!()
        };
        assert_eq!(d.max_triangles, d.min_triangles);
    }

    /// docs/presets.md's table says what each preset sets: its row must
    /// carry the knobs' values.
    #[test]
    fn the_documented_table_is_the_knobs() {
        let doc = include_str!("../../docs/presets.md");
        for p in Preset::ALL {
            let k = p.knobs();
            let row = doc
                .lines()
                .find(|l| l.starts_with(&format!("| {} |", p.name())))
                .unwrap_or_else(|| panic!("docs/presets.md has no row for {}", p.name()));
            let d = k.density;
            let tiles = match k.tiles {
                TileResolution::Fixed(r) => format!("| {r} x {r} |"),
                TileResolution::Auto(_) => "(`auto`)".to_string(),
                TileResolution::TexelSize(t) => format!("{t}"),
            };
            let words = |n: u64| {
                // 10000000 as the table writes it: 10 000 000.
                let s = n.to_string();
                let mut out = String::new();
                for (i, c) in s.chars().enumerate() {
                    if i > 0 && (s.len() - i).is_multiple_of(3) {
                        out.push(' ');
                    }
                    out.push(c);
                }
                out
            };
            let want = [
                format!(
                    "| {} ({}, {}) |",
                    d.points_per_triangle,
                    words(d.min_triangles),
                    words(d.max_triangles)
                ),
                tiles,
                format!("| {} |", k.tile_codec.name()),
                format!("| {}, {} MiB |", k.light.samples, k.light.grid_budget_mib),
            ];
            for w in want {
                assert!(row.contains(&w), "{}: {w:?} not in {row:?}", p.name());
            }
            assert_eq!(
                k.mesh,
                MeshChoice::Compact {
                    step_cells: COMPACT_STEP_CELLS
                }
            );
            assert!(row.contains("| compact (1/256 cell) |"), "{row}");
        }
    }

    #[test]
    fn a_higher_preset_never_costs_less() {
        let k: Vec<Knobs> = Preset::ALL.iter().map(|p| p.knobs()).collect();
        for w in k.windows(2) {
            assert!(w[0].density.points_per_triangle > w[1].density.points_per_triangle);
            assert!(w[0].light.samples < w[1].light.samples);
            assert!(w[0].light.grid_budget_mib < w[1].light.grid_budget_mib);
        }
        assert_eq!(Preset::default(), Preset::Default);
    }

    /// Triangles follow the point count between the floor and the
    /// ceiling, and never exceed one a point.
    #[test]
    fn density_resolves_from_the_point_count() {
        let d = Preset::Default.knobs().density;
        assert_eq!(d.triangles(2_000_000), 50_000);
        assert_eq!(d.triangles(40_000), 2_000);
        assert_eq!(d.triangles(1_000), 1_000);
        assert_eq!(d.triangles(1_000_000_000), 10_000_000);
    }
}
