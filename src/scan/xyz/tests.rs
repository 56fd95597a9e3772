//! Tests of the text reader: layout rules, detection per column count,
//! tolerated syntax, rejects, hostile input, span invariance, mutations and
//! the real CloudCompare export.

use super::*;
use crate::pipeline::{self, Config, NoProgress};
use crate::scan::{Origin, Rejects};

fn open_text(name: &str, text: &str) -> Result<XyzSource> {
    XyzSource::from_bytes(name, text.as_bytes().to_vec(), &OpenOptions::default())
}

fn open_with(name: &str, text: &str, columns: &str) -> Result<XyzSource> {
    let opts = OpenOptions {
        columns: Some(columns.to_string()),
    };
    XyzSource::from_bytes(name, text.as_bytes().to_vec(), &opts)
}

/// Every point of `src`, through the real pipeline with spans of about
/// `chunk` bytes, in file order, with the rejects summed.
fn read_all(src: &XyzSource, chunk: usize) -> PointBatch {
    let cfg = Config {
        chunk_bytes: chunk,
        window: 4,
    };
    let mut all = PointBatch::default();
    pipeline::run(src, &cfg, &NoProgress, |_, batch| {
        if let Batch::Points(b) = batch {
            append(&mut all, b);
        }
        Ok(())
    })
    .expect("pipeline run");
    all
}

fn append(all: &mut PointBatch, b: PointBatch) {
    all.positions.extend(b.positions);
    all.normals.extend(b.normals);
    all.normal_source.extend(b.normal_source);
    all.colors.extend(b.colors);
    all.rejects.add(&b.rejects);
    if all.first_reject.is_none() {
        all.first_reject = b.first_reject;
    }
}

/// Parses span by span, calling `chunks` directly, so that spans smaller
/// than the pipeline's 4 KiB floor are exercised too.
fn read_direct(src: &XyzSource, chunk: usize) -> PointBatch {
    let mut all = PointBatch::default();
    for span in src.chunks(chunk) {
        let span = span.expect("span");
        match src.parse(&span).expect("parse") {
            Batch::Points(b) => append(&mut all, b),
            Batch::Faces(_) => panic!("text yields no faces"),
        }
    }
    all
}

fn layout_of(name: &str, text: &str) -> String {
    open_text(name, text).expect("open").info().layout.clone()
}

#[test]
fn layout_parses_names_and_round_trips() {
    let l: Layout = "x, y, z, nx, ny, nz, R, G, B, a, i, _, skip"
        .parse()
        .expect("valid");
    assert_eq!(l.to_string(), "x,y,z,nx,ny,nz,r,g,b,a,i,_,_");
    assert!(l.has_normals() && l.has_colors());
    assert_eq!(l.to_string().parse::<Layout>().expect("round trip"), l);
}

#[test]
fn layout_rejects_bad_names_with_the_name() {
    let cases = [
        ("x,y,w", "unknown column name \"w\" at position 3"),
        ("x,y", "column \"z\" is missing"),
        ("x,y,z,x", "column \"x\" is named 2 times"),
        ("x,y,z,nx,ny", "nx, ny and nz must be named together"),
        ("x,y,z,r,g", "r, g and b must be named together"),
        ("x,y,z,a", "a (alpha) needs r, g and b"),
        ("x,,y,z", "column 2 is empty"),
    ];
    for (text, why) in cases {
        let err = text.parse::<Layout>().expect_err(text).to_string();
        assert!(err.contains(why), "{text}: {err}");
        assert!(
            err.contains("x,y,z,nx,ny,nz,r,g,b,a,i"),
            "{err} lists the valid names"
        );
    }
}

#[test]
fn three_and_four_columns() {
    assert_eq!(layout_of("a.xyz", "1 2 3\n4 5 6\n"), "x,y,z");
    assert_eq!(layout_of("a.pts", "1 2 3 -1200\n4 5 6 300\n"), "x,y,z,i");
}

#[test]
fn six_columns_unit_rows_are_normals() {
    let s = open_text(
        "a.xyz",
        "0 0 0 0.6 0.8 0\n1 1 1 0 0 -1\n2 2 2 0.577 0.577 0.577\n",
    )
    .expect("open");
    assert_eq!(s.info().layout, "x,y,z,nx,ny,nz");
    let b = read_all(&s, 1 << 20);
    assert_eq!(b.normal_source, vec![NormalSource::Measured; 3]);
    for n in &b.normals {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-6, "renormalised: {len}");
    }
}

