//! The build parameters an asset records in its metadata (`META`'s
//! `params` object), as typed, versioned values.
//!
//! Input of a reader: a [`Metadata`]'s `params` JSON; output: a
//! [`BuildParams`]. Input of a writer: a [`BuildParams`]; output: the JSON
//! value stored back in [`Metadata::params`]. The JSON goes through
//! `serde_json::Value`, whose objects keep their keys sorted, so the bytes a
//! writer stores depend on the values only, not on the order of the fields
//! below: an asset written before these types existed reads, and writes
//! back, byte for byte. Memory: the JSON tree and its typed copy, a few
//! kilobytes. No threads.
//!
//! What is typed: every parameter a later stage reads (the clustering cell
//! and point count that `ivga bake` measures its reach and texel size in)
//! and every setting a stage records. The stages' reports are recorded as
//! their serialized form with timings removed ([`StageReport`]): they are
//! for people and tools reading the asset, and no stage reads them back.
//! Version history: 0 (no `version` key): written before the quality pass
//! sampled; 1: adds `version`, `simplify.quality_sample` and the sampling
//! figures in `simplify.report.quality`; 2: adds `bake.tile_codec` and
//! `bake.tile_mips` (absent: OCT16 `TILE` pages without mips, all that
//! versions 0 and 1 wrote). A reader takes any version up to
//! [`PARAMS_VERSION`]; keys it does not know are kept in
//! [`BuildParams::other`] and written back unchanged.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::tiles::codec::TexelCodec;
use super::types::Metadata;
use super::writer::TileEncoding;
use crate::error::{Error, Result};

/// The layout of [`BuildParams`] this build writes.
pub const PARAMS_VERSION: u32 = 2;

/// `META.params`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildParams {
    /// The layout's version; absent (0) in assets of older builds.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub version: u32,
    /// `ivga simplify` (and the first half of `ivga build`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simplify: Option<SimplifyParams>,
    /// `ivga bake` (and the second half of `ivga build`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bake: Option<BakeParams>,
    /// Other stages' keys (`light`) and keys of later versions, as found.
    #[serde(flatten)]
    pub other: Map<String, Value>,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A stage's report as it serialized, without its timings (printed, not
/// stored: the same scan and parameters then give the same asset, byte
/// for byte).
pub type StageReport = Map<String, Value>;

/// `params.simplify`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimplifyParams {
    pub resolution: ResolutionParam,
    pub chunk_bytes: usize,
    pub max_cells: u64,
    /// Target size of the sample that a triangle count's cell size is
    /// estimated from.
    pub sample_points: usize,
    pub pseudo_inverse_eps: PseudoInverseEps,
    pub triangulation: TriangulationParams,
    /// The points the quality pass measured; absent in version 0 assets,
    /// which measured every point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality_sample: Option<QualitySampleParam>,
    pub report: SimplifyRecord,
}

/// `params.simplify.resolution`: what was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ResolutionParam {
    Cell { cell: f64 },
    Triangles { triangles: u64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PseudoInverseEps {
    pub points: f64,
    pub mesh: f64,
}

/// The triangulation's settings (types as `simplify::triangulate::Params`
/// has them: an `f32` is stored as its exact `f64` value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriangulationParams {
    pub radius_cells: i64,
    pub max_edge_cells: f32,
    pub cone_deg: f32,
    pub weld_cells: f32,
}

/// `params.simplify.quality_sample`: `"all"` or a number of points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum QualitySampleParam {
    Points(u64),
    All(AllTag),
}

/// The string `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AllTag {
    #[serde(rename = "all")]
    All,
}

/// `params.simplify.report`: the simplification's report; the two figures
/// a later stage reads are typed, the rest kept as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimplifyRecord {
    /// The clustering cell size, in world units: the bake measures its
    /// reach in it.
    pub cell: f64,
    pub clustering: ClusteringRecord,
    #[serde(flatten)]
    pub rest: StageReport,
}

/// `params.simplify.report.clustering`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClusteringRecord {
    /// Points clustered: the bake's default texel size is derived from it.
    pub points: u64,
    #[serde(flatten)]
    pub rest: StageReport,
}

