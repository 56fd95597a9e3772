//! Checking a scene file: the tables as written (serde, every unknown
//! key refused), then every value against its range, every file against
//! the disk and every name against the others, each failure an error that
//! names the file, the line and the key. The checked types are the
//! parent's ([`super::Scene`] and its parts).

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::*;
use crate::error::{Error, Result};

// The file's tables as written, before checking.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene {
    pub(super) units: Option<String>,
    #[serde(default, rename = "object")]
    pub(super) objects: Vec<Spanned<RawObject>>,
    #[serde(default, rename = "light")]
    pub(super) lights: Vec<Spanned<RawLight>>,
    #[serde(default, rename = "camera")]
    pub(super) cameras: Vec<Spanned<RawCamera>>,
    pub(super) render: Option<Spanned<RawRender>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawObject {
    name: String,
    asset: Option<PathBuf>,
    mesh: Option<PathBuf>,
    scan: Option<OneOrMany>,
    cell: Option<f64>,
    triangles: Option<u64>,
    reference_cell: Option<f64>,
    reference_triangles: Option<u64>,
    columns: Option<String>,
    translate: Option<[f64; 3]>,
    rotate: Option<[f64; 3]>,
    scale: Option<f64>,
    albedo: Option<[f64; 3]>,
    emission: Option<[f64; 3]>,
    two_sided: Option<bool>,
    grid: Option<RawGrid>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(PathBuf),
    Many(Vec<PathBuf>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    kind: Option<String>,
    resolution: Option<[i64; 3]>,
    cell: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLight {
    #[serde(rename = "type")]
    kind: String,
    position: Option<[f64; 3]>,
    direction: Option<[f64; 3]>,
    intensity: Option<[f64; 3]>,
    irradiance: Option<[f64; 3]>,
    radiance: Option<[f64; 3]>,
    inner: Option<f64>,
    outer: Option<f64>,
    centre: Option<[f64; 3]>,
    edge1: Option<[f64; 3]>,
    edge2: Option<[f64; 3]>,
    normal: Option<[f64; 3]>,
    radius: Option<f64>,
    file: Option<PathBuf>,
    scale: Option<[f64; 3]>,
    up: Option<[f64; 3]>,
    rotate: Option<f64>,
    // Emissive meshes: `type = "mesh"`, a PLY with faces.
    mesh: Option<PathBuf>,
    name: Option<String>,
    translate: Option<[f64; 3]>,
    two_sided: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCamera {
    name: String,
    position: [f64; 3],
    target: [f64; 3],
    up: Option<[f64; 3]>,
    fov: Option<f64>,
    width: Option<i64>,
    height: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRender {
    samples: Option<i64>,
    max_bounces: Option<i64>,
    rr_bounces: Option<i64>,
    seed: Option<i64>,
    sampler: Option<String>,
}

pub(super) enum Checked {
    Light(LightSpec),
    Emitter(ObjectSpec),
}

pub(super) struct Checker<'a> {
    pub(super) path: &'a Path,
    pub(super) text: &'a str,
    pub(super) dir: &'a Path,
}

impl Checker<'_> {
    /// An error at `key` of the table spanning `span` (the key's own line
    /// where it is written there, else the table's first line).
    pub(super) fn err(&self, span: Range<usize>, key: &str, what: String) -> Error {
        Error::Scene {
            path: self.path.to_path_buf(),
            line: key_line(self.text, span, key),
            key: key.to_string(),
            what,
        }
    }

    fn file(&self, span: &Range<usize>, key: &str, p: &Path) -> Result<PathBuf> {
        let full = if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        };
        match std::fs::metadata(&full) {
            Ok(m) if m.is_file() => Ok(full),
            Ok(_) => Err(self.err(
                span.clone(),
                key,
                format!("{} is not a regular file", full.display()),
            )),
            Err(e) => Err(self.err(span.clone(), key, format!("{}: {e}", full.display()))),
        }
    }

    fn finite3(&self, span: &Range<usize>, key: &str, v: [f64; 3]) -> Result<[f64; 3]> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(self.err(
                span.clone(),
                key,
                format!("expected finite numbers, found {v:?}"),
            ))
        }
    }

    fn direction(&self, span: &Range<usize>, key: &str, v: [f64; 3]) -> Result<[f64; 3]> {
        let v = self.finite3(span, key, v)?;
        let n = glam::DVec3::from(v);
        if n.length() > 0.0 {
            Ok(n.normalize().into())
        } else {
            Err(self.err(
                span.clone(),
                key,
                "expected a non-zero direction, found [0, 0, 0]".into(),
            ))
        }
    }

    /// A non-negative colour quantity (radiance, intensity, irradiance).
    fn power(&self, span: &Range<usize>, key: &str, v: [f64; 3]) -> Result<[f32; 3]> {
        if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
            Ok(v.map(|x| x as f32))
        } else {
            Err(self.err(
                span.clone(),
                key,
                format!("expected three finite values >= 0, found {v:?}"),
            ))
        }
    }

    fn required<T: Copy>(
        &self,
        span: &Range<usize>,
        kind: &str,
        key: &str,
        v: Option<T>,
    ) -> Result<T> {
        v.ok_or_else(|| {
            self.err(
                span.clone(),
                "type",
                format!("a {kind} light needs `{key}`"),
            )
        })
    }

    fn transform(
        &self,
        span: &Range<usize>,
        translate: Option<[f64; 3]>,
        rotate: Option<[f64; 3]>,
        scale: Option<f64>,
    ) -> Result<Transform> {
        let scale = scale.unwrap_or(1.0);
        if !(scale.is_finite() && scale > 0.0) {
            return Err(self.err(
                span.clone(),
                "scale",
                format!("expected a finite number > 0, found {scale}"),
            ));
        }
        Ok(Transform {
            translate: self.finite3(span, "translate", translate.unwrap_or([0.0; 3]))?,
            rotate_deg: self.finite3(span, "rotate", rotate.unwrap_or([0.0; 3]))?,
            scale,
        })
    }

    pub(super) fn object(&self, span: Range<usize>, o: &RawObject) -> Result<ObjectSpec> {
        if o.name.trim().is_empty() {
            return Err(self.err(span, "name", "expected a non-empty name".into()));
        }
        let given = [o.asset.is_some(), o.mesh.is_some(), o.scan.is_some()];
        if given.iter().filter(|g| **g).count() != 1 {
            return Err(self.err(
                span,
                "name",
                format!(
                    "object {:?}: expected exactly one of `asset`, `mesh` or `scan`",
                    o.name
                ),
            ));
        }
        let scan_keys = [
            ("cell", o.cell.is_some()),
            ("triangles", o.triangles.is_some()),
            ("reference_cell", o.reference_cell.is_some()),
            ("reference_triangles", o.reference_triangles.is_some()),
            ("columns", o.columns.is_some()),
        ];
        if let (None, Some((key, _))) = (&o.scan, scan_keys.iter().find(|k| k.1)) {
            return Err(self.err(span, key, format!("`{key}` applies to `scan` objects only")));
        }
        let source = if let Some(a) = &o.asset {
            Source::Asset(self.file(&span, "asset", a)?)
        } else if let Some(m) = &o.mesh {
            Source::Mesh(self.file(&span, "mesh", m)?)
        } else {
            let list = match o.scan.as_ref() {
                Some(OneOrMany::One(p)) => vec![p.clone()],
                Some(OneOrMany::Many(v)) => v.clone(),
                None => Vec::new(),
            };
            if list.is_empty() {
                return Err(self.err(span, "scan", "expected at least one scan file".into()));
            }
            let paths = list
                .iter()
                .map(|p| self.file(&span, "scan", p))
                .collect::<Result<Vec<_>>>()?;
            let Some(resolution) =
                self.resolution(&span, ("cell", o.cell), ("triangles", o.triangles))?
            else {
                return Err(self.err(
                    span,
                    "scan",
                    "a scan object needs `cell` (a size in scene units) or `triangles` (a count)"
                        .into(),
                ));
            };
            let reference = self.resolution(
                &span,
                ("reference_cell", o.reference_cell),
                ("reference_triangles", o.reference_triangles),
            )?;
            Source::Scan {
                paths,
                resolution,
                reference,
                columns: o.columns.clone(),
            }
        };
        let albedo = o.albedo.unwrap_or([0.8; 3]);
        if !albedo.iter().all(|a| (0.0..=1.0).contains(a)) {
            return Err(self.err(
                span,
                "albedo",
                format!("expected three values in [0, 1], found {albedo:?}"),
            ));
        }
        let emission = self.power(&span, "emission", o.emission.unwrap_or([0.0; 3]))?;
        let grid = self.grid(&span, o.grid.as_ref())?;
        Ok(ObjectSpec {
            name: o.name.clone(),
            source,
            transform: self.transform(&span, o.translate, o.rotate, o.scale)?,
            albedo: albedo.map(|a| a as f32),
            emission,
            two_sided: o.two_sided.unwrap_or(true),
            grid,
            line: line_of(self.text, span.start),
        })
    }

    /// A cell size or a triangle count, at most one of them given.
    fn resolution(
        &self,
        span: &Range<usize>,
        (cell_key, cell): (&str, Option<f64>),
        (count_key, count): (&str, Option<u64>),
    ) -> Result<Option<Resolution>> {
        match (cell, count) {
            (Some(_), Some(_)) => Err(self.err(
                span.clone(),
                count_key,
                format!("give `{cell_key}` or `{count_key}`, not both"),
            )),
            (Some(h), None) if h.is_finite() && h > 0.0 => Ok(Some(Resolution::Cell(h))),
            (Some(h), None) => Err(self.err(
                span.clone(),
                cell_key,
                format!("expected a finite size > 0, found {h}"),
            )),
            (None, Some(n)) if n >= 4 => Ok(Some(Resolution::Triangles(n))),
            (None, Some(n)) => Err(self.err(
                span.clone(),
                count_key,
                format!("expected 4 triangles or more, found {n}"),
            )),
            (None, None) => Ok(None),
        }
    }

    fn grid(&self, span: &Range<usize>, g: Option<&RawGrid>) -> Result<GridSpec> {
        let Some(g) = g else {
            return Ok(GridSpec {
                kind: GridKind::Auto,
                resolution: None,
                cell: None,
            });
        };
        let kind = match g.kind.as_deref() {
            None | Some("auto") => GridKind::Auto,
            Some("3d") => GridKind::Grid3,
            Some("2d") => GridKind::Grid2,
            Some("none") => GridKind::None,
            Some(k) => {
                return Err(self.err(
                    span.clone(),
                    "kind",
                    format!("expected auto, 3d, 2d or none, found {k:?}"),
                ))
            }
        };
        let resolution = match g.resolution {
            Some(r) if r.iter().all(|&n| (1..=4096).contains(&n)) => Some(r.map(|n| n as u32)),
            Some(r) => {
                return Err(self.err(
                    span.clone(),
                    "resolution",
                    format!("expected three vertex counts from 1 to 4096, found {r:?}"),
                ))
            }
            None => None,
        };
        if let Some(h) = g.cell {
            if !(h.is_finite() && h > 0.0) {
                return Err(self.err(
                    span.clone(),
                    "cell",
                    format!("expected a finite size > 0, found {h}"),
                ));
            }
        }
        if resolution.is_some() && g.cell.is_some() {
            return Err(self.err(
                span.clone(),
                "cell",
                "give `resolution` or `cell`, not both".into(),
            ));
        }
        Ok(GridSpec {
            kind,
            resolution,
            cell: g.cell,
        })
    }

    /// Keys that a light of type `kind` takes; any other key given is an
    /// error naming it.
    fn only(&self, span: &Range<usize>, l: &RawLight, kind: &str, allowed: &[&str]) -> Result<()> {
        let given: [(&str, bool); 21] = [
            ("position", l.position.is_some()),
            ("direction", l.direction.is_some()),
            ("intensity", l.intensity.is_some()),
            ("irradiance", l.irradiance.is_some()),
            ("radiance", l.radiance.is_some()),
            ("inner", l.inner.is_some()),
            ("outer", l.outer.is_some()),
            ("centre", l.centre.is_some()),
            ("edge1", l.edge1.is_some()),
            ("edge2", l.edge2.is_some()),
            ("normal", l.normal.is_some()),
            ("radius", l.radius.is_some()),
            ("file", l.file.is_some()),
            ("scale", l.scale.is_some()),
            ("up", l.up.is_some()),
            ("rotate", l.rotate.is_some()),
            ("mesh", l.mesh.is_some()),
            ("name", l.name.is_some()),
            ("translate", l.translate.is_some()),
            ("two_sided", l.two_sided.is_some()),
            ("type", true),
        ];
        for (key, present) in given {
            if present && key != "type" && !allowed.contains(&key) {
                return Err(self.err(
                    span.clone(),
                    key,
                    format!(
                        "a {kind} light takes no `{key}` (its keys: type, {})",
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn light(&self, span: Range<usize>, l: &RawLight) -> Result<Checked> {
        let s = &span;
        let k = l.kind.as_str();
        let spec = match k {
            "point" => {
                self.only(s, l, k, &["position", "intensity"])?;
                LightSpec::Point {
                    position: self.finite3(s, "position", self.required(s, k, "position", l.position)?)?,
                    intensity: self.power(s, "intensity", self.required(s, k, "intensity", l.intensity)?)?,
                }
            }
            "spot" => {
                self.only(s, l, k, &["position", "direction", "intensity", "inner", "outer"])?;
                let outer = self.required(s, k, "outer", l.outer)?;
                let inner = l.inner.unwrap_or(outer);
                if !(outer.is_finite() && outer > 0.0 && outer <= 180.0) {
                    return Err(self.err(span, "outer", format!("expected a half-angle in (0, 180] degrees, found {outer}")));
                }
                if !(inner.is_finite() && (0.0..=outer).contains(&inner)) {
                    return Err(self.err(span, "inner", format!("expected a half-angle in [0, outer = {outer}] degrees, found {inner}")));
                }
                LightSpec::Spot {
                    position: self.finite3(s, "position", self.required(s, k, "position", l.position)?)?,
                    direction: self.direction(s, "direction", self.required(s, k, "direction", l.direction)?)?,
                    intensity: self.power(s, "intensity", self.required(s, k, "intensity", l.intensity)?)?,
                    inner_deg: inner,
                    outer_deg: outer,
                }
            }
            "directional" => {
                self.only(s, l, k, &["direction", "irradiance"])?;
                LightSpec::Directional {
                    direction: self.direction(s, "direction", self.required(s, k, "direction", l.direction)?)?,
                    irradiance: self.power(s, "irradiance", self.required(s, k, "irradiance", l.irradiance)?)?,
                }
            }
            "rect" => {
                self.only(s, l, k, &["centre", "edge1", "edge2", "radiance"])?;
                let e1 = self.finite3(s, "edge1", self.required(s, k, "edge1", l.edge1)?)?;
                let e2 = self.finite3(s, "edge2", self.required(s, k, "edge2", l.edge2)?)?;
                let area = glam::DVec3::from(e1).cross(glam::DVec3::from(e2)).length();
                let scale = glam::DVec3::from(e1).length() * glam::DVec3::from(e2).length();
                if !(area > 1e-9 * scale && area > 0.0) {
                    return Err(self.err(span, "edge2", format!("edges {e1:?} and {e2:?} span no area")));
                }
                LightSpec::Rect {
                    centre: self.finite3(s, "centre", self.required(s, k, "centre", l.centre)?)?,
                    edge1: e1,
                    edge2: e2,
                    radiance: self.power(s, "radiance", self.required(s, k, "radiance", l.radiance)?)?,
                }
            }
            "disk" => {
                self.only(s, l, k, &["centre", "normal", "radius", "radiance"])?;
                let radius = self.required(s, k, "radius", l.radius)?;
                if !(radius.is_finite() && radius > 0.0) {
                    return Err(self.err(span, "radius", format!("expected a finite radius > 0, found {radius}")));
                }
                LightSpec::Disk {
                    centre: self.finite3(s, "centre", self.required(s, k, "centre", l.centre)?)?,
                    normal: self.direction(s, "normal", self.required(s, k, "normal", l.normal)?)?,
                    radius,
                    radiance: self.power(s, "radiance", self.required(s, k, "radiance", l.radiance)?)?,
                }
            }
            "sky" => {
                self.only(s, l, k, &["radiance"])?;
                LightSpec::Sky {
                    radiance: self.power(s, "radiance", self.required(s, k, "radiance", l.radiance)?)?,
                }
            }
            "environment" => {
                self.only(s, l, k, &["file", "scale", "up", "rotate"])?;
                let file = l.file.as_ref().ok_or_else(|| self.err(span.clone(), "type", "an environment light needs `file`".into()))?;
                let rotate = l.rotate.unwrap_or(0.0);
                if !rotate.is_finite() {
                    return Err(self.err(span, "rotate", format!("expected a finite angle, found {rotate}")));
                }
                LightSpec::Environment {
                    path: self.file(s, "file", file)?,
                    scale: self.power(s, "scale", l.scale.unwrap_or([1.0; 3]))?,
                    up: self.direction(s, "up", l.up.unwrap_or([0.0, 0.0, 1.0]))?,
                    rotate_deg: rotate,
                }
            }
            "mesh" => {
                self.only(s, l, k, &["mesh", "name", "radiance", "translate", "two_sided"])?;
                let mesh = l.mesh.as_ref().ok_or_else(|| self.err(span.clone(), "type", "a mesh light needs `mesh`".into()))?;
                let name = l.name.clone().ok_or_else(|| self.err(span.clone(), "type", "a mesh light needs `name`".into()))?;
                return Ok(Checked::Emitter(ObjectSpec {
                    name,
                    source: Source::Mesh(self.file(s, "mesh", mesh)?),
                    transform: self.transform(s, l.translate, None, None)?,
                    albedo: [0.0; 3],
                    emission: self.power(s, "radiance", self.required(s, k, "radiance", l.radiance)?)?,
                    two_sided: l.two_sided.unwrap_or(false),
                    grid: GridSpec {
                        kind: GridKind::None,
                        resolution: None,
                        cell: None,
                    },
                    line: line_of(self.text, span.start),
                }));
            }
            other => {
                return Err(self.err(
                    span,
                    "type",
                    format!(
                        "expected point, spot, directional, rect, disk, mesh, sky or environment, found {other:?}"
                    ),
                ))
            }
        };
        Ok(Checked::Light(spec))
    }

    pub(super) fn camera(&self, span: Range<usize>, c: &RawCamera) -> Result<CameraSpec> {
        let s = &span;
        let position = self.finite3(s, "position", c.position)?;
        let target = self.finite3(s, "target", c.target)?;
        let up = self.direction(s, "up", c.up.unwrap_or([0.0, 0.0, 1.0]))?;
        let view = glam::DVec3::from(target) - glam::DVec3::from(position);
        if view.length() == 0.0 {
            return Err(self.err(
                span,
                "target",
                "the camera's position and target coincide".into(),
            ));
        }
        if view.normalize().cross(glam::DVec3::from(up)).length() < 1e-6 {
            return Err(self.err(
                span,
                "up",
                format!("up {up:?} is parallel to the viewing direction"),
            ));
        }
        let fov = c.fov.unwrap_or(40.0);
        if !(fov.is_finite() && fov > 0.0 && fov < 180.0) {
            return Err(self.err(
                span,
                "fov",
                format!("expected a vertical field of view in (0, 180) degrees, found {fov}"),
            ));
        }
        let edge = |key: &str, v: Option<i64>| -> Result<u32> {
            let v = v.unwrap_or(512);
            if (1..=i64::from(MAX_IMAGE_EDGE)).contains(&v) {
                Ok(v as u32)
            } else {
                Err(self.err(
                    span.clone(),
                    key,
                    format!("expected 1 to {MAX_IMAGE_EDGE} pixels, found {v}"),
                ))
            }
        };
        Ok(CameraSpec {
            name: c.name.clone(),
            position,
            target,
            up,
            fov_deg: fov,
            width: edge("width", c.width)?,
            height: edge("height", c.height)?,
        })
    }

    pub(super) fn render(&self, span: Range<usize>, r: &RawRender) -> Result<RenderSettings> {
        let d = RenderSettings::default();
        let count = |key: &str, v: Option<i64>, def: u32, min: i64, max: i64| -> Result<u32> {
            match v {
                None => Ok(def),
                Some(v) if (min..=max).contains(&v) => Ok(v as u32),
                Some(v) => Err(self.err(
                    span.clone(),
                    key,
                    format!("expected {min} to {max}, found {v}"),
                )),
            }
        };
        let sampler = match r.sampler.as_deref() {
            None => d.sampler,
            Some(s) => s
                .parse()
                .map_err(|e: String| self.err(span.clone(), "sampler", e))?,
        };
        Ok(RenderSettings {
            samples: count("samples", r.samples, d.samples, 1, 1 << 30)?,
            max_bounces: count("max_bounces", r.max_bounces, d.max_bounces, 0, 1024)?,
            rr_bounces: count("rr_bounces", r.rr_bounces, d.rr_bounces, 0, 1024)?,
            seed: count("seed", r.seed, d.seed, 0, i64::from(u32::MAX))?,
            sampler,
        })
    }
}

/// 1-based line of byte `at` of `text`.
pub(crate) fn line_of(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The line where `key = ...` is written in the table that starts at
/// `span` (the parser's span of an array-of-tables entry covers its
/// header only: the table's body runs to the next header), or the table's
/// first line when it is not written there.
fn key_line(text: &str, span: Range<usize>, key: &str) -> usize {
    let start = span.start.min(text.len());
    let mut offset = start;
    for (i, line) in text[start..].split_inclusive('\n').enumerate() {
        let t = line.trim_start();
        if i > 0 && t.starts_with('[') {
            break;
        }
        let body = if i == 0 {
            // The header line itself may be an inline table's `key = {`.
            t.split_once(']').map_or(t, |(_, rest)| rest).trim_start()
        } else {
            t
        };
        if let Some(rest) = body.strip_prefix(key) {
            if rest.trim_start().starts_with('=') {
                return line_of(text, offset);
            }
        }
        offset += line.len();
    }
    line_of(text, start)
}