#[test]
fn six_columns_byte_and_unit_colours() {
    let s = open_text("a.xyz", "0 0 0 255 0 10\n1 1 1 3 200 7\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z,r,g,b");
    assert_eq!(s.color_scale(), ColorScale::Byte);
    assert_eq!(
        read_all(&s, 1 << 20).colors,
        vec![[255, 0, 10, 255], [3, 200, 7, 255]]
    );

    let s = open_text("a.xyz", "0 0 0 0.5 0.25 1\n1 1 1 0.1 0.2 0.3\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z,r,g,b");
    assert_eq!(s.color_scale(), ColorScale::Unit);
    // 0.5 * 255 = 127.5 rounds away from zero to 128.
    assert_eq!(read_all(&s, 1 << 20).colors[0], [128, 64, 255, 255]);
}

#[test]
fn six_columns_ambiguous_is_an_error_naming_columns() {
    let err = open_text("a.xyz", "0 0 0 5 -3 700\n")
        .err()
        .expect("ambiguous")
        .to_string();
    assert!(
        err.contains("6 columns") && err.contains("--columns"),
        "{err}"
    );
}

#[test]
fn seven_columns_rgba_or_intensity_rgb() {
    assert_eq!(
        layout_of("a.xyz", "0 0 0 1 2 3 255\n1 1 1 4 5 6 128\n"),
        "x,y,z,r,g,b,a"
    );
    // Leica intensities are negative or beyond 255.
    assert_eq!(
        layout_of("a.xyz", "0 0 0 -1500 2 3 4\n1 1 1 900 5 6 7\n"),
        "x,y,z,i,r,g,b"
    );
    // A .pts extension decides even when the intensity fits in a byte.
    assert_eq!(layout_of("a.pts", "0 0 0 1 2 3 4\n"), "x,y,z,i,r,g,b");
    let err = open_text("a.xyz", "0 0 0 1 -2 3 4\n")
        .err()
        .expect("ambiguous")
        .to_string();
    assert!(err.contains("7 columns"), "{err}");
}

#[test]
fn nine_columns_both_orders() {
    assert_eq!(
        layout_of("a.xyz", "0 0 0 10 20 30 0 0 1\n1 1 1 40 50 60 0.6 0 0.8\n"),
        "x,y,z,r,g,b,nx,ny,nz"
    );
    assert_eq!(
        layout_of("a.xyz", "0 0 0 0 0 1 10 20 30\n1 1 1 0.6 0 0.8 40 50 60\n"),
        "x,y,z,nx,ny,nz,r,g,b"
    );
}

#[test]
fn other_widths_ask_for_columns() {
    let err = open_text("a.xyz", "1 2 3 4 5\n")
        .err()
        .expect("5 columns")
        .to_string();
    assert!(
        err.contains("rows of 5 columns") && err.contains("--columns"),
        "{err}"
    );
}

#[test]
fn override_wins_and_skips() {
    let s = open_with("a.xyz", "1 2 3 0 0 1\n", "x,y,z,_,_,_").expect("open");
    assert_eq!(s.info().layout, "x,y,z,_,_,_");
    assert!(!s.info().has_normals);
    let b = read_all(&s, 1 << 20);
    assert_eq!(b.positions, vec![[1.0, 2.0, 3.0]]);
    assert!(b.normals.is_empty());
    // Skipped tokens need not be numbers; columns may be reordered.
    let s = open_with("a.txt", "id7 3 2 1\nid8 6 5 4\n", "_,z,y,x").expect("open");
    assert_eq!(
        read_all(&s, 1 << 20).positions,
        vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    );
    let err = open_with("a.xyz", "1 2 3\n", "x,y,z,r,g,b")
        .err()
        .expect("too wide")
        .to_string();
    assert!(
        err.contains("rows of 6 columns for layout x,y,z,r,g,b") && err.contains("rows of 3"),
        "{err}"
    );
    let err = open_with("a.xyz", "1 2 3\n", "x,y,q")
        .err()
        .expect("bad name")
        .to_string();
    assert!(err.contains("\"q\""), "{err}");
}

