//! The writers' tests: every field round-trips, counts are patched,
//! nothing is left at the final path when a write fails.

use std::path::Path;

use super::*;
use crate::scan::Origin;

fn batch(n: usize, colors: bool) -> PointBatch {
    let mut b = PointBatch::default();
    for i in 0..n {
        let t = i as f64;
        // Values with long decimal expansions and large magnitudes, so
        // that any loss of precision shows.
        b.positions
            .push([0.1 + t / 3.0, -1e7 - t * 1e-3, 6.02e23 * (t + 1.0)]);
        b.normals
            .push([0.6, -0.8 * (i % 2) as f32, 0.8 * ((i + 1) % 2) as f32]);
        b.normal_source.push(if i % 3 == 0 {
            NormalSource::Estimated
        } else {
            NormalSource::Measured
        });
        if colors {
            b.colors.push([i as u8, 2 * i as u8, 255 - i as u8, 200]);
        }
    }
    b
}

fn full_layout(encoding: PlyEncoding) -> PlyLayout {
    PlyLayout {
        normals: true,
        colors: true,
        normal_source: true,
        ..PlyLayout::positions_only(encoding)
    }
}

/// The header text and the data after `end_header\n`.
fn split(bytes: &[u8]) -> (String, &[u8]) {
    let marker = b"end_header\n";
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .map(|p| p + marker.len());
    let at =
        at.unwrap_or_else(|| panic!("no end_header in {}", crate::error::show_bytes(bytes, 200)));
    (
        String::from_utf8_lossy(&bytes[..at]).into_owned(),
        &bytes[at..],
    )
}

