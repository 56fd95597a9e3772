//! `ivga extract --mesh`: by default the mesh in the scan's own coordinates
//! (PLY `double` where f32 would round map coordinates by more than 1/100
//! of a cell, `float` otherwise), so that another tool shows it on top of
//! the scan; `--relative`: the origin-relative form of earlier builds, byte
//! for byte. Scans: the real map-coordinate one of `../shared/data`, the
//! statue fixture as it is and translated to map coordinates.

mod common;

use std::path::{Path, PathBuf};

use common::{ivga, ok_text, shared};

/// A binary little-endian PLY as `extract` writes it: the header, the
/// vertex properties, each vertex's values (as f64) and record bytes, and
/// the bytes after the vertices (the faces).
struct Ply {
    header: String,
    properties: Vec<(String, String)>,
    values: Vec<Vec<f64>>,
    records: Vec<Vec<u8>>,
    faces: Vec<u8>,
}

impl Ply {
    fn read(path: &Path) -> Ply {
        let b = std::fs::read(path).unwrap();
        let end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let header = String::from_utf8(b[..end].to_vec()).unwrap();
        let mut vertices = 0usize;
        let mut in_vertex = false;
        let mut properties = Vec::new();
        for line in header.lines() {
            let w: Vec<&str> = line.split_whitespace().collect();
            match w.as_slice() {
                ["element", "vertex", n] => {
                    vertices = n.parse().unwrap();
                    in_vertex = true;
                }
                ["element", ..] => in_vertex = false,
                ["property", t, name] if in_vertex => {
                    properties.push((t.to_string(), name.to_string()))
                }
                _ => {}
            }
        }
        let mut at = end;
        let (mut values, mut records) = (Vec::new(), Vec::new());
        for _ in 0..vertices {
            let start = at;
            let mut v = Vec::new();
            for (t, _) in &properties {
                let (x, n) = match t.as_str() {
                    "float" => (
                        f64::from(f32::from_le_bytes(b[at..at + 4].try_into().unwrap())),
                        4,
                    ),
                    "double" => (f64::from_le_bytes(b[at..at + 8].try_into().unwrap()), 8),
                    "uchar" => (f64::from(b[at]), 1),
                    other => panic!("unexpected vertex property type {other}"),
                };
                v.push(x);
                at += n;
            }
            values.push(v);
            records.push(b[start..at].to_vec());
        }
        Ply {
            header,
            properties,
            values,
            records,
            faces: b[at..].to_vec(),
        }
    }

    fn position_type(&self) -> &str {
        let t = &self.properties[0].0;
        for (i, name) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(
                (&self.properties[i].0, self.properties[i].1.as_str()),
                (t, *name)
            );
        }
        t
    }

    /// The record bytes after the positions: normals and colours.
    fn rest(&self, i: usize) -> &[u8] {
        let skip = if self.position_type() == "double" {
            24
        } else {
            12
        };
        &self.records[i][skip..]
    }
}

/// The first three columns of an XYZ scan, as written.
fn xyz_points(path: &Path) -> Vec<[f64; 3]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .take(3)
                .map(|x| x.parse().unwrap())
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// Simplifies `scan` at `cell` into `dir/a.ivga`.
fn simplify(dir: &Path, scan: &Path, cell: &str) -> PathBuf {
    let a = dir.join("a.ivga");
    ok_text(&ivga(&[
        "simplify",
        scan.to_str().unwrap(),
        "--cell",
        cell,
        "-q",
        "-o",
        a.to_str().unwrap(),
    ]));
    a
}