#[test]
fn syntax_comments_pts_count_commas_crlf_no_final_newline() {
    let text = "# exported by a scanner\r\n// second comment\r\n\r\n3\r\n\
                1.5, 2.5 ,3.5 # trailing\r\n\
                \t4e1\t\t5E-1,,6 // also trailing\r\n\
                \r\n   \r\n# between\r\n\
                -7 +8 .9";
    let s = open_text("a.pts", text).expect("open");
    assert_eq!(s.info().layout, "x,y,z");
    assert_eq!(s.info().declared_points, Some(3));
    assert!(s
        .info()
        .comments
        .iter()
        .any(|c| c == "# exported by a scanner"));
    let b = read_all(&s, 1 << 20);
    assert_eq!(
        b.positions,
        vec![[1.5, 2.5, 3.5], [40.0, 0.5, 6.0], [-7.0, 8.0, 0.9]]
    );
    assert_eq!(b.rejects, Rejects::default());
}

#[test]
fn utf8_byte_order_mark_is_skipped() {
    let s = open_text("bom.csv", "\u{feff}x,y,z\r\n1,2,3\r\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z");
    let b = read_all(&s, 4096);
    assert_eq!(b.positions, vec![[1.0, 2.0, 3.0]]);
    let s = open_text("bom.xyz", "\u{feff}4 5 6\n").expect("open");
    assert_eq!(read_all(&s, 4096).positions, vec![[4.0, 5.0, 6.0]]);
}

#[test]
fn csv_header_names_the_columns() {
    let s = open_text("a.csv", "X,Y,Z,R,G,B\n1,2,3,0.5,0.5,0.5\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z,r,g,b");
    assert_eq!(s.color_scale(), ColorScale::Unit);
    // A header of other names is skipped and detection decides.
    let s = open_text("a.csv", "east north up\n1,2,3\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z");
    assert_eq!(read_all(&s, 1 << 20).positions, vec![[1.0, 2.0, 3.0]]);
}

#[test]
fn rejects_are_counted_with_the_first_line() {
    let text = "0 0 0\n1 1 1\n2 2\n3 x 3\n4 4 4abc\nnan 5 5\n6 inf 6\n7 7 1e400\n8 8 8\n";
    let s = open_text("a.xyz", text).expect("open");
    let b = read_all(&s, 1 << 20);
    assert_eq!(b.positions, vec![[0.0; 3], [1.0; 3], [8.0; 3]]);
    let expected = Rejects {
        nan: 1,
        inf: 2,
        short_rows: 1,
        bad_numbers: 2,
        bad_normals: 0,
    };
    assert_eq!(b.rejects, expected);
    assert_eq!(b.first_reject, Some(Location::LineAt { line: 3, byte: 12 }));
}

#[test]
fn bad_normals_keep_the_point() {
    let s = open_text("a.xyz", "0 0 0 0 0 1\n1 1 1 0 0 0\n2 2 2 nan 0 1\n").expect("open");
    assert_eq!(s.info().layout, "x,y,z,nx,ny,nz");
    let b = read_all(&s, 1 << 20);
    assert_eq!(b.len(), 3);
    assert_eq!(
        b.normal_source,
        vec![
            NormalSource::Measured,
            NormalSource::None,
            NormalSource::None
        ]
    );
    assert_eq!(b.normals[1], [0.0; 3]);
    assert_eq!(b.rejects.bad_normals, 2);
}

#[test]
fn hostile_inputs_error_clearly() {
    let err = open_text("e.xyz", "").err().expect("empty").to_string();
    assert!(
        err.contains("e.xyz") && err.contains("an empty file"),
        "{err}"
    );
    let err = open_text("c.xyz", "# a\n\n// b\n")
        .err()
        .expect("comments")
        .to_string();
    assert!(err.contains("only comments"), "{err}");
    let err = open_text("c.pts", "12\n")
        .err()
        .expect("count only")
        .to_string();
    assert!(err.contains("only comments"), "{err}");
    // A count no file of this size could hold is not reported.
    let s = open_text("big.pts", "99999999999\n1 2 3\n").expect("open");
    assert_eq!(s.info().declared_points, None);
    assert_eq!(read_all(&s, 4096).len(), 1);
    // A 2-million-token first row: detection looks at 65 tokens of it.
    let wide = "1 ".repeat(2_000_000);
    let err = open_text("w.xyz", &wide)
        .err()
        .expect("too wide")
        .to_string();
    assert!(err.contains("more than 64 columns"), "{err}");
    let mut garbage = Vec::new();
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    for _ in 0..100_000 {
        garbage.push(rng.next() as u8);
    }
    let res = XyzSource::from_bytes("g.xyz", garbage, &OpenOptions::default());
    let err = res.err().expect("garbage").to_string();
    assert!(
        err.contains("g.xyz") && err.contains("rows of at least three numbers"),
        "{err}"
    );
}