fn count_of(header: &str, element: &str) -> u64 {
    let line = header
        .lines()
        .find(|l| l.starts_with(&format!("element {element} ")));
    let n = line
        .and_then(|l| l.rsplit(' ').next())
        .map(|c| c.parse::<u64>());
    match n {
        Some(Ok(n)) => n,
        other => panic!("no count for {element} in {header:?}: {other:?}"),
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"))
}

#[test]
fn binary_records_hold_every_field_exactly() {
    for encoding in [
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let dir = tempdir();
        let path = dir.path().join("a.ply");
        let b = batch(5, true);
        let counts = Counts {
            vertices: Some(5),
            faces: None,
        };
        let mut w = PlyWriter::create(&path, full_layout(encoding), counts, false).unwrap();
        w.write_points(&b).unwrap();
        assert_eq!(w.finish().unwrap(), (5, 0));
        let bytes = std::fs::read(&path).unwrap();
        let (header, data) = split(&bytes);
        assert_eq!(
            header,
            format!(
                "ply\nformat {} 1.0\nelement vertex 5\nproperty double x\nproperty double y\n\
                 property double z\nproperty float nx\nproperty float ny\nproperty float nz\n\
                 property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n\
                 property uchar normal_source\nend_header\n",
                encoding.keyword()
            )
        );
        let rec = 24 + 12 + 4 + 1;
        assert_eq!(data.len(), 5 * rec);
        let be = encoding == PlyEncoding::BinaryBigEndian;
        for (i, r) in data.chunks(rec).enumerate() {
            let f64_at = |o: usize| {
                let a: [u8; 8] = r[o..o + 8].try_into().unwrap();
                if be {
                    f64::from_be_bytes(a)
                } else {
                    f64::from_le_bytes(a)
                }
            };
            let f32_at = |o: usize| {
                let a: [u8; 4] = r[o..o + 4].try_into().unwrap();
                if be {
                    f32::from_be_bytes(a)
                } else {
                    f32::from_le_bytes(a)
                }
            };
            assert_eq!([f64_at(0), f64_at(8), f64_at(16)], b.positions[i]);
            assert_eq!([f32_at(24), f32_at(28), f32_at(32)], b.normals[i]);
            assert_eq!(r[36..40], b.colors[i]);
            assert_eq!(r[40], b.normal_source[i] as u8);
        }
        assert_eq!(names(dir.path()), ["a.ply"]);
    }
}

#[test]
fn ascii_numbers_round_trip() {
    let dir = tempdir();
    let path = dir.path().join("a.ply");
    let b = batch(7, false);
    let mut w = PlyWriter::create(
        &path,
        full_layout(PlyEncoding::Ascii),
        Counts::default(),
        false,
    )
    .unwrap();
    w.write_points(&b).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (header, data) = split(&bytes);
    assert_eq!(count_of(&header, "vertex"), 7);
    let text = String::from_utf8(data.to_vec()).unwrap();
    for (i, line) in text.lines().enumerate() {
        let t: Vec<&str> = line.split(' ').collect();
        assert_eq!(t.len(), 11, "{line}");
        let p: Vec<f64> = t[..3].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(p, b.positions[i]);
        let n: Vec<f32> = t[3..6].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(n, b.normals[i]);
        // No colours in the batch: the documented default.
        assert_eq!(t[6..10], ["255", "255", "255", "255"]);
        assert_eq!(t[10], (b.normal_source[i] as u8).to_string());
    }
    assert_eq!(text.lines().count(), 7);
}

/// Unknown counts: the padded fields are patched, faces written between
/// vertex batches are spooled and land after the vertices with their
/// offset, and the spool leaves no file behind.
#[test]
fn unknown_counts_are_patched_and_faces_spooled() {
    let dir = tempdir();
    let path = dir.path().join("m.ply");
    let layout = PlyLayout {
        faces: true,
        ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
    };
    let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
    w.write_points(&batch(3, false)).unwrap();
    w.write_faces(&[[0, 1, 2]], 0).unwrap();
    w.write_points(&batch(4, false)).unwrap();
    w.write_faces(&[[0, 1, 2], [1, 2, 3]], 3).unwrap();
    assert_eq!(w.finish().unwrap(), (7, 3));
    let bytes = std::fs::read(&path).unwrap();
    let (header, data) = split(&bytes);
    assert!(
        header.contains(&format!("element vertex {:020}\n", 7)),
        "{header}"
    );
    assert_eq!(count_of(&header, "vertex"), 7);
    assert_eq!(count_of(&header, "face"), 3);
    assert_eq!(data.len(), 7 * 24 + 3 * 13);
    let faces: Vec<[i32; 3]> = data[7 * 24..]
        .chunks(13)
        .map(|f| {
            assert_eq!(f[0], 3);
            let i = |o: usize| i32::from_le_bytes(f[o..o + 4].try_into().unwrap());
            [i(1), i(5), i(9)]
        })
        .collect();
    assert_eq!(faces, [[0, 1, 2], [3, 4, 5], [4, 5, 6]]);
    assert_eq!(names(dir.path()), ["m.ply"]);
}

#[test]
fn f32_positions_are_relative_to_the_recorded_origin() {
    let dir = tempdir();
    let path = dir.path().join("f.ply");
    let origin = Origin([0.5, -1e7, 6e23]);
    let layout = PlyLayout {
        position: PositionType::Float,
        origin: Some(origin),
        ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
    };
    let b = batch(3, false);
    let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
    w.write_points(&b).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (header, data) = split(&bytes);
    assert!(
        header.contains("comment ivga origin 0.5 -10000000.0 6e23\n"),
        "{header}"
    );
    assert!(header.contains("property float x\n"));
    for (i, r) in data.chunks(12).enumerate() {
        let v = |o: usize| f32::from_le_bytes(r[o..o + 4].try_into().unwrap());
        assert_eq!([v(0), v(4), v(8)], origin.to_local(b.positions[i]));
    }
}

#[test]
fn dropped_writer_leaves_nothing() {
    let dir = tempdir();
    let path = dir.path().join("gone.ply");
    let layout = PlyLayout {
        faces: true,
        ..PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian)
    };
    let mut w = PlyWriter::create(&path, layout, Counts::default(), false).unwrap();
    w.write_points(&batch(3, false)).unwrap();
    w.write_faces(&[[0, 1, 2]], 0).unwrap();
    assert_eq!(
        names(dir.path()).len(),
        2,
        "the file and its face spool exist while writing"
    );
    drop(w);
    assert!(
        names(dir.path()).is_empty(),
        "left behind: {:?}",
        names(dir.path())
    );
    let mut x = XyzWriter::create(
        &dir.path().join("gone.xyz"),
        XyzLayout {
            normals: false,
            colors: false,
            precision: XyzPrecision::RoundTrip,
        },
        false,
    )
    .unwrap();
    x.write_points(&batch(3, false)).unwrap();
    drop(x);
    assert!(names(dir.path()).is_empty());
}

