//! The fused binary reader (`ScanSource::fixed_points`, decoded by
//! `FixedPoints::decode`) against the generic one (`ScanSource::parse`):
//! the same rows kept and dropped, the same bits, the same reject counts
//! and the same errors, span by span, on the fixtures, the shared files and
//! generated files in both byte orders; and pass 1 through it
//! (`ParallelClusterer::stream`) the same clustering as through parsed
//! batches (`pipeline::run` into `ParallelClusterer::add_points`). The
//! by-column form of the fused reader (`FixedPoints::decode_columns`, the
//! common float layout) is held to the same rows as `decode`.

mod ply_support;

use ivga::pipeline::{self, Config, NoProgress};
use ivga::scan::fixed::COLUMN_ROWS;
use ivga::scan::ply::PlySource;
use ivga::scan::{Batch, ChunkSpan, NormalSource, Rejects, ScanSource};
use ivga::simplify::cluster::{Clustering, ParallelClusterer};
use ply_support::{from_bytes, open, write, Enc, Val, XorShift};

/// One span's points as the clusterer sees them: position bits, the normal
/// when the point has one, the colour when the file has colours.
type Rows = Vec<([u64; 3], Option<[u32; 3]>, Option<[u8; 4]>)>;

fn parsed(src: &dyn ScanSource, span: &ChunkSpan) -> (Rows, Rejects, Option<String>) {
    let Batch::Points(b) = src.parse(span).unwrap() else {
        return (Vec::new(), Rejects::default(), None);
    };
    let rows = (0..b.len())
        .map(|i| {
            let normal = (b.has_normals() && b.normal_source[i] != NormalSource::None)
                .then(|| b.normals[i].map(f32::to_bits));
            let color = b.has_colors().then(|| b.colors[i]);
            (b.positions[i].map(f64::to_bits), normal, color)
        })
        .collect();
    (rows, b.rejects, b.first_reject.map(|l| l.to_string()))
}

fn fused(src: &dyn ScanSource, span: &ChunkSpan) -> Option<(Rows, Rejects, Option<String>)> {
    let records = src.fixed_points(span).unwrap()?;
    let (mut rejects, mut first, mut rows) = (Rejects::default(), None, Vec::new());
    records
        .decode(&mut rejects, &mut first, |q| -> Result<(), ()> {
            rows.push((
                q.position.map(f64::to_bits),
                q.normal.map(|n| n.map(f32::to_bits)),
                q.color,
            ));
            Ok(())
        })
        .unwrap();
    Some((rows, rejects, first.map(|l| l.to_string())))
}

/// The span through `FixedPoints::decode_columns`, in the form of
/// [`fused`] (the columns say "no normal" with a zero one and carry no
/// colours), or `None` when its layout has no columns.
fn columns(src: &dyn ScanSource, span: &ChunkSpan) -> Option<(Rows, Rejects, Option<String>)> {
    let records = src.fixed_points(span).unwrap()?;
    let (mut rejects, mut first, mut rows) = (Rejects::default(), None, Vec::new());
    let columnar = records
        .decode_columns(&mut rejects, &mut first, |c| -> Result<(), ()> {
            assert!(c.len <= COLUMN_ROWS);
            for k in 0..c.len {
                let n = [0, 1, 2].map(|a| c.normal[a][k]);
                rows.push((
                    [0, 1, 2].map(|a| c.position[a][k].to_bits()),
                    (n != [0.0; 3]).then(|| n.map(f32::to_bits)),
                    None,
                ));
            }
            Ok(())
        })
        .unwrap();
    columnar.then(|| (rows, rejects, first.map(|l| l.to_string())))
}

/// Every vertex span of `src` cut at `target` bytes decodes to the same rows
/// both ways, and by columns where its layout has them; returns the points
/// seen and the spans decoded by columns.
fn same_rows_and_columns(src: &dyn ScanSource, target: usize) -> (usize, usize) {
    let (mut points, mut columnar) = (0, 0);
    for span in src.chunks(target) {
        let span = span.unwrap();
        let generic = parsed(src, &span);
        match fused(src, &span) {
            Some(f) => {
                assert_eq!(f, generic, "span {:?}", span.bytes);
                points += f.0.len();
                if let Some(c) = columns(src, &span) {
                    assert_eq!(c, f, "span {:?} by columns", span.bytes);
                    columnar += 1;
                }
            }
            None => assert!(generic.0.is_empty(), "a vertex span with no fused form"),
        }
    }
    (points, columnar)
}