#[test]
fn huge_lines_are_one_rejected_row() {
    let mut text = String::from("1 2 3\n");
    text.push_str(&"9".repeat(3 << 20));
    text.push_str(" 1\n4 5 6\n");
    text.push_str(&"a".repeat(1 << 20));
    let s = open_text("h.xyz", &text).expect("open");
    let b = read_all(&s, 4096);
    assert_eq!(b.positions, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    // The 3-million-digit number parses (to +inf) and the row is short; the
    // letters are a bad number.
    assert_eq!(
        b.rejects.short_rows + b.rejects.bad_numbers + b.rejects.inf,
        2
    );
    assert_eq!(b.rejects.bad_numbers, 1);
}

/// A valid file exercising every layout feature, `rows` rows.
fn sample_file(rows: usize) -> String {
    let mut rng = XorShift(42);
    let mut s = String::from("# generated\n");
    for k in 0..rows {
        let u = |r: &mut XorShift| (r.next() % 2_000_001) as f64 / 1e6 - 1.0;
        let (nx, ny, nz) = (u(&mut rng), u(&mut rng), u(&mut rng) + 2.0);
        let len = (nx * nx + ny * ny + nz * nz).sqrt();
        let sep = [" ", "\t", ",", " , "][k % 4];
        let end = ["\n", "\r\n", " # c\n", "\n\n"][k % 4];
        s.push_str(&format!(
            "{:.6}{sep}{:.6}{sep}{:.3}{sep}{:.6} {:.6} {:.6}{end}",
            665_187.0 + u(&mut rng),
            5_648_349.0 + u(&mut rng),
            u(&mut rng) * 1e3,
            nx / len,
            ny / len,
            nz / len,
        ));
        if k % 97 == 5 {
            s.push_str("1 2 bad row\n");
        }
    }
    s
}

#[test]
fn span_splitting_does_not_change_the_result() {
    let text = sample_file(3000);
    let s = open_text("s.xyz", &text).expect("open");
    assert_eq!(s.info().layout, "x,y,z,nx,ny,nz");
    let whole = read_direct(&s, usize::MAX / 2);
    assert_eq!(whole.len(), 3000);
    assert_eq!(whole.rejects.bad_numbers, 31);
    for chunk in [1, 7, 64, 1000] {
        let split = read_direct(&s, chunk);
        assert_eq!(split.positions, whole.positions, "chunk {chunk}");
        assert_eq!(split.normals, whole.normals, "chunk {chunk}");
        assert_eq!(split.rejects, whole.rejects, "chunk {chunk}");
        assert_eq!(split.first_reject, whole.first_reject, "chunk {chunk}");
    }
    let piped = read_all(&s, 4096);
    assert_eq!(piped.positions, whole.positions);
    assert_eq!(piped.rejects, whole.rejects);
    assert_eq!(piped.first_reject, whole.first_reject);
}

#[test]
fn spans_know_their_first_line() {
    let s = open_text("l.xyz", "# c\n1 1 1\n2 2 2\nx\n3 3 3\n").expect("open");
    let spans: Vec<ChunkSpan> = s.chunks(1).map(|c| c.expect("span")).collect();
    let lines: Vec<u64> = spans.iter().map(|c| c.first_line).collect();
    // The comment before the data is not part of any span.
    assert_eq!(lines, vec![2, 3, 4, 5]);
    let Batch::Points(b) = s.parse(&spans[2]).expect("parse") else {
        panic!("points expected")
    };
    assert_eq!(b.first_reject, Some(Location::LineAt { line: 4, byte: 16 }));
}

/// Marsaglia's xorshift64: enough randomness for mutations, no dependency.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

#[test]
fn random_mutations_never_panic() {
    let base = sample_file(40).into_bytes();
    let mut rng = XorShift(7);
    let alphabet = b"0123456789.-+eE \t,\r\n#/naif\x00\xff";
    let mut opened = 0;
    for round in 0..3000 {
        let mut bytes = base.clone();
        for _ in 0..1 + rng.next() % 8 {
            let at = (rng.next() as usize) % (bytes.len() + 1);
            match rng.next() % 4 {
                0 if at < bytes.len() => {
                    bytes[at] = alphabet[(rng.next() as usize) % alphabet.len()]
                }
                1 if at < bytes.len() => {
                    let end = (at + (rng.next() as usize) % 64).min(bytes.len());
                    bytes.drain(at..end);
                }
                2 => bytes.insert(at, alphabet[(rng.next() as usize) % alphabet.len()]),
                _ => bytes.truncate(at),
            }
        }
        let name = ["m.xyz", "m.pts"][round % 2];
        let Ok(src) = XyzSource::from_bytes(name, bytes, &OpenOptions::default()) else {
            continue;
        };
        opened += 1;
        let b = read_direct(&src, 1 + (rng.next() as usize) % 300);
        assert!(b.positions.iter().flatten().all(|v| v.is_finite()));
        if b.has_normals() {
            assert_eq!(b.normals.len(), b.len());
            for (n, f) in b.normals.iter().zip(&b.normal_source) {
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                let ok = match f {
                    NormalSource::Measured => (len - 1.0).abs() < 1e-5,
                    _ => len == 0.0,
                };
                assert!(ok, "normal {n:?} flagged {f:?}");
            }
        }
    }
    assert!(
        opened > 1000,
        "most mutations keep a readable file: {opened}"
    );
}

const CLOUDCOMPARE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/scans/points_cloudcompare.xyz"
);

