//! The same data in ASCII, binary little-endian and binary big-endian must
//! give bit-identical batches, whatever the span size; type spellings,
//! colour scaling, strips and polygons, skipped elements and text layout
//! quirks (CRLF, tabs, leading blanks, no final newline).

mod ply_support;

use ivga::scan::{NormalSource, ScanSource};
use ply_support::{from_bytes, run, walk, write, Enc, Val, XorShift, ALL};

/// A mesh with every kind of property ivga reads or skips.
fn mesh(enc: Enc, n: usize, seed: u64) -> Vec<u8> {
    let mut rng = XorShift(seed);
    let vprops = vec![
        ("float", "x"),
        ("float32", "y"),
        ("double", "z"),
        ("float", "nx"),
        ("float", "ny"),
        ("float", "nz"),
        ("uchar", "red"),
        ("uint8", "green"),
        ("uchar", "blue"),
        ("float", "confidence"),
        ("list uchar int", "extra"),
    ];
    let rows = (0..n)
        .map(|i| {
            let f = |r: &mut XorShift| (r.unit() * 2.0 - 1.0) as f32 * 100.0;
            vec![
                Val::F32(f(&mut rng)),
                Val::F32(f(&mut rng)),
                Val::F64(rng.unit() * 1e6),
                Val::F32(f(&mut rng)),
                Val::F32(if i % 7 == 0 { 0.0 } else { f(&mut rng) }),
                Val::F32(f(&mut rng)),
                Val::U8(rng.below(256) as u8),
                Val::U8(rng.below(256) as u8),
                Val::U8(rng.below(256) as u8),
                Val::F32(0.5),
                Val::List("uchar", "int", (0..rng.below(3) as i64).collect()),
            ]
        })
        .collect::<Vec<_>>();
    let faces = (0..n)
        .map(|_| {
            let k = 3 + rng.below(3) as usize;
            vec![
                Val::U8(1),
                Val::List(
                    "uchar",
                    "int",
                    (0..k).map(|_| rng.below(n as u64) as i64).collect(),
                ),
                Val::List("ushort", "uint", vec![1, 2]),
            ]
        })
        .collect::<Vec<_>>();
    let strips = vec![vec![Val::List(
        "int",
        "int",
        vec![0, 1, 2, 3, 4, -1, 1, 2, 3],
    )]];
    let other = vec![vec![Val::List("uint", "short", vec![-5, 6, 7]), Val::F64(1.5)]; 3];
    write(
        enc,
        &["comment generated", "obj_info by the test"],
        &[
            (
                "junk",
                vec![("list uint short", "l"), ("float64", "v")],
                other,
            ),
            ("vertex", vprops, rows),
            (
                "face",
                vec![
                    ("char", "flag"),
                    ("list uchar int", "vertex_indices"),
                    ("list ushort uint", "more"),
                ],
                faces,
            ),
            (
                "tristrips",
                vec![("list int int", "vertex_indices")],
                strips,
            ),
        ],
    )
}

#[test]
fn three_encodings_give_bit_identical_batches() {
    let n = 300;
    let reference = run(&from_bytes(&mesh(Enc::Le, n, 7)).unwrap(), 1 << 20).unwrap();
    assert_eq!(reference.positions.len(), n);
    assert_eq!(reference.rejects.bad_normals, 0);
    assert!(reference
        .sources
        .iter()
        .all(|&s| s == NormalSource::Measured));
    for enc in ALL {
        let bytes = mesh(enc, n, 7);
        let src = from_bytes(&bytes).unwrap();
        assert_eq!(
            src.info().layout,
            "x,y,z,nx,ny,nz,red,green,blue (ignored: confidence,extra)"
        );
        assert_eq!(
            src.info().comments,
            vec!["comment generated", "obj_info by the test"]
        );
        let one = run(&src, 1 << 20).unwrap();
        assert_eq!(one.bits(), reference.bits(), "{enc:?}");
        assert_eq!(one.clone().merged(), reference.clone().merged(), "{enc:?}");
        for target in [1, 64, 1000] {
            let cut = walk(&src, target).unwrap();
            assert_eq!(cut.bits(), reference.bits(), "{enc:?} at {target} bytes");
            assert_eq!(
                cut.clone().merged(),
                reference.clone().merged(),
                "{enc:?} at {target} bytes"
            );
            // Each span's first row follows from the ones before it.
            assert!(cut.first_rows.windows(2).all(|w| w[0] < w[1]));
        }
    }
    // 5 strip vertices give 3 triangles (alternate ones swapped to keep the
    // winding), the 3 after the restart give 1.
    let strip_tris = &reference.triangles[reference.triangles.len() - 4..];
    assert_eq!(strip_tris, &[[0, 1, 2], [2, 1, 3], [2, 3, 4], [1, 2, 3]]);
}

#[test]
fn normals_are_unit_and_colours_scale() {
    let n = 50;
    let got = run(&from_bytes(&mesh(Enc::Ascii, n, 3)).unwrap(), 4096).unwrap();
    for (i, v) in got.normals.iter().enumerate() {
        let len = (v.iter().map(|c| (*c as f64).powi(2)).sum::<f64>()).sqrt();
        // f32 rounding of three components: |n| within 3 ulp of 1.
        assert!(
            (len - 1.0).abs() < 3.0 * f32::EPSILON as f64,
            "row {i}: {len}"
        );
    }
    let float_colours = write(
        Enc::Le,
        &[],
        &[(
            "vertex",
            vec![
                ("float", "x"),
                ("float", "y"),
                ("float", "z"),
                ("float", "diffuse_red"),
                ("double", "diffuse_green"),
                ("float", "diffuse_blue"),
                ("ushort", "alpha"),
            ],
            vec![
                vec![
                    Val::F32(0.0),
                    Val::F32(0.0),
                    Val::F32(0.0),
                    Val::F32(1.0),
                    Val::F64(0.5),
                    Val::F32(0.0),
                    Val::U16(65535),
                ],
                vec![
                    Val::F32(0.0),
                    Val::F32(0.0),
                    Val::F32(0.0),
                    Val::F32(2.0),
                    Val::F64(-1.0),
                    Val::F32(0.2),
                    Val::U16(257),
                ],
            ],
        )],
    );
    let got = run(&from_bytes(&float_colours).unwrap(), 4096).unwrap();
    // 0.5 * 255 = 127.5 rounds away from zero; out-of-range values clamp;
    // 16-bit alpha maps 65535 -> 255 and 257 -> 1.
    assert_eq!(got.colors, vec![[255, 128, 0, 255], [255, 0, 51, 1]]);
}