fn extract(asset: &Path, ply: &Path, extra: &[&str]) -> Ply {
    let mut args = vec![
        "extract",
        asset.to_str().unwrap(),
        "--mesh",
        ply.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    ok_text(&ivga(&args));
    Ply::read(ply)
}

/// The origin, cell and weld radius (in cells) the asset records.
fn recorded(asset: &Path) -> ([f64; 3], f64, f64) {
    let meta = ivga::format::open_file(asset).unwrap().metadata().unwrap();
    let s = meta.build_params("asset").unwrap().simplify.unwrap();
    (
        meta.origin,
        s.report.cell,
        f64::from(s.triangulation.weld_cells),
    )
}

/// Every vertex of `abs` lies near the scan in absolute coordinates: the
/// clustering's representative is clamped to its cell, which holds at
/// least one point, so it is within the cell's diagonal (sqrt(3) cells) of
/// one; welding replaces it by a mean of representatives within
/// `weld_cells` of it, which moves it by less than that.
fn assert_on_the_scan(abs: &Ply, points: &[[f64; 3]], cell: f64, weld_cells: f64) {
    let reach = (3f64.sqrt() + weld_cells) * cell;
    assert!(!abs.values.is_empty());
    for v in &abs.values {
        let d = points
            .iter()
            .map(|p| ((p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2) + (p[2] - v[2]).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!(
            d <= reach,
            "vertex {v:?} is {d} from the scan (reach {reach})"
        );
    }
}

/// The absolute form holds exactly `origin + relative` (in f64, then as
/// stored), and the same normals, colours and faces as the relative form.
fn assert_same_mesh(abs: &Ply, rel: &Ply, origin: [f64; 3]) {
    assert_eq!(rel.position_type(), "float");
    assert_eq!(abs.values.len(), rel.values.len());
    let double = abs.position_type() == "double";
    for (i, (a, r)) in abs.values.iter().zip(&rel.values).enumerate() {
        for k in 0..3 {
            let e = origin[k] + r[k];
            let e = if double { e } else { f64::from(e as f32) };
            assert_eq!(a[k], e, "vertex {i} axis {k}");
        }
        assert_eq!(abs.rest(i), rel.rest(i), "vertex {i}");
    }
    assert_eq!(abs.faces, rel.faces);
}

#[test]
fn real_map_coordinate_scan_extracts_in_double_on_top_of_it() {
    let dir = tempfile::tempdir().unwrap();
    let scan = shared("scans/points_cloudcompare.xyz");
    let points = xyz_points(&scan);
    // UTM-like: eastings near 6.7e5 m, northings near 5.6e6 m, where f32
    // values lie 1/16 and 1/2 m apart.
    assert!(
        points.iter().all(|p| p[0] > 1e5 && p[1] > 1e6),
        "{points:?}"
    );
    let a = simplify(dir.path(), &scan, "0.5");
    let (origin, cell, weld) = recorded(&a);
    let abs = extract(&a, &dir.path().join("abs.ply"), &[]);
    assert_eq!(abs.position_type(), "double", "{}", abs.header);
    assert!(
        abs.header.contains("scan's coordinates") && abs.header.contains("cell 0.5"),
        "{}",
        abs.header
    );
    assert_on_the_scan(&abs, &points, cell, weld);
    let rel = extract(&a, &dir.path().join("rel.ply"), &["--relative"]);
    assert_same_mesh(&abs, &rel, origin);
}

#[test]
fn statue_moved_to_map_coordinates_extracts_in_double_on_top_of_it() {
    let dir = tempfile::tempdir().unwrap();
    let shift = [500_000.0, 4_000_000.0, 100.0];
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k.xyz"
    ))
    .unwrap();
    let mut moved = String::new();
    for l in src.lines().filter(|l| !l.trim().is_empty()) {
        let w: Vec<&str> = l.split_whitespace().collect();
        for (k, s) in shift.iter().enumerate() {
            let x: f64 = w[k].parse().unwrap();
            moved += &format!("{} ", x + s);
        }
        moved += &w[3..].join(" ");
        moved += "\n";
    }
    let scan = dir.path().join("moved.xyz");
    std::fs::write(&scan, moved).unwrap();
    let points = xyz_points(&scan);
    let a = simplify(dir.path(), &scan, "0.05");
    let (origin, cell, weld) = recorded(&a);
    let abs = extract(&a, &dir.path().join("abs.ply"), &[]);
    assert_eq!(abs.position_type(), "double", "{}", abs.header);
    assert_on_the_scan(&abs, &points, cell, weld);
    let rel = extract(&a, &dir.path().join("rel.ply"), &["--relative"]);
    assert_same_mesh(&abs, &rel, origin);
}

#[test]
fn small_coordinates_extract_as_float_in_the_scan_frame() {
    let dir = tempfile::tempdir().unwrap();
    let scan = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k.xyz"
    ));
    let points = xyz_points(&scan);
    let a = simplify(dir.path(), &scan, "0.05");
    let (origin, cell, weld) = recorded(&a);
    let abs = extract(&a, &dir.path().join("abs.ply"), &[]);
    // The statue spans about a metre around 0: f32 rounds it by less
    // than 1e-7 m, far within 1/100 of a 0.05 cell.
    assert_eq!(abs.position_type(), "float", "{}", abs.header);
    assert_on_the_scan(&abs, &points, cell, weld);
    let rel = extract(&a, &dir.path().join("rel.ply"), &["--relative"]);
    assert_same_mesh(&abs, &rel, origin);
    // f32 rounds a value by at most 2^-24 of it.
    for (a, r) in abs.values.iter().zip(&rel.values) {
        for k in 0..3 {
            let e = origin[k] + r[k];
            assert!((a[k] - e).abs() <= 1e-6 * e.abs(), "{a:?} vs {e}");
        }
    }
}