/// `params.bake`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeParams {
    pub tiles: TilesParam,
    pub memory_budget: u64,
    pub max_distance_cells: f64,
    /// Cell of the bake's triangle locator, in world units.
    pub locator_cell: f64,
    /// `max_distance_cells x locator_cell`.
    pub max_distance: f64,
    pub page_texels: u64,
    pub stitch: bool,
    pub report: StageReport,
    /// The measuring pass's report (`--measure`), `null` without it.
    pub accuracy: Option<StageReport>,
    /// The tile codec's name (`--tile-codec`, [`TexelCodec::name`]);
    /// absent before version 2 (`oct16`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tile_codec: Option<String>,
    /// Mip levels below level 0 (`--tile-mips`); absent before version 2 (0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tile_mips: Option<MipsParam>,
}

/// `params.bake.tile_mips`: a count, or `"all"` (down to 1 x 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum MipsParam {
    Count(u8),
    All(AllTag),
}

impl MipsParam {
    /// The writer's mip count: `all` is the most a `u8` holds, which the
    /// writer clamps to each page's levels.
    pub fn levels_below_zero(self) -> u8 {
        match self {
            MipsParam::Count(n) => n,
            MipsParam::All(_) => u8::MAX,
        }
    }

    pub fn from_levels_below_zero(n: u8) -> Self {
        if n == u8::MAX {
            MipsParam::All(AllTag::All)
        } else {
            MipsParam::Count(n)
        }
    }
}

impl BakeParams {
    /// The tile encoding this bake recorded; `None` where it names a codec
    /// this build does not know.
    pub fn tile_encoding(&self) -> Option<TileEncoding> {
        let codec = match &self.tile_codec {
            None => TexelCodec::Oct16,
            Some(name) => TexelCodec::from_name(name)?,
        };
        Some(TileEncoding {
            codec,
            mips: self.tile_mips.map_or(0, MipsParam::levels_below_zero),
        })
    }
}

/// `params.bake.tiles`: how the tile resolution was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TilesParam {
    Fixed {
        tile_res: u16,
    },
    TexelSize {
        texel_size: f64,
    },
    /// The default: from the scan's point count over the mesh.
    Auto {
        texel_size: AutoTag,
        points: u64,
        resolved: Option<f64>,
    },
}

/// The string `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AutoTag {
    #[serde(rename = "auto")]
    Auto,
}

/// `value`'s serialized form as a JSON object without its `timings`.
pub fn stage_report(value: &impl Serialize) -> Result<StageReport> {
    match serde_json::to_value(value) {
        Ok(Value::Object(mut m)) => {
            m.remove("timings");
            Ok(m)
        }
        Ok(other) => Err(Error::Invalid(format!(
            "a stage report serialized as {other}, not as an object"
        ))),
        Err(e) => Err(Error::Invalid(format!("a stage report is not JSON: {e}"))),
    }
}

impl BuildParams {
    /// Reads `META.params` (an absent or `null` one is empty).
    pub fn from_value(v: &Value) -> std::result::Result<Self, String> {
        if v.is_null() {
            return Ok(BuildParams::default());
        }
        let p: BuildParams = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
        if p.version > PARAMS_VERSION {
            return Err(format!(
                "params.version {} is newer than this build reads (at most {PARAMS_VERSION})",
                p.version
            ));
        }
        Ok(p)
    }

    /// The JSON stored in `META.params`.
    pub fn to_value(&self) -> Result<Value> {
        serde_json::to_value(self)
            .map_err(|e| Error::Invalid(format!("the build parameters are not JSON: {e}")))
    }
}

impl Metadata {
    /// The typed build parameters; `what` names the asset in errors.
    pub fn build_params(&self, what: &str) -> Result<BuildParams> {
        BuildParams::from_value(&self.params).map_err(|e| {
            Error::Invalid(format!(
                "{what}: its metadata's params do not read as ivga build parameters: {e}"
            ))
        })
    }