#[test]
fn every_type_spelling_reads_the_same_value() {
    let names = [
        ("char", "int8", -7.0f64),
        ("uchar", "uint8", 200.0),
        ("short", "int16", -30000.0),
        ("ushort", "uint16", 60000.0),
        ("int", "int32", -2e9),
        ("uint", "uint32", 4e9),
        ("float", "float32", 0.375),
        ("double", "float64", 1e300),
    ];
    for (a, b, v) in names {
        for enc in ALL {
            let mut files = Vec::new();
            for ty in [a, b] {
                let head = match enc {
                    Enc::Ascii => "ascii",
                    Enc::Le => "binary_little_endian",
                    Enc::Be => "binary_big_endian",
                };
                let mut f = format!("ply\nformat {head} 1.0\nelement vertex 1\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nend_header\n").into_bytes();
                let bytes: Vec<u8> = match (a, enc) {
                    (_, Enc::Ascii) => format!("{v} {v} {v}\n").into_bytes(),
                    ("char", _) => vec![v as i8 as u8; 3],
                    ("uchar", _) => vec![v as u8; 3],
                    ("short", Enc::Le) => (v as i16).to_le_bytes().repeat(3),
                    ("short", _) => (v as i16).to_be_bytes().repeat(3),
                    ("ushort", Enc::Le) => (v as u16).to_le_bytes().repeat(3),
                    ("ushort", _) => (v as u16).to_be_bytes().repeat(3),
                    ("int", Enc::Le) => (v as i32).to_le_bytes().repeat(3),
                    ("int", _) => (v as i32).to_be_bytes().repeat(3),
                    ("uint", Enc::Le) => (v as u32).to_le_bytes().repeat(3),
                    ("uint", _) => (v as u32).to_be_bytes().repeat(3),
                    ("float", Enc::Le) => (v as f32).to_le_bytes().repeat(3),
                    ("float", _) => (v as f32).to_be_bytes().repeat(3),
                    (_, Enc::Le) => v.to_le_bytes().repeat(3),
                    (_, _) => v.to_be_bytes().repeat(3),
                };
                f.extend_from_slice(&bytes);
                files.push(run(&from_bytes(&f).unwrap(), 4096).unwrap());
            }
            assert_eq!(files[0].positions, vec![[v; 3]], "{a} {enc:?}");
            assert_eq!(files[1].positions, vec![[v; 3]], "{b} {enc:?}");
        }
    }
}

#[test]
fn text_layout_quirks_are_tolerated() {
    let plain = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n1 2 3\n4 5 6\n3 0 1 1\n";
    let quirky = b"ply\r\n  format\tascii   1.0 \r\ncomment  x\r\nelement vertex 2\r\nproperty float x\r\nproperty\tfloat y\r\n property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n  1\t2   3 \r\n\t4 5 6\r\n3 0  1\t1";
    let a = run(&from_bytes(plain).unwrap(), 4096).unwrap();
    let b = from_bytes(quirky).unwrap();
    assert_eq!(b.info().comments, vec!["comment  x"]);
    let b = run(&b, 4096).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.positions, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert_eq!(a.triangles, vec![[0, 1, 1]]);
    // Blank lines and blanks after the last element are allowed.
    let mut tail = plain.to_vec();
    tail.extend_from_slice(b"\n  \r\n\n");
    assert_eq!(run(&from_bytes(&tail).unwrap(), 4096).unwrap(), a);
}

#[test]
fn faces_out_of_range_or_short_are_rejected_and_counted() {
    let f = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 5\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n3 0 1 3\n3 -1 0 1\n4 0 1 2 0\n";
    let src = from_bytes(f).unwrap();
    let mut batches = Vec::new();
    for span in src.chunks(1 << 20) {
        batches.push(src.parse(&span.unwrap()).unwrap());
    }
    let ivga::scan::Batch::Faces(faces) = &batches[1] else {
        panic!("second batch is not faces")
    };
    assert_eq!(faces.triangles, vec![[0, 1, 2], [0, 1, 2], [0, 2, 0]]);
    assert_eq!(faces.rejected_faces, 3);
    // The first rejected face is the two-index one on line 14.
    assert_eq!(
        faces.first_reject,
        Some(ivga::Location::LineAt {
            line: 14,
            byte: 180
        })
    );
}

#[test]
fn spans_through_the_pipeline_equal_one_span() {
    // ~60 KB per encoding so that 4 KiB spans (the pipeline's smallest) cut
    // every element many times.
    for enc in ALL {
        let src = from_bytes(&mesh(enc, 1500, 11)).unwrap();
        let small = run(&src, 4096).unwrap();
        let big = run(&src, 64 << 20).unwrap();
        assert!(
            small.first_rows.len() > 3,
            "{enc:?}: {} spans",
            small.first_rows.len()
        );
        assert_eq!(small.clone().merged(), big.merged(), "{enc:?}");
    }
}
