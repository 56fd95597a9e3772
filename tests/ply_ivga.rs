//! What ivga's own writer puts in PLY files, read back by the PLY reader in
//! all three encodings: the `comment ivga origin X Y Z` line (positions
//! come back absolute) and the `normal_source` vertex property (flags come
//! back as written, code 0 meaning "no normal").

mod ply_support;

use ivga::scan::{NormalSource, ScanSource};
use ivga::{Error, Location};
use ply_support::{from_bytes, walk, write, Enc, Val, ALL};

const XYZ_F32: [(&str, &str); 3] = [("float", "x"), ("float", "y"), ("float", "z")];

fn vertex_rows(rows: &[[f32; 3]]) -> Vec<Vec<Val>> {
    rows.iter()
        .map(|r| r.iter().map(|&v| Val::F32(v)).collect())
        .collect()
}

/// `float` positions are `local + origin` computed in f64, bit for bit
/// (the reader's one rounding), in every encoding and for every span size;
/// free words after the three numbers (the `.ivga` mesh export writes a
/// note there) are allowed.
#[test]
fn origin_comment_gives_absolute_positions() {
    let origin = [452_123.25, -5_411_987.5, 1e-3];
    let local = [[0.5f32, -0.25, 3.0], [-7.125, 1e-7, 0.0], [1e3, -1e3, 0.1]];
    for comment in [
        format!(
            "comment ivga origin {:?} {:?} {:?}",
            origin[0], origin[1], origin[2]
        ),
        format!(
            "comment ivga origin {} {} {} (positions are relative to it)",
            origin[0], origin[1], origin[2]
        ),
    ] {
        for enc in ALL {
            let file = write(
                enc,
                &[&comment],
                &[("vertex", XYZ_F32.to_vec(), vertex_rows(&local))],
            );
            let src = from_bytes(&file).unwrap();
            assert!(
                src.info()
                    .comments
                    .iter()
                    .any(|c| c.starts_with("ivga: positions are stored relative to origin")),
                "{enc:?}: {:?}",
                src.info().comments
            );
            for target in [1, 13, 1 << 20] {
                let got = walk(&src, target).unwrap();
                let want: Vec<[f64; 3]> = local
                    .iter()
                    .map(|l| [0, 1, 2].map(|a| l[a] as f64 + origin[a]))
                    .collect();
                assert_eq!(got.positions, want, "{enc:?}, target {target}");
            }
        }
    }
}

/// The origin applies to `double` positions too (the comment says the
/// positions are relative to it, whatever their type), and a sum that
/// overflows is an Inf row, dropped and counted like any other.
#[test]
fn origin_applies_to_doubles_and_overflow_is_an_inf_row() {
    for enc in ALL {
        let file = write(
            enc,
            &["comment ivga origin 1e308 0 0"],
            &[(
                "vertex",
                vec![("double", "x"), ("double", "y"), ("double", "z")],
                vec![
                    vec![Val::F64(-1e308), Val::F64(2.0), Val::F64(3.0)],
                    vec![Val::F64(1e308), Val::F64(2.0), Val::F64(3.0)],
                ],
            )],
        );
        let got = walk(&from_bytes(&file).unwrap(), 1).unwrap();
        assert_eq!(got.positions, [[0.0, 2.0, 3.0]], "{enc:?}");
        assert_eq!(got.rejects.inf, 1, "{enc:?}");
    }
}

/// Without an origin, positions are exactly the file's, `-0.0` included:
/// the reader adds `-0.0`, the identity of IEEE addition.
#[test]
fn without_origin_negative_zero_keeps_its_sign() {
    for enc in ALL {
        let file = write(
            enc,
            &[],
            &[(
                "vertex",
                XYZ_F32.to_vec(),
                vertex_rows(&[[-0.0, 0.0, -1.5]]),
            )],
        );
        let got = walk(&from_bytes(&file).unwrap(), 1).unwrap();
        let bits = got.positions[0].map(f64::to_bits);
        assert_eq!(bits, [-0.0f64, 0.0, -1.5].map(f64::to_bits), "{enc:?}");
    }
}

/// A malformed or repeated origin line is an error at its line: reading on
/// without it would move every point.
#[test]
fn bad_origin_lines_are_errors_at_their_line() {
    for (comments, line) in [
        (&["comment ivga origin 1 2"][..], 3),
        (&["comment ivga origin 1 2 x"][..], 3),
        (&["comment ivga origin nan 0 0"][..], 3),
        (&["comment ivga origin 1 2 inf"][..], 3),
        (
            &["comment ivga origin 1 2 3", "comment ivga origin 1 2 3"][..],
            4,
        ),
    ] {
        let file = write(
            Enc::Le,
            comments,
            &[("vertex", XYZ_F32.to_vec(), vertex_rows(&[[1.0, 2.0, 3.0]]))],
        );
        match from_bytes(&file) {
            Err(Error::Parse {
                at: Location::LineAt { line: l, .. },
                expected,
                ..
            }) => {
                assert_eq!(l, line, "{comments:?}");
                assert!(expected.contains("ivga origin"), "{expected}");
            }
            Err(e) => panic!("{comments:?}: wrong error {e}"),
            Ok(_) => panic!("{comments:?}: accepted"),
        }
    }
    // Other comments mentioning ivga are only comments.
    let file = write(
        Enc::Le,
        &["comment ivga input a.ply", "obj_info ivga origin soon"],
        &[("vertex", XYZ_F32.to_vec(), vertex_rows(&[[1.0, 2.0, 3.0]]))],
    );
    let got = walk(&from_bytes(&file).unwrap(), 1).unwrap();
    assert_eq!(got.positions, [[1.0, 2.0, 3.0]]);
}