/// `--relative` writes what `extract --mesh` wrote before the default
/// became the scan's coordinates: rebuilt here from the asset's mesh in
/// that form, on the golden asset (with colours) and a simplified statue.
#[test]
fn relative_is_the_old_form_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let statue = simplify(
        dir.path(),
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/statue-1k.xyz"
        )),
        "0.05",
    );
    let golden = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/golden/v1.1.ivga"
    ));
    for asset in [golden, statue] {
        let r = ivga::format::open_file(&asset).unwrap();
        let (m, o) = (r.mesh().unwrap(), r.metadata().unwrap().origin);
        let mut old = format!(
            "ply\nformat binary_little_endian 1.0\n\
             comment ivga origin {} {} {} (positions are relative to it)\n\
             element vertex {}\n",
            o[0],
            o[1],
            o[2],
            m.positions.len()
        );
        for p in ["x", "y", "z", "nx", "ny", "nz"] {
            old += &format!("property float {p}\n");
        }
        if m.colours.is_some() {
            for p in ["red", "green", "blue", "alpha"] {
                old += &format!("property uchar {p}\n");
            }
        }
        old += &format!(
            "element face {}\nproperty list uchar uint vertex_indices\n\
             property uint tile_page\nproperty uint tile_slot\nend_header\n",
            m.triangles.len()
        );
        let mut old = old.into_bytes();
        for (i, (p, n)) in m.positions.iter().zip(&m.normals).enumerate() {
            for x in p.iter().chain(n) {
                old.extend(x.to_le_bytes());
            }
            if let Some(c) = &m.colours {
                old.extend(c[i]);
            }
        }
        for (t, a) in m.triangles.iter().zip(&m.tiles) {
            old.push(3);
            for i in t.iter().chain([&a.page, &a.slot]) {
                old.extend(i.to_le_bytes());
            }
        }
        let out = dir.path().join("rel.ply");
        ok_text(&ivga(&[
            "extract",
            asset.to_str().unwrap(),
            "--mesh",
            out.to_str().unwrap(),
            "--relative",
            "--force",
            "-q",
        ]));
        assert_eq!(std::fs::read(&out).unwrap(), old, "{}", asset.display());
    }
}

/// `--relative` is about the mesh: without `--mesh` it is a usage error.
#[test]
fn relative_without_mesh_is_a_usage_error() {
    let out = ivga(&["extract", "a.ivga", "--relative"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--mesh"));
}