fn same_rows(src: &dyn ScanSource, target: usize) -> usize {
    same_rows_and_columns(src, target).0
}

#[test]
fn fixtures_and_shared_files_decode_the_same_both_ways() {
    let fixtures = [
        "statue-1k-binary-le.ply",
        "statue-1k-binary-be.ply",
        "bas-relief-1k-binary-le.ply",
    ];
    for f in fixtures {
        let p = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/")).join(f);
        let src = PlySource::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        for target in [1, 4096, 1 << 20] {
            assert_eq!(same_rows(&src, target), 1000, "{f}");
        }
    }
    // Colours (fuze: float xyz, uchar rgba; its faces have lists, its
    // vertices none) and positions only.
    for (f, points) in [
        ("ply-edge-cases/fuze.ply", 502),
        ("ply-edge-cases/points_bin.ply", 0),
        ("ply-edge-cases/ply_points_bin.ply", 0),
    ] {
        let src = open(f);
        let n = same_rows(&src, 4096);
        if points > 0 {
            assert_eq!(n, points, "{f}");
        }
        assert_eq!(
            n as u64,
            src.info().declared_points.unwrap_or(0),
            "{f}: every row kept"
        );
    }
}

#[test]
fn text_files_have_no_fused_form() {
    let src = open("ply-edge-cases/ply_points_ascii.ply");
    for span in src.chunks(4096) {
        assert!(src.fixed_points(&span.unwrap()).unwrap().is_none());
    }
}

/// Rows of every kind the reader treats apart: NaN and Inf positions
/// (dropped), zero and non-finite normals (kept, counted bad, no normal),
/// `normal_source` codes 0 (no normal), 1, 2 and a non-code, colours.
fn awkward_rows(n: usize, seed: u64) -> Vec<Vec<Val>> {
    let mut rng = XorShift(seed);
    (0..n)
        .map(|i| {
            let mut x = rng.unit() * 2.0 - 1.0;
            let (mut nx, ny, nz) = (rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() + 0.1);
            match i % 97 {
                3 => x = f64::NAN,
                5 => x = f64::INFINITY,
                7 => nx = f64::NAN,
                _ => {}
            }
            let zero = i % 89 == 11;
            let code = [1u8, 1, 2, 0, 1, 9][i % 6];
            vec![
                Val::F64(x),
                Val::F64(rng.unit() * 2.0 - 1.0),
                Val::F64(rng.unit()),
                Val::F32(if zero { 0.0 } else { nx as f32 }),
                Val::F32(if zero { 0.0 } else { ny as f32 }),
                Val::F32(if zero { 0.0 } else { nz as f32 }),
                Val::U8(code),
                Val::U8((i % 256) as u8),
                Val::U8(7),
                Val::U8(200),
            ]
        })
        .collect()
}

/// Double positions, float normals, a `normal_source` and colours: every
/// field the fused decoder has a special case for.
fn every_property() -> Vec<(&'static str, &'static str)> {
    vec![
        ("double", "x"),
        ("double", "y"),
        ("double", "z"),
        ("float", "nx"),
        ("float", "ny"),
        ("float", "nz"),
        ("uchar", "normal_source"),
        ("uchar", "red"),
        ("uchar", "green"),
        ("uchar", "blue"),
    ]
}

#[test]
fn generated_awkward_rows_decode_the_same_both_ways() {
    let props = every_property();
    for enc in [Enc::Le, Enc::Be] {
        let rows = awkward_rows(5_000, 3);
        let bytes = write(
            enc,
            &["comment ivga origin 1000.5 -20.25 3"],
            &[("vertex", props.clone(), rows)],
        );
        let src = from_bytes(&bytes).unwrap();
        let kept = same_rows(&src, 4096);
        // 5000 rows, 2 of every 97 dropped (NaN, Inf).
        assert_eq!(kept, 5_000 - 2 * 52, "{enc:?}");
        let mut bad = 0;
        for span in src.chunks(4096) {
            bad += fused(&src, &span.unwrap()).unwrap().1.bad_normals;
        }
        assert!(bad > 0, "the file has bad normals");
    }
}