#[test]
fn cloudcompare_export_keeps_f64_positions() {
    let path = Path::new(CLOUDCOMPARE);
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("test data {CLOUDCOMPARE} is missing: {e}"));
    let src = XyzSource::open(path, &OpenOptions::default()).expect("open");
    assert_eq!(src.info().layout, "x,y,z,r,g,b,a");
    assert_eq!(src.color_scale(), ColorScale::Byte);
    let b = read_all(&src, 4096);
    // Independent parse with the standard library.
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|t| t.parse::<f64>().expect("number"))
                .collect()
        })
        .collect();
    assert_eq!(b.len(), rows.len());
    assert_eq!(b.rejects, Rejects::default());
    let (mut min, mut max) = ([f64::MAX; 3], [f64::MIN; 3]);
    for (p, row) in b.positions.iter().zip(&rows) {
        for k in 0..3 {
            // Both parses are correctly rounded, so they agree exactly;
            // the brief's bound of 1e-6 m follows.
            assert_eq!(p[k], row[k]);
            assert!((p[k] - row[k]).abs() <= 1e-6);
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    for (c, row) in b.colors.iter().zip(&rows) {
        let want = [row[3], row[4], row[5], row[6]].map(|v| v as u8);
        assert_eq!(*c, want);
    }
    // Re-centred to f32: off by at most half an f32 ulp of the local
    // coordinate (|d| * 2^-24), plus the f64 rounding of the subtraction and
    // of the way back (2 * |p| * 2^-53).
    let origin = Origin::centre_of(min, max);
    let half_diagonal = 0.5
        * (0..3)
            .map(|k| (max[k] - min[k]).powi(2))
            .sum::<f64>()
            .sqrt();
    for p in &b.positions {
        let back = origin.to_world(origin.to_local(*p));
        for k in 0..3 {
            let d = (p[k] - origin.0[k]).abs();
            let bound = d * 2f64.powi(-24) + 2.0 * p[k].abs() * 2f64.powi(-53);
            assert!(
                (back[k] - p[k]).abs() <= bound,
                "axis {k}: {} > {bound}",
                (back[k] - p[k]).abs()
            );
            // The documented bound: half an ulp at half the box diagonal.
            assert!(bound <= half_diagonal * 2f64.powi(-24) + 1e-8, "{bound}");
        }
    }
}