#[test]
fn wrong_declared_count_fails_and_leaves_nothing() {
    let dir = tempdir();
    let path = dir.path().join("c.ply");
    let counts = Counts {
        vertices: Some(4),
        faces: None,
    };
    let layout = PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian);
    let mut w = PlyWriter::create(&path, layout.clone(), counts, false).unwrap();
    w.write_points(&batch(3, false)).unwrap();
    let e = w.finish().map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("declares 4 vertices, but 3"), "{e}");
    let mut w = PlyWriter::create(&path, layout, counts, false).unwrap();
    assert!(w.write_points(&batch(5, false)).is_err());
    drop(w);
    assert!(names(dir.path()).is_empty());
}

#[test]
fn existing_output_is_kept_without_overwrite() {
    let dir = tempdir();
    let path = dir.path().join("keep.ply");
    std::fs::write(&path, b"precious").unwrap();
    let layout = PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian);
    let e = PlyWriter::create(&path, layout.clone(), Counts::default(), false)
        .map(|_| ())
        .unwrap_err();
    assert!(
        e.to_string().contains("already exists") && e.to_string().contains("--force"),
        "{e}"
    );
    // A file that appears while writing is not clobbered either.
    let other = dir.path().join("late.ply");
    let w = PlyWriter::create(&other, layout.clone(), Counts::default(), false).unwrap();
    std::fs::write(&other, b"first").unwrap();
    assert!(w.finish().is_err());
    assert_eq!(std::fs::read(&other).unwrap(), b"first");
    let mut w = PlyWriter::create(&path, layout, Counts::default(), true).unwrap();
    w.write_points(&batch(1, false)).unwrap();
    w.finish().unwrap();
    assert!(std::fs::read(&path).unwrap().starts_with(b"ply\n"));
    assert_eq!(names(dir.path()), ["keep.ply", "late.ply"]);
}

#[test]
fn xyz_rows_round_trip() {
    let dir = tempdir();
    let path = dir.path().join("p.xyz");
    let layout = XyzLayout {
        normals: true,
        colors: true,
        precision: XyzPrecision::RoundTrip,
    };
    assert_eq!(layout.columns(), "x,y,z,nx,ny,nz,r,g,b");
    let b = batch(6, true);
    let mut w = XyzWriter::create(&path, layout, false).unwrap();
    w.write_points(&b).unwrap();
    assert_eq!(w.finish().unwrap(), 6);
    let text = std::fs::read_to_string(&path).unwrap();
    for (i, line) in text.lines().enumerate() {
        let t: Vec<&str> = line.split(' ').collect();
        let p: Vec<f64> = t[..3].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(p, b.positions[i]);
        let n: Vec<f32> = t[3..6].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(n, b.normals[i]);
        let c: Vec<u8> = t[6..].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(c, b.colors[i][..3]);
    }
}

#[test]
fn face_index_beyond_int_is_an_error() {
    let enc = PlyEncoder::new(PlyLayout::positions_only(PlyEncoding::BinaryLittleEndian));
    let mut out = Vec::new();
    assert!(enc
        .encode_faces(&[[0, 1, 2]], i32::MAX as u64 - 2, &mut out)
        .is_ok());
    let e = enc
        .encode_faces(&[[0, 1, 2]], i32::MAX as u64 - 1, &mut out)
        .unwrap_err();
    assert!(e.to_string().contains("2147483648"), "{e}");
}