/// The awkward rows in the layout that has columns (little-endian float
/// positions and normals, nothing else), with an origin: the columns keep
/// and drop the same rows, with the same bits, rejects and first drop, as
/// `decode`, at span cuts that end blocks early and mid-block.
#[test]
fn awkward_float_rows_decode_the_same_by_columns() {
    let props: Vec<_> = ["x", "y", "z", "nx", "ny", "nz"]
        .iter()
        .map(|&p| ("float", p))
        .collect();
    let rows: Vec<Vec<Val>> = awkward_rows(5_000, 5)
        .into_iter()
        .map(|r| {
            r[..6]
                .iter()
                .map(|v| match v {
                    Val::F64(x) => Val::F32(*x as f32),
                    v => v.clone(),
                })
                .collect()
        })
        .collect();
    let bytes = write(
        Enc::Le,
        &["comment ivga origin 1000.5 -20.25 3"],
        &[("vertex", props, rows)],
    );
    let src = from_bytes(&bytes).unwrap();
    for target in [1, 4096, 1 << 20] {
        let (kept, columnar) = same_rows_and_columns(&src, target);
        // 5000 rows, 2 of every 97 dropped (NaN, Inf).
        assert_eq!(kept, 5_000 - 2 * 52, "target {target}");
        assert!(columnar > 0, "target {target}: no span decoded by columns");
    }
    let mut rejects = Rejects::default();
    for span in src.chunks(4096) {
        let r = columns(&src, &span.unwrap()).unwrap().1;
        rejects.nan += r.nan;
        rejects.inf += r.inf;
        rejects.bad_normals += r.bad_normals;
    }
    assert_eq!((rejects.nan, rejects.inf), (52, 52));
    // Zero normals every 89 rows, NaN ones every 97, on kept rows.
    assert!(rejects.bad_normals > 50, "{rejects:?}");
}

/// A span that does not hold its records whole is refused by both ways,
/// with the same message.
#[test]
fn a_forged_span_gives_the_same_error_both_ways() {
    let p = std::path::PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-le.ply"
    ));
    let src = PlySource::open(&p).unwrap();
    let mut span = src.chunks(4096).next().unwrap().unwrap();
    span.records += 1;
    let a = src.parse(&span).unwrap_err().to_string();
    let b = src.fixed_points(&span).unwrap_err().to_string();
    assert_eq!(a, b);
    assert!(a.contains("whole vertex records"), "{a}");
}

/// A truncated file is refused when it is opened, before either way reads
/// a record; the error names the bytes declared and those present.
#[test]
fn a_truncated_file_is_refused_at_open() {
    let rows = awkward_rows(100, 1);
    let props = vec![("double", "x"), ("double", "y"), ("double", "z")];
    let rows: Vec<Vec<Val>> = rows.into_iter().map(|r| r[..3].to_vec()).collect();
    let mut bytes = write(Enc::Le, &[], &[("vertex", props, rows)]);
    bytes.truncate(bytes.len() - 5);
    let e = from_bytes(&bytes).err().unwrap().to_string();
    assert!(e.contains("2400 exceeds the limit of 2395"), "{e}");
}

/// A 24-byte-record file of `n` points on a noisy sphere (float xyz and
/// normals, as `ivga generate` writes), with a few NaN rows and zero
/// normals.
fn sphere_file(n: usize) -> Vec<u8> {
    let mut rng = XorShift(17);
    let rows = (0..n)
        .map(|i| {
            let (u, v) = (rng.unit() * std::f64::consts::TAU, rng.unit() * 2.0 - 1.0);
            let s = (1.0 - v * v).sqrt();
            let d = [s * u.cos(), s * u.sin(), v];
            let r = 1.0 + 0.001 * rng.unit();
            let x = if i % 10_007 == 5 { f64::NAN } else { r * d[0] };
            let zero = i % 5_003 == 9;
            let nrm = |c: f64| Val::F32(if zero { 0.0 } else { c as f32 });
            vec![
                Val::F32(x as f32),
                Val::F32((r * d[1]) as f32),
                Val::F32((r * d[2]) as f32),
                nrm(d[0]),
                nrm(d[1]),
                nrm(d[2]),
            ]
        })
        .collect();
    let props = ["x", "y", "z", "nx", "ny", "nz"]
        .iter()
        .map(|&p| ("float", p))
        .collect();
    write(Enc::Le, &[], &[("vertex", props, rows)])
}

