//! The PLY reader on real files: the trimesh edge cases, the Stanford bunny
//! range scans and meshes, and Lucy. Counts were read off each header (and,
//! for binary files, checked against the data length) by hand.

mod ply_support;

use ivga::scan::{Encoding, NormalSource, ScanSource};
use ply_support::{open, run, walk};

struct Expect {
    file: &'static str,
    encoding: Encoding,
    points: usize,
    triangles: usize,
    normals: bool,
    colors: bool,
    bad_normals: u64,
}

const EDGE: &[Expect] = &[
    // 502 x (xyz float, rgba uchar); 1000 faces, each a triangle with a
    // texcoord list and a colour (read off the data: 50463 bytes in all).
    Expect {
        file: "fuze.ply",
        encoding: Encoding::PlyBinaryLittleEndian,
        points: 502,
        triangles: 1000,
        normals: false,
        colors: true,
        bad_normals: 0,
    },
    // CRLF, no final newline, faces with a `vertex_index` list and a char.
    Expect {
        file: "metadata.ply",
        encoding: Encoding::PlyAscii,
        points: 4,
        triangles: 2,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    // s t ignored, rgb uchar, one quad -> two triangles.
    Expect {
        file: "multi.ply",
        encoding: Encoding::PlyAscii,
        points: 4,
        triangles: 2,
        normals: false,
        colors: true,
        bad_normals: 0,
    },
    Expect {
        file: "ply_empty_ascii.ply",
        encoding: Encoding::PlyAscii,
        points: 0,
        triangles: 0,
        normals: true,
        colors: false,
        bad_normals: 0,
    },
    Expect {
        file: "ply_empty_bin.ply",
        encoding: Encoding::PlyBinaryLittleEndian,
        points: 0,
        triangles: 0,
        normals: true,
        colors: false,
        bad_normals: 0,
    },
    Expect {
        file: "ply_empty_header.ply",
        encoding: Encoding::PlyAscii,
        points: 0,
        triangles: 0,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    Expect {
        file: "ply_points_ascii.ply",
        encoding: Encoding::PlyAscii,
        points: 8,
        triangles: 0,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    // Eight cube corners whose nx ny nz are all 0: kept, flagged None.
    Expect {
        file: "ply_points_bin.ply",
        encoding: Encoding::PlyBinaryLittleEndian,
        points: 8,
        triangles: 0,
        normals: true,
        colors: false,
        bad_normals: 8,
    },
    // Trailing blanks on every row and a blank last line.
    Expect {
        file: "points_ascii.ply",
        encoding: Encoding::PlyAscii,
        points: 5,
        triangles: 0,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    // A custom element of two lists and a float, walked past.
    Expect {
        file: "points_ascii_with_lists.ply",
        encoding: Encoding::PlyAscii,
        points: 5,
        triangles: 0,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    Expect {
        file: "points_bin.ply",
        encoding: Encoding::PlyBinaryLittleEndian,
        points: 5,
        triangles: 0,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
    Expect {
        file: "tet.ply",
        encoding: Encoding::PlyBinaryLittleEndian,
        points: 4,
        triangles: 4,
        normals: false,
        colors: false,
        bad_normals: 0,
    },
];

#[test]
fn every_edge_case_file_gives_its_declared_counts() {
    for e in EDGE {
        let src = open(&format!("ply-edge-cases/{}", e.file));
        let info = src.info();
        assert_eq!(info.encoding, e.encoding, "{}", e.file);
        assert_eq!(info.declared_points, Some(e.points as u64), "{}", e.file);
        assert_eq!(info.has_normals, e.normals, "{}", e.file);
        assert_eq!(info.has_colors, e.colors, "{}", e.file);
        let got = run(&src, 4096).unwrap_or_else(|err| panic!("{}: {err}", e.file));
        assert_eq!(got.positions.len(), e.points, "{}", e.file);
        assert_eq!(got.triangles.len(), e.triangles, "{}", e.file);
        assert_eq!(got.rejects.rows_dropped(), 0, "{}", e.file);
        assert_eq!(got.rejects.bad_normals, e.bad_normals, "{}", e.file);
        assert_eq!(got.rejected_faces, 0, "{}", e.file);
        assert_eq!(
            got.normals.len(),
            if e.normals { e.points } else { 0 },
            "{}",
            e.file
        );
        assert_eq!(
            got.colors.len(),
            if e.colors { e.points } else { 0 },
            "{}",
            e.file
        );
        // Tiny spans cut the same data.
        assert_eq!(
            walk(&src, 1).unwrap().merged(),
            got.clone().merged(),
            "{}",
            e.file
        );
    }
}

#[test]
fn edge_case_values_are_read_exactly() {
    let tet = run(&open("ply-edge-cases/tet.ply"), 4096).unwrap();
    assert_eq!(
        tet.positions,
        vec![
            [0.0, -1.0, 1.0],
            [0.0, 1.0, 1.0],
            [-1.0, 0.0, -1.0],
            [1.0, 0.0, -1.0]
        ]
    );
    assert_eq!(
        tet.triangles,
        vec![[2, 1, 3], [2, 3, 0], [2, 0, 1], [3, 1, 0]]
    );

    let multi = run(&open("ply-edge-cases/multi.ply"), 4096).unwrap();
    assert_eq!(
        multi.colors,
        vec![
            [255, 0, 0, 255],
            [0, 255, 0, 255],
            [0, 0, 255, 255],
            [255, 255, 255, 255]
        ]
    );
    assert_eq!(multi.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    let multi_src = open("ply-edge-cases/multi.ply");
    assert_eq!(
        multi_src.info().layout,
        "x,y,z,red,green,blue (ignored: s,t)"
    );
    assert_eq!(
        multi_src.info().comments,
        vec!["comment Created in Blender version 4.3.2"]
    );

    let meta = run(&open("ply-edge-cases/metadata.ply"), 4096).unwrap();
    assert_eq!(
        meta.positions,
        vec![
            [-4.0, -4.0, 0.0],
            [-4.0, 4.0, 0.0],
            [4.0, -4.0, 0.0],
            [4.0, 4.0, 0.0]
        ]
    );
    assert_eq!(meta.triangles, vec![[0, 2, 1], [1, 2, 3]]);

    // -0.06325 as a float, widened.
    let pts = run(&open("ply-edge-cases/points_ascii_with_lists.ply"), 4096).unwrap();
    assert_eq!(pts.positions[0][0], -0.06325f32 as f64);
    let bin = run(&open("ply-edge-cases/ply_points_bin.ply"), 4096).unwrap();
    assert!(bin.sources.iter().all(|&s| s == NormalSource::None));
    assert!(bin.normals.iter().all(|n| *n == [0.0; 3]));

    let fuze = open("ply-edge-cases/fuze.ply");
    assert_eq!(
        fuze.info().comments,
        vec![
            "comment VCGLIB generated",
            "comment TextureFile   fuze uv.jpg"
        ]
    );
    assert_eq!(
        fuze.info().elements[1].properties,
        vec![
            "list uchar int vertex_indices",
            "list uchar float texcoord",
            "uchar red",
            "uchar green",
            "uchar blue",
            "uchar alpha"
        ]
    );
}

#[test]
fn bunny_meshes_have_their_published_counts() {
    let z = open("scans/meshes/bun_zipper.ply");
    assert_eq!(z.info().declared_faces, Some(69_451));
    assert_eq!(z.info().layout, "x,y,z (ignored: confidence,intensity)");
    let got = run(&z, 64 << 10).unwrap();
    assert_eq!(got.positions.len(), 35_947);
    assert_eq!(got.triangles.len(), 69_451);
    assert_eq!(got.rejected_faces, 0);
    assert!(got.triangles.iter().flatten().all(|&i| i < 35_947));
    assert_eq!(run(&z, 8 << 20).unwrap().merged(), got.clone().merged());

    let lucy = open("scans/meshes/lucy_vtk.ply");
    assert_eq!(lucy.info().encoding, Encoding::PlyBinaryLittleEndian);
    let got = run(&lucy, 64 << 10).unwrap();
    assert_eq!(got.positions.len(), 49_987);
    assert_eq!(got.triangles.len(), 99_970);
    assert_eq!(got.rejected_faces, 0);
    assert!(got.positions.iter().flatten().all(|v| v.is_finite()));
}

/// Point counts of the three range scans (their `element vertex` lines).
const RANGE: [(&str, usize); 3] = [
    ("bun000.ply", 40_256),
    ("bun045.ply", 40_097),
    ("bun090.ply", 30_379),
];

#[test]
fn bunny_range_scans_get_outward_normals_from_their_grids() {
    for (file, points) in RANGE {
        let src = open(&format!("scans/bunny-range/{file}"));
        assert!(src.info().has_normals, "{file}");
        let got = run(&src, 4096).unwrap();
        assert_eq!(got.positions.len(), points, "{file}");
        assert_eq!(got.normals.len(), points, "{file}");
        let estimated: Vec<usize> = (0..points)
            .filter(|&i| got.sources[i] == NormalSource::Estimated)
            .collect();
        // Only silhouette stragglers lack two usable neighbours.
        assert!(
            estimated.len() * 100 >= points * 95,
            "{file}: {} of {points} estimated",
            estimated.len()
        );
        for &i in &estimated {
            let n = got.normals[i];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-6, "{file}: |n| = {len}");
        }
        // Facing the scanner (+z in the scan's frame): every surface an
        // optical scanner saw faces it. Measured: 100.0% of the estimated
        // normals of each of the three scans have n_z > 0, with the fixed
        // winding alone (no flip was needed); 99% leaves room for noise.
        let facing = estimated
            .iter()
            .filter(|&&i| got.normals[i][2] > 0.0)
            .count();
        assert!(
            facing * 100 >= estimated.len() * 99,
            "{file}: {facing} of {} face +z",
            estimated.len()
        );
        assert!(
            !src.info().comments.iter().any(|c| c.contains("flipped")),
            "{file}"
        );
        // Outwards: normals point away from the centroid of the (one-sided,
        // hence biased) point set for most points: measured 82%, 75% and
        // 70% on bun000, bun045, bun090; an inward winding would give the
        // complement.
        let mut c = [0.0; 3];
        for p in &got.positions {
            for k in 0..3 {
                c[k] += p[k] / points as f64;
            }
        }
        let outward = estimated
            .iter()
            .filter(|&&i| {
                (0..3)
                    .map(|k| (got.positions[i][k] - c[k]) * got.normals[i][k] as f64)
                    .sum::<f64>()
                    > 0.0
            })
            .count();
        assert!(
            outward * 100 >= estimated.len() * 65,
            "{file}: {outward} of {} point outwards",
            estimated.len()
        );
        // Served spans concatenate to the same arrays as one span.
        assert_eq!(
            walk(&src, 1 << 30).unwrap().merged(),
            got.clone().merged(),
            "{file}"
        );
        assert_eq!(walk(&src, 64).unwrap().merged(), got.merged(), "{file}");
    }
}

/// bun000 is in the frame of Stanford's reconstructed bunny (its `.conf`
/// transform is the identity), so the reconstruction's outward normals are
/// a reference: each estimated normal should agree in sign with the normal
/// of the nearest reconstruction vertex.
#[test]
fn bun000_normals_agree_with_the_reconstructed_surface() {
    let scan = run(&open("scans/bunny-range/bun000.ply"), 1 << 20).unwrap();
    let mesh = run(&open("scans/meshes/bun_zipper.ply"), 1 << 20).unwrap();
    let p = &mesh.positions;
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // Area-weighted vertex normals; the positive signed volume proves the
    // reconstruction's faces wind outwards.
    let mut vn = vec![[0.0f64; 3]; p.len()];
    let mut volume = 0.0;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| p[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        volume += dot(a, cross(b, c)) / 6.0;
        for &i in t {
            for k in 0..3 {
                vn[i as usize][k] += n[k];
            }
        }
    }
    assert!(volume > 0.0, "signed volume {volume}");
    // Nearest reconstruction vertex through a hash grid of 4 mm cells.
    let cell = 0.004;
    let key = |q: [f64; 3]| q.map(|v| (v / cell).floor() as i64);
    let mut grid: std::collections::HashMap<[i64; 3], Vec<usize>> = Default::default();
    for (i, &q) in p.iter().enumerate() {
        grid.entry(key(q)).or_default().push(i);
    }
    let (mut agree, mut total) = (0, 0);
    for (i, &q) in scan.positions.iter().enumerate() {
        if scan.sources[i] != NormalSource::Estimated {
            continue;
        }
        let k = key(q);
        let mut best = (f64::MAX, usize::MAX);
        for d in 0..27i64 {
            let c = [k[0] + d % 3 - 1, k[1] + d / 3 % 3 - 1, k[2] + d / 9 - 1];
            for &j in grid.get(&c).map(Vec::as_slice).unwrap_or_default() {
                let e = sub(p[j], q);
                if dot(e, e) < best.0 {
                    best = (dot(e, e), j);
                }
            }
        }
        if best.1 == usize::MAX {
            continue;
        }
        total += 1;
        if dot(vn[best.1], scan.normals[i].map(f64::from)) > 0.0 {
            agree += 1;
        }
    }
    assert!(
        total * 10 >= scan.positions.len() * 9,
        "{total} points matched"
    );
    // Measured: 38,948 of 40,031 (97.3%); the rest sit on silhouettes and
    // thin parts (ears), where the nearest reconstruction vertex can lie on
    // the far side.
    assert!(
        agree * 100 >= total * 95,
        "{agree} of {total} agree with the reconstruction"
    );
}
