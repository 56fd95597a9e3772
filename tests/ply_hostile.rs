//! Bad input: every hostile case gets its error variant and location, a
//! valid binary file cut at every length fails each time, and a few
//! thousand random mutations of valid files never panic.

mod ply_support;

use std::time::Instant;

use ivga::scan::ScanSource;
use ivga::{Error, Location};
use ply_support::{from_bytes, walk, write, Enc, Val, XorShift, ALL};

/// Opens and reads a whole file, returning the first error.
fn read_all(bytes: &[u8]) -> Result<ply_support::Collected, Error> {
    walk(&from_bytes(bytes)?, 1)
}

fn parse_err(bytes: &[u8]) -> (Location, String, String) {
    match read_all(bytes) {
        Err(Error::Parse {
            at,
            expected,
            found,
            ..
        }) => (at, expected, found),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

const XYZ: &str = "property float x\nproperty float y\nproperty float z\n";

fn head(format: &str, vertices: u64, extra: &str) -> String {
    format!("ply\nformat {format} 1.0\nelement vertex {vertices}\n{XYZ}{extra}end_header\n")
}

/// A small binary mesh: 4 vertices, 2 faces (a triangle and a quad).
fn small_mesh(enc: Enc) -> Vec<u8> {
    let v = |x: f32| vec![Val::F32(x), Val::F32(x + 1.0), Val::F32(x + 2.0)];
    write(
        enc,
        &[],
        &[
            (
                "vertex",
                vec![("float", "x"), ("float", "y"), ("float", "z")],
                (0..4).map(|i| v(i as f32)).collect(),
            ),
            (
                "face",
                vec![("list uchar int", "vertex_indices")],
                vec![
                    vec![Val::List("uchar", "int", vec![0, 1, 2])],
                    vec![Val::List("uchar", "int", vec![0, 1, 2, 3])],
                ],
            ),
        ],
    )
}

#[test]
fn a_huge_claim_in_a_small_file_fails_at_once() {
    let mut f = head("binary_little_endian", 1 << 40, "").into_bytes();
    let header_len = f.len() as u64;
    f.resize(1024, 0);
    let t = Instant::now();
    match from_bytes(&f) {
        Err(Error::TooLarge {
            at, claimed, limit, ..
        }) => {
            assert_eq!(at, Location::LineAt { line: 3, byte: 36 });
            assert_eq!(claimed, 12 << 40);
            assert_eq!(limit, 1024 - header_len);
        }
        other => panic!("expected TooLarge, got {:?}", other.err()),
    }
    assert!(t.elapsed().as_secs_f64() < 0.5);
    let mut a = head("ascii", 1 << 40, "").into_bytes();
    a.extend_from_slice(b"1 2 3\n");
    assert!(matches!(from_bytes(&a), Err(Error::TooLarge { .. })));
    // With faces, more than 2^32 vertices cannot be indexed by u32.
    let mut big = head(
        "binary_little_endian",
        1 << 33,
        "element face 1\nproperty list uchar int vertex_indices\n",
    )
    .into_bytes();
    big.resize(1024, 0);
    assert!(matches!(
        from_bytes(&big),
        Err(Error::Unsupported {
            at: Location::File,
            ..
        })
    ));
}

#[test]
fn header_faults_are_located() {
    let (at, expected, _) = parse_err(b"ply\nformat ascii 1.0\nelement vertex 0\n");
    assert_eq!(at, Location::LineAt { line: 4, byte: 38 });
    assert!(expected.contains("end_header"), "{expected}");

    let (at, expected, found) = parse_err(b"ply\nformat binary_middle_endian 1.0\nend_header\n");
    assert_eq!(at, Location::LineAt { line: 2, byte: 4 });
    assert!(expected.contains("binary_little_endian"));
    assert_eq!(found, "\"binary_middle_endian\"");

    let (at, _, found) = parse_err(b"ply\nformat ascii 1.0\ncomment caf\xc3\xa9\nend_header\n");
    assert_eq!(at, Location::LineAt { line: 3, byte: 32 });
    assert_eq!(found, "\"\\xc3\\xa9\"");

    let (at, ..) = parse_err(b"PLY\nformat ascii 1.0\nend_header\n");
    assert_eq!(at, Location::LineAt { line: 1, byte: 0 });

    // A header never found within 1 MiB, although the file goes on.
    let mut long = b"ply\nformat ascii 1.0\n".to_vec();
    while long.len() < (1 << 20) + 100 {
        long.extend_from_slice(b"comment padding padding padding\n");
    }
    long.extend_from_slice(b"end_header\n");
    let (_, expected, _) = parse_err(&long);
    assert!(expected.contains("1 MiB"), "{expected}");

    let (at, expected, found) = parse_err(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int x\nend_header\n",
    );
    assert_eq!(at, Location::LineAt { line: 4, byte: 38 });
    assert_eq!(
        (expected.as_str(), found.as_str()),
        ("an integer list count type", "float")
    );

    assert!(matches!(
        read_all(b"ply\nformat ascii 2.0\nend_header\n"),
        Err(Error::Unsupported {
            at: Location::Line(2),
            ..
        })
    ));
}

#[test]
fn a_binary_file_cut_at_any_length_fails() {
    for enc in [Enc::Le, Enc::Be] {
        let full = small_mesh(enc);
        let whole = read_all(&full).unwrap();
        assert_eq!((whole.positions.len(), whole.triangles.len()), (4, 3));
        for len in 0..full.len() {
            assert!(
                read_all(&full[..len]).is_err(),
                "{enc:?} cut at {len} of {} bytes read",
                full.len()
            );
        }
    }
}

#[test]
fn a_list_past_the_end_is_located() {
    let mut f = small_mesh(Enc::Le);
    // The last face's count byte claims 200 indices.
    let last = f.len() - 17;
    assert_eq!(f[last], 4);
    f[last] = 200;
    let (at, expected, found) = parse_err(&f);
    assert_eq!(at, Location::Byte(last as u64));
    assert_eq!(expected, "801 more bytes for element face record 1");
    assert_eq!(found, "17 bytes before the end of the file (truncated?)");

    let mut neg = head(
        "binary_little_endian",
        0,
        "element face 1\nproperty list char int vertex_indices\n",
    )
    .into_bytes();
    let at = neg.len() as u64;
    neg.push(0xff);
    let (loc, _, found) = parse_err(&neg);
    assert_eq!((loc, found.as_str()), (Location::Byte(at), "-1"));
}

#[test]
fn stray_line_ends_after_end_header_are_skipped_and_noted() {
    let full = small_mesh(Enc::Le);
    let split = full.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let reference = read_all(&full).unwrap();
    for stray in [&b"\n"[..], b"\r\n", b"\r"] {
        let mut f = full[..split].to_vec();
        f.extend_from_slice(stray);
        f.extend_from_slice(&full[split..]);
        let src = from_bytes(&f).unwrap();
        assert!(src.info().comments.iter().any(
            |c| c.starts_with("ivga: skipped") && c.contains(&format!("{} stray", stray.len()))
        ));
        assert_eq!(walk(&src, 1).unwrap(), reference);
    }
    // Anything else, or three line ends, is surplus data.
    for stray in [&b"\n\n\n"[..], b"x"] {
        let mut f = full[..split].to_vec();
        f.extend_from_slice(stray);
        f.extend_from_slice(&full[split..]);
        assert!(read_all(&f).is_err());
    }
    let mut f = full.clone();
    f.push(0);
    let (at, _, found) = parse_err(&f);
    assert_eq!(
        (at, found.as_str()),
        (Location::Byte(full.len() as u64), "1 more bytes")
    );
    // Fixed-size records only: the surplus is caught when opening.
    let mut points = head("binary_little_endian", 1, "").into_bytes();
    points.extend_from_slice(&[0; 13]);
    assert!(matches!(
        from_bytes(&points).err(),
        Some(Error::Parse {
            at: Location::Byte(_),
            ..
        })
    ));
}

#[test]
fn damaged_vertex_rows_are_dropped_and_counted() {
    let mut f = head("ascii", 6, "").into_bytes();
    f.extend_from_slice(b"1 2 3\n1 2\nnan 0 0\n0 inf 0\n0 0 1e999\n1 x 3\n");
    let got = read_all(&f).unwrap();
    assert_eq!(got.positions, vec![[1.0, 2.0, 3.0]]);
    let r = got.rejects;
    assert_eq!((r.short_rows, r.nan, r.inf, r.bad_numbers), (1, 1, 2, 1));
    let src = from_bytes(&f).unwrap();
    let span = src.chunks(1 << 20).next().unwrap().unwrap();
    let ivga::scan::Batch::Points(p) = src.parse(&span).unwrap() else {
        panic!("not points")
    };
    assert_eq!(
        p.first_reject,
        Some(Location::LineAt { line: 9, byte: 106 })
    );

    // The same in binary, with the record's byte offset.
    let mut b = head("binary_little_endian", 2, "").into_bytes();
    let data = b.len() as u64;
    for v in [1.0f32, 2.0, 3.0, f32::NAN, 0.0, 0.0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let src = from_bytes(&b).unwrap();
    let span = src.chunks(1 << 20).next().unwrap().unwrap();
    let ivga::scan::Batch::Points(p) = src.parse(&span).unwrap() else {
        panic!("not points")
    };
    assert_eq!((p.len(), p.rejects.nan), (1, 1));
    assert_eq!(p.first_reject, Some(Location::Byte(data + 12)));
}

#[test]
fn structural_text_faults_are_errors_with_lines() {
    // Too many values on a vertex line.
    let mut f = head("ascii", 2, "").into_bytes();
    f.extend_from_slice(b"1 2 3\n1 2 3 4\n");
    let (at, ..) = parse_err(&f);
    assert_eq!(at, Location::LineAt { line: 9, byte: 106 });
    // A blank line inside the vertex element.
    let mut f = head("ascii", 2, "").into_bytes();
    f.extend_from_slice(b"1 2 3\n\n1 2 3\n");
    let (at, _, found) = parse_err(&f);
    assert_eq!(
        (at, found.as_str()),
        (Location::LineAt { line: 9, byte: 106 }, "a blank line")
    );
    // A short face row.
    let mut f = head(
        "ascii",
        3,
        "element face 1\nproperty list uchar int vertex_indices\n",
    )
    .into_bytes();
    f.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0\n3 0 1\n");
    let (at, expected, found) = parse_err(&f);
    assert_eq!(
        at,
        Location::LineAt {
            line: 13,
            byte: 172
        }
    );
    assert_eq!(
        (expected.as_str(), found.as_str()),
        ("3 items in list vertex_indices", "end of line")
    );
    // Too few lines: truncated.
    // (Long enough lines that the open-time size check passes.)
    let mut f = head("ascii", 3, "").into_bytes();
    f.extend_from_slice(b"10 10 10\n10 10 10\n");
    let (at, _, found) = parse_err(&f);
    assert_eq!(
        at,
        Location::LineAt {
            line: 10,
            byte: 118
        }
    );
    assert!(found.contains("truncated"), "{found}");
    // Text after the last element.
    let mut f = head("ascii", 1, "").into_bytes();
    f.extend_from_slice(b"0 0 0\n\n7\n");
    let (at, ..) = parse_err(&f);
    assert_eq!(
        at,
        Location::LineAt {
            line: 10,
            byte: 107
        }
    );
}

#[test]
fn range_grid_faults_are_errors() {
    let grid = |info: &str, cells: &str, n: usize| {
        let mut f = format!(
            "ply\nformat ascii 1.0\n{info}element vertex 2\n{XYZ}element range_grid {n}\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n"
        )
        .into_bytes();
        f.extend_from_slice(cells.as_bytes());
        f
    };
    let ok = grid(
        "obj_info num_rows 1\nobj_info num_cols 2\n",
        "1 0\n1 1\n",
        2,
    );
    let got = read_all(&ok).unwrap();
    // Two points, one edge: no pair of neighbours, so no normal.
    assert_eq!(got.positions.len(), 2);
    assert!(got
        .sources
        .iter()
        .all(|&s| s == ivga::scan::NormalSource::None));
    let (_, expected, _) = parse_err(&grid("", "1 0\n1 1\n", 2));
    assert!(expected.contains("num_rows"), "{expected}");
    let (_, expected, _) = parse_err(&grid(
        "obj_info num_rows 2\nobj_info num_cols 2\n",
        "1 0\n1 1\n",
        2,
    ));
    assert!(expected.contains("2 x 2"), "{expected}");
    let (at, expected, _) = parse_err(&grid(
        "obj_info num_rows 1\nobj_info num_cols 2\n",
        "1 0\n2 0 1\n",
        2,
    ));
    assert_eq!(
        at,
        Location::LineAt {
            line: 15,
            byte: 216
        }
    );
    assert_eq!(expected, "0 or 1 vertex index per range grid cell");
    let (_, _, found) = parse_err(&grid(
        "obj_info num_rows 1\nobj_info num_cols 2\n",
        "1 0\n1 2\n",
        2,
    ));
    assert_eq!(found, "2");
}

/// A small range scan: a 6 x 6 grid of a tilted plane with two holes.
fn small_range(enc: Enc) -> Vec<u8> {
    let mut verts = Vec::new();
    let mut cells = Vec::new();
    for r in 0..6 {
        for c in 0..6 {
            if (r, c) == (2, 3) || (r, c) == (5, 0) {
                cells.push(vec![Val::List("uchar", "int", vec![])]);
            } else {
                cells.push(vec![Val::List("uchar", "int", vec![verts.len() as i64])]);
                verts.push(vec![
                    Val::F32(c as f32),
                    Val::F32(-(r as f32)),
                    Val::F32(0.1 * c as f32),
                ]);
            }
        }
    }
    write(
        enc,
        &["obj_info num_cols 6", "obj_info num_rows 6"],
        &[
            (
                "vertex",
                vec![("float", "x"), ("float", "y"), ("float", "z")],
                verts,
            ),
            (
                "range_grid",
                vec![("list uchar int", "vertex_indices")],
                cells,
            ),
        ],
    )
}

#[test]
fn small_range_grids_agree_across_encodings() {
    let reference = read_all(&small_range(Enc::Le)).unwrap();
    assert_eq!(reference.positions.len(), 34);
    // The plane z = 0.1 x has the unit normal (-0.1, 0, 1) / |.|, facing +z.
    let l = (1.01f64).sqrt();
    for n in &reference.normals {
        assert!(
            (n[0] as f64 + 0.1 / l).abs() < 1e-6
                && n[1].abs() < 1e-6
                && (n[2] as f64 - 1.0 / l).abs() < 1e-6,
            "{n:?}"
        );
    }
    for enc in ALL {
        assert_eq!(read_all(&small_range(enc)).unwrap(), reference, "{enc:?}");
    }
}

/// Applies one random mutation.
fn mutate(rng: &mut XorShift, f: &mut Vec<u8>) {
    if f.is_empty() {
        f.push(rng.next() as u8);
        return;
    }
    // Three in four mutations hit the data, so that most files still open.
    let data = f
        .windows(11)
        .position(|w| w == b"end_header\n")
        .map_or(0, |i| i + 11);
    let at = if rng.below(4) > 0 && data < f.len() {
        data + rng.below((f.len() - data) as u64) as usize
    } else {
        rng.below(f.len() as u64) as usize
    };
    match rng.below(6) {
        0 => f[at] = rng.next() as u8,
        1 => f[at] = b"0123456789 \n\r-.e"[rng.below(16) as usize],
        2 => {
            f.remove(at);
        }
        3 => f.insert(at, b"\n 9-"[rng.below(4) as usize]),
        4 => f.truncate(at),
        _ => f[at] ^= 1 << rng.below(8),
    }
}

#[test]
fn random_mutations_never_panic() {
    let mut seeds: Vec<Vec<u8>> = Vec::new();
    for enc in ALL {
        seeds.push(small_mesh(enc));
        seeds.push(small_range(enc));
    }
    seeds.push(
        std::fs::read(ply_support::shared("ply-edge-cases/fuze.ply")).unwrap()[..2000].to_vec(),
    );
    seeds.push(
        std::fs::read(ply_support::shared(
            "ply-edge-cases/points_ascii_with_lists.ply",
        ))
        .unwrap(),
    );
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let mut opened = 0;
    for i in 0..4000 {
        let mut f = seeds[i % seeds.len()].clone();
        for _ in 0..1 + rng.below(4) {
            mutate(&mut rng, &mut f);
        }
        let Ok(src) = from_bytes(&f) else { continue };
        opened += 1;
        let target = 1 + rng.below(200) as usize;
        for span in src.chunks(target) {
            let Ok(span) = span else { break };
            let _ = src.parse(&span);
        }
    }
    // Most mutations leave the header intact, so the data paths were hit.
    assert!(opened > 1000, "{opened} of 4000 opened");
}

/// Issue 22, item 21: a header longer than 1 MiB of property lines was
/// cut mid-line and refused for `found "pro"`; it is refused for the
/// limit, which the message names.
#[test]
fn header_past_1_mib_names_the_limit_not_a_cut_line() {
    let mut long = b"ply\nformat ascii 1.0\nelement vertex 1\n".to_vec();
    let mut k = 0;
    while long.len() < (1 << 20) + 100 {
        long.extend_from_slice(format!("property float attribute_{k}\n").as_bytes());
        k += 1;
    }
    long.extend_from_slice(b"end_header\n");
    let (_, expected, found) = parse_err(&long);
    assert!(
        expected.contains("1 MiB") && expected.contains("limit"),
        "{expected}"
    );
    assert!(found.contains("longer than 1048576 bytes"), "{found}");
}