/// A vertex row with a normal and a `normal_source` code.
fn flagged(n: [f32; 3], code: u8) -> Vec<Val> {
    vec![
        Val::F32(1.0),
        Val::F32(2.0),
        Val::F32(3.0),
        Val::F32(n[0]),
        Val::F32(n[1]),
        Val::F32(n[2]),
        Val::U8(code),
    ]
}

fn flagged_props() -> Vec<(&'static str, &'static str)> {
    let mut p = XYZ_F32.to_vec();
    p.extend([
        ("float", "nx"),
        ("float", "ny"),
        ("float", "nz"),
        ("uchar", "normal_source"),
    ]);
    p
}

/// Codes 1 and 2 give Measured and Estimated unit normals, code 0 a point
/// without a normal (zeroed, not a bad normal even though its stored normal
/// is non-zero), a value that is no code a bad normal; on the fixed-record
/// path, on the walked path (a list property in the vertex element) and in
/// ASCII.
#[test]
fn normal_source_codes_set_the_flags() {
    let rows = [
        ([0.0, 0.0, 2.0], 1),
        ([0.0, 3.0, 0.0], 2),
        ([1.0, 0.0, 0.0], 0),
        ([0.0, 0.0, 0.0], 0),
        ([1.0, 0.0, 0.0], 7),
        ([0.0, 0.0, 0.0], 2),
    ];
    let want_flags = [
        NormalSource::Measured,
        NormalSource::Estimated,
        NormalSource::None,
        NormalSource::None,
        NormalSource::None,
        NormalSource::None,
    ];
    let want_normals = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
        [0.0; 3],
        [0.0; 3],
    ];
    for walked in [false, true] {
        for enc in ALL {
            let mut props = flagged_props();
            let data = rows
                .iter()
                .map(|&(n, code)| {
                    let mut r = flagged(n, code);
                    if walked {
                        r.push(Val::List("uchar", "int", vec![4, 5]));
                    }
                    r
                })
                .collect();
            if walked {
                props.push(("list uchar int", "extra"));
            }
            let src = from_bytes(&write(enc, &[], &[("vertex", props, data)])).unwrap();
            assert!(src
                .info()
                .comments
                .iter()
                .any(|c| c.starts_with("ivga: normal flags read from property normal_source")));
            assert!(src.info().layout.contains("normal_source"));
            let got = walk(&src, 1).unwrap();
            assert_eq!(got.sources, want_flags, "{enc:?}, walked {walked}");
            assert_eq!(got.normals, want_normals, "{enc:?}, walked {walked}");
            // Row 5 (code 7) and row 6 (Estimated but zero).
            assert_eq!(got.rejects.bad_normals, 2, "{enc:?}, walked {walked}");
        }
    }
}

/// Without nx ny nz the property means nothing and is skipped; without the
/// property, file normals are Measured (the default is unchanged).
#[test]
fn normal_source_is_read_only_with_normals() {
    for enc in ALL {
        let mut props = XYZ_F32.to_vec();
        props.push(("uchar", "normal_source"));
        let data = vec![vec![
            Val::F32(1.0),
            Val::F32(2.0),
            Val::F32(3.0),
            Val::U8(2),
        ]];
        let src = from_bytes(&write(enc, &[], &[("vertex", props, data)])).unwrap();
        assert!(src.info().layout.contains("ignored: normal_source"));
        let got = walk(&src, 1).unwrap();
        assert!(got.sources.is_empty() && got.normals.is_empty());

        let mut props = XYZ_F32.to_vec();
        props.extend([("float", "nx"), ("float", "ny"), ("float", "nz")]);
        let data = vec![vec![
            Val::F32(1.0),
            Val::F32(2.0),
            Val::F32(3.0),
            Val::F32(0.0),
            Val::F32(0.0),
            Val::F32(-4.0),
        ]];
        let got = walk(
            &from_bytes(&write(enc, &[], &[("vertex", props, data)])).unwrap(),
            1,
        )
        .unwrap();
        assert_eq!(got.sources, [NormalSource::Measured]);
        assert_eq!(got.normals, [[0.0, 0.0, -1.0]]);
    }
}