    /// Stores `p` as the build parameters, marked with [`PARAMS_VERSION`].
    pub fn set_build_params(&mut self, p: &BuildParams) -> Result<()> {
        let mut p = p.clone();
        p.version = PARAMS_VERSION;
        self.params = p.to_value()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `params` as `ivga build` wrote it before these types (ivga 0.1.0 at
    /// bc768f5, on statue-1k-binary-le.ply with `--cell 0.05`), trimmed of
    /// report keys that no type names.
    const V0: &str = r#"{"bake":{"accuracy":null,"locator_cell":0.05,"max_distance":0.05,"max_distance_cells":1.0,"memory_budget":2147483648,"page_texels":262144,"report":{"pages":1,"tiles":10},"stitch":true,"tiles":{"points":1000,"resolved":0.012,"texel_size":"auto"}},"light":{"samples":4},"simplify":{"chunk_bytes":4194304,"max_cells":20000000,"pseudo_inverse_eps":{"mesh":0.001,"points":0.05},"report":{"cell":0.05,"clustering":{"cells":12,"points":1000},"input":"points","quality":{"points":1000}},"resolution":{"cell":0.05},"sample_points":1048576,"triangulation":{"cone_deg":60.0,"max_edge_cells":3.0,"radius_cells":2,"weld_cells":0.10000000149011612}}}"#;

    #[test]
    fn version_0_params_read_and_write_back_byte_for_byte() {
        let v: Value = serde_json::from_str(V0).unwrap();
        let p = BuildParams::from_value(&v).unwrap();
        assert_eq!(p.version, 0);
        let s = p.simplify.as_ref().unwrap();
        assert_eq!(s.report.cell, 0.05);
        assert_eq!(s.report.clustering.points, 1000);
        assert_eq!(s.quality_sample, None);
        assert_eq!(s.triangulation.weld_cells, 0.1f32);
        assert!(matches!(
            p.bake.as_ref().unwrap().tiles,
            TilesParam::Auto { points: 1000, .. }
        ));
        assert!(p.other.contains_key("light"));
        assert_eq!(serde_json::to_string(&p.to_value().unwrap()).unwrap(), V0);
    }

    #[test]
    fn version_1_adds_its_keys_and_round_trips() {
        let v: Value = serde_json::from_str(V0).unwrap();
        let mut m = Metadata {
            tool_version: "ivga test".into(),
            units: "m".into(),
            origin: [0.0; 3],
            bounds: super::super::Bounds {
                min: [0.0; 3],
                max: [1.0; 3],
            },
            sources: vec![],
            params: Value::Null,
        };
        let mut p = BuildParams::from_value(&v).unwrap();
        if let Some(s) = p.simplify.as_mut() {
            s.quality_sample = Some(QualitySampleParam::All(AllTag::All));
        }
        m.set_build_params(&p).unwrap();
        assert_eq!(m.params["version"], PARAMS_VERSION);
        assert_eq!(m.params["simplify"]["quality_sample"], "all");
        let back = m.build_params("test").unwrap();
        assert_eq!(back.simplify, p.simplify);
        let n = QualitySampleParam::Points(1 << 20);
        let j = serde_json::to_value(n).unwrap();
        assert_eq!(j, 1048576);
        assert_eq!(serde_json::from_value::<QualitySampleParam>(j).unwrap(), n);
    }

    /// Version 2's tile codec and mips: absent in older assets (OCT16, no
    /// mips), a count or `"all"` otherwise.
    #[test]
    fn version_2_records_the_tile_codec_and_mips() {
        let v: Value = serde_json::from_str(V0).unwrap();
        let mut p = BuildParams::from_value(&v).unwrap();
        let b = p.bake.as_mut().unwrap();
        assert_eq!((b.tile_codec.as_ref(), b.tile_mips), (None, None));
        assert_eq!(b.tile_encoding(), Some(TileEncoding::PLAIN));
        b.tile_codec = Some("local-oct8".into());
        b.tile_mips = Some(MipsParam::from_levels_below_zero(u8::MAX));
        let j = p.to_value().unwrap();
        assert_eq!(j["bake"]["tile_mips"], "all");
        let back = BuildParams::from_value(&j).unwrap().bake.unwrap();
        assert_eq!(
            back.tile_encoding(),
            Some(TileEncoding {
                codec: TexelCodec::LocalOct8,
                mips: u8::MAX
            })
        );
        let mut unknown = back.clone();
        unknown.tile_codec = Some("astc".into());
        assert_eq!(unknown.tile_encoding(), None);
        assert_eq!(
            serde_json::to_value(MipsParam::Count(3)).unwrap(),
            serde_json::json!(3)
        );
    }

    #[test]
    fn a_newer_version_is_refused_with_both_numbers() {
        let e = BuildParams::from_value(&serde_json::json!({ "version": 99 })).unwrap_err();
        assert!(
            e.contains("99") && e.contains(&PARAMS_VERSION.to_string()),
            "{e}"
        );
    }

    #[test]
    fn null_params_are_empty() {
        assert_eq!(
            BuildParams::from_value(&Value::Null).unwrap(),
            BuildParams::default()
        );
    }
}