fn generic_pass(src: &dyn ScanSource, cfg: &Config, cell: f64, threads: usize) -> Clustering {
    let mut c = ParallelClusterer::new(cell, None, threads).unwrap();
    pipeline::run(src, cfg, &NoProgress, |_, b| match b {
        Batch::Points(p) => c.add_points(&p),
        Batch::Faces(_) => Ok(()),
    })
    .unwrap();
    c.finish().unwrap()
}

fn fused_pass(src: &dyn ScanSource, cfg: &Config, cell: f64, threads: usize) -> Clustering {
    let mut c = ParallelClusterer::new(cell, None, threads).unwrap();
    c.stream(src, cfg, &NoProgress).unwrap();
    c.finish().unwrap()
}

/// Pass 1 through the fused reader is the generic pass 1, bit for bit:
/// every cell sees the same points in the same order either way. 1.1M
/// points: more than the 2^20 that trigger a flush, so regions flush while
/// spans still arrive.
#[test]
fn fused_pass_one_is_the_generic_one() {
    let src = from_bytes(&sphere_file(1_100_000)).unwrap();
    let cfg = Config {
        chunk_bytes: 256 << 10,
        window: 4,
    };
    let a = generic_pass(&src, &cfg, 0.01, 2);
    let b = fused_pass(&src, &cfg, 0.01, 2);
    assert!(a.stats.cells > 10_000, "{:?}", a.stats);
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.keys, b.keys);
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.normals, b.normals);
    assert_eq!(a.counts, b.counts);
    // 110 NaN rows dropped; 220 zero normals, one of them (row 40,033)
    // on a NaN row, so 219 kept points without a normal.
    assert_eq!(a.stats.points, 1_100_000 - 110);
    assert_eq!(a.stats.points_with_normals, 1_100_000 - 110 - 219);
}

/// The fixtures and a coloured file give the same clustering either way,
/// colours included, on any thread count.
#[test]
fn fused_pass_one_on_fixtures_and_colours() {
    let cfg = Config {
        chunk_bytes: 4096,
        window: 3,
    };
    let p = std::path::PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/statue-1k-binary-be.ply"
    ));
    let statue = PlySource::open(&p).unwrap();
    let props = every_property();
    let coloured = from_bytes(&write(
        Enc::Le,
        &[],
        &[("vertex", props, awkward_rows(20_000, 8))],
    ))
    .unwrap();
    for (src, cell) in [(&statue, 0.05), (&coloured, 0.1)] {
        let a = generic_pass(src, &cfg, cell, 1);
        for threads in [1, 3] {
            let b = fused_pass(src, &cfg, cell, threads);
            assert_eq!(a.stats, b.stats);
            assert_eq!(a.keys, b.keys);
            assert_eq!(a.positions, b.positions);
            assert_eq!(a.normals, b.normals);
            assert_eq!(a.colors, b.colors);
            assert_eq!(a.counts, b.counts);
        }
    }
}

/// A point beyond the grid's key range stops both passes with the same
/// error.
#[test]
fn a_point_off_the_grid_gives_the_same_error_both_ways() {
    // Doubles (decoded row by row) and floats (by columns).
    for (ty, enc) in [("double", Enc::Be), ("float", Enc::Le)] {
        let props = vec![(ty, "x"), (ty, "y"), (ty, "z")];
        let val = |x: f64| {
            if ty == "float" {
                Val::F32(x as f32)
            } else {
                Val::F64(x)
            }
        };
        let mut rows: Vec<Vec<Val>> = (0..3000)
            .map(|i| vec![val(i as f64 * 1e-3), val(0.0), val(0.0)])
            .collect();
        rows[2500][0] = val(1e9);
        let src = from_bytes(&write(enc, &[], &[("vertex", props, rows)])).unwrap();
        let cfg = Config {
            chunk_bytes: 4096,
            window: 3,
        };
        let mut a = ParallelClusterer::new(0.01, None, 2).unwrap();
        let ea = pipeline::run(&src, &cfg, &NoProgress, |_, b| match b {
            Batch::Points(p) => a.add_points(&p),
            Batch::Faces(_) => Ok(()),
        })
        .unwrap_err()
        .to_string();
        let mut b = ParallelClusterer::new(0.01, None, 2).unwrap();
        let eb = b.stream(&src, &cfg, &NoProgress).unwrap_err().to_string();
        assert_eq!(ea, eb, "{ty}");
        assert!(ea.contains("cells from the grid origin"), "{ea}");
    }
}
