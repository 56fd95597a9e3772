//! `ivga::scan::convert` end to end: generated scans in every encoding
//! converted and read back through the real readers, atomic failure, no
//! clobbering, face index mapping.

use std::path::{Path, PathBuf};

use ivga::error::{Error, Location, Result};
use ivga::pipeline::{self, Config, NoProgress};
use ivga::scan::convert::{convert, convert_sources, ConvertOptions, ConvertProgress};
use ivga::scan::write::{
    Counts, PlyEncoding, PlyLayout, PlyWriter, ScanWriter, XyzLayout, XyzPrecision, XyzWriter,
};
use ivga::scan::{
    Batch, ChunkSpan, Encoding, FaceBatch, PointBatch, Rejects, ScanInfo, ScanSource,
};
use ivga::synth::{write_scan, Generator, Noise, Options, Sampling, ShapeKind, WritePlan};

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"))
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

fn generator() -> Generator {
    let noise = Noise {
        sigma_normal: 1e-3,
        sigma_tangent: 2e-4,
        normal_angle: 0.0,
    };
    Generator::new(Options {
        shape: ShapeKind::Statue,
        seed: 9,
        noise,
        sampling: Sampling::UNIFORM,
    })
    .unwrap()
}

/// Writes `n` samples of [`generator`] to `path` in `format`.
fn generate(path: &Path, format: &str, n: u64, colors: bool) {
    let writer = if format == "xyz" {
        let layout = XyzLayout {
            normals: true,
            colors,
            precision: XyzPrecision::RoundTrip,
        };
        ScanWriter::Xyz(XyzWriter::create(path, layout, false).unwrap())
    } else {
        let encoding = match format {
            "ascii" => PlyEncoding::Ascii,
            "be" => PlyEncoding::BinaryBigEndian,
            _ => PlyEncoding::BinaryLittleEndian,
        };
        let layout = PlyLayout {
            normals: true,
            colors,
            ..PlyLayout::positions_only(encoding)
        };
        let counts = Counts {
            vertices: Some(n),
            faces: None,
        };
        ScanWriter::Ply(PlyWriter::create(path, layout, counts, false).unwrap())
    };
    let plan = WritePlan {
        points: n,
        normals: true,
        colors,
        chunk_points: 777,
        window: 3,
    };
    write_scan(&generator(), &plan, writer, &mut |_, _| ()).unwrap();
}

/// Every point of a file, through the real reader and the pipeline, with
/// a small span size so that several spans are exercised.
fn read_all(path: &Path) -> (ScanInfo, PointBatch, Vec<[u32; 3]>) {
    let src = ivga::scan::open(path, &Default::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut all = PointBatch::default();
    let mut tris = Vec::new();
    let cfg = Config {
        chunk_bytes: 4096,
        window: 4,
    };
    pipeline::run(src.as_ref(), &cfg, &NoProgress, |_, b| {
        match b {
            Batch::Points(p) => {
                all.positions.extend(p.positions);
                all.normals.extend(p.normals);
                all.normal_source.extend(p.normal_source);
                all.colors.extend(p.colors);
                all.rejects.add(&p.rejects);
            }
            Batch::Faces(f) => tris.extend(f.triangles),
        }
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    (src.info().clone(), all, tris)
}

/// Generated files in the four encodings, converted together, read back
/// equal to the generator's own samples: positions bit for bit (binary
/// doubles and shortest round-trip text both preserve f64), normals to
/// within the readers' renormalisation of an f32 unit vector (a few ulps,
/// `4 x 2^-24` per component), colours exactly.
#[test]
fn generated_scans_round_trip_through_convert() {
    let dir = tempdir();
    let n = 2000u64;
    let formats = ["le", "be", "ascii", "xyz"];
    let inputs: Vec<PathBuf> = formats
        .iter()
        .map(|f| {
            let p = dir.path().join(format!(
                "in-{f}.{}",
                if *f == "xyz" { "xyz" } else { "ply" }
            ));
            generate(&p, f, n, *f != "xyz");
            p
        })
        .collect();
    let out = dir.path().join("out.ply");
    let report = convert(
        &inputs,
        &out,
        &ConvertOptions::default(),
        &ConvertProgress::default(),
    )
    .unwrap();
    assert_eq!(report.points, 4 * n);
    assert!(report.normals && report.colors);
    let (info, back, tris) = read_all(&out);
    assert_eq!(info.encoding, Encoding::PlyBinaryLittleEndian);
    assert!(tris.is_empty());
    let expected = generator().batch(0..n, true, true);
    assert_eq!(back.len() as u64, 4 * n);
    for (k, format) in formats.iter().enumerate() {
        let part = k * n as usize..(k + 1) * n as usize;
        assert!(
            back.positions[part.clone()] == expected.positions[..],
            "input {}: positions differ",
            format
        );
        for (i, (m, e)) in back.normals[part.clone()]
            .iter()
            .zip(&expected.normals)
            .enumerate()
        {
            let err = (0..3).map(|a| (m[a] - e[a]).abs()).fold(0f32, f32::max);
            assert!(
                err <= 4.0 * f32::EPSILON / 2.0,
                "input {} row {i}: {m:?} vs {e:?}",
                format
            );
        }
        if *format == "xyz" {
            // No colours in this input: the documented default.
            assert!(back.colors[part]
                .iter()
                .all(|c| *c == ivga::scan::write::DEFAULT_COLOR));
        } else {
            assert!(
                back.colors[part] == expected.colors[..],
                "input {}: colours differ",
                format
            );
        }
    }
    assert_eq!(names(dir.path()).len(), 5, "{:?}", names(dir.path()));
}

/// The read-back bound of a `float` position written relative to `o`:
/// `(p - o)` rounded to f64 then to f32 is within `d x (2^-24 + 2^-53)` of
/// `p - o` (`d = |p - o|`), and the reader's f64 sum `local + o` adds half
/// an ulp of the result, at most `(|p| + error) x 2^-53`; twice that covers
/// both f64 terms.
fn f32_bound(p: f64, o: f64) -> f64 {
    let d = (p - o).abs();
    d * f64::powi(2.0, -24) + (d + p.abs()) * f64::powi(2.0, -52)
}

/// `--f32`: positions relative to the bounding-box centre, rounded once,
/// and the reader adds the recorded origin back: what comes back is the
/// absolute input within [`f32_bound`] (the [`ivga::scan::Origin`] bound).
#[test]
fn f32_output_reads_back_absolute_within_the_origin_bound() {
    let dir = tempdir();
    let input = dir.path().join("in.ply");
    generate(&input, "le", 3000, false);
    let out = dir.path().join("f32.ply");
    let opts = ConvertOptions {
        f32_positions: true,
        ..ConvertOptions::default()
    };
    let report = convert(&[input], &out, &opts, &ConvertProgress::default()).unwrap();
    let origin = ivga::scan::Origin(report.origin.unwrap());
    let (info, back, _) = read_all(&out);
    let line = format!(
        "ivga origin {:?} {:?} {:?}",
        origin.0[0], origin.0[1], origin.0[2]
    );
    assert!(
        info.comments.iter().any(|c| c.contains(&line)),
        "{:?}",
        info.comments
    );
    let expected = generator().batch(0..3000, true, false);
    assert_eq!(back.len(), expected.len());
    for (got, p) in back.positions.iter().zip(&expected.positions) {
        for a in 0..3 {
            assert!(
                (got[a] - p[a]).abs() <= f32_bound(p[a], origin.0[a]),
                "{got:?} vs {p:?}"
            );
        }
    }
}

/// A site in map coordinates (UTM metres, where an f32 ulp is 0.5 m): after
/// `--f32` the reader returns absolute positions within [`f32_bound`] of
/// the input, i.e. micrometres over a 20 m extent, which only holds if the
/// origin was added back.
#[test]
fn f32_output_far_from_zero_reads_back_absolute() {
    let dir = tempdir();
    let n = 3000usize;
    let corner = [452_123.25, 5_411_987.5, 312.125];
    let batch = PointBatch {
        positions: (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                [
                    corner[0] + 20.0 * t,
                    corner[1] + 7.0 * (31.0 * t).sin(),
                    corner[2] + 0.1 * i as f64 % 3.0,
                ]
            })
            .collect(),
        ..PointBatch::default()
    };
    let input = Mock::new("utm.ply", vec![Some(Batch::Points(batch.clone()))], false);
    let out = dir.path().join("utm-f32.ply");
    let opts = ConvertOptions {
        f32_positions: true,
        ..ConvertOptions::default()
    };
    let report = convert_sources(&[&input], &out, &opts, &ConvertProgress::default()).unwrap();
    let origin = report.origin.unwrap();
    let (info, back, _) = read_all(&out);
    assert!(
        info.comments
            .iter()
            .any(|c| c.starts_with("ivga: positions are stored relative to origin")),
        "{:?}",
        info.comments
    );
    assert_eq!(back.len(), n);
    let mut worst = 0f64;
    for (got, p) in back.positions.iter().zip(&batch.positions) {
        for a in 0..3 {
            let err = (got[a] - p[a]).abs();
            assert!(err <= f32_bound(p[a], origin[a]), "{got:?} vs {p:?}");
            worst = worst.max(err);
        }
    }
    // Half the 20 m extent x 2^-24 (0.6 um) plus the f64 terms (< 2 nm).
    assert!(worst < 1e-6, "worst error {worst} m");
}

/// The `normal_source` property written by convert carries each point's
/// flag back: measured and estimated normals keep their flag and value
/// (within the reader's renormalisation, `4 x 2^-24` per component), and a
/// point without a normal reads back as having none, without being counted
/// as a bad normal; in both position encodings.
#[test]
fn normal_source_flags_survive_a_convert_round_trip() {
    use ivga::scan::NormalSource;
    let dir = tempdir();
    let n = 999usize;
    let kinds = [
        NormalSource::Measured,
        NormalSource::Estimated,
        NormalSource::None,
    ];
    let mut batch = PointBatch::default();
    for i in 0..n {
        let t = i as f32 * 0.01;
        let s = kinds[i % 3];
        batch.positions.push([i as f64, 0.5 * i as f64, 2.0]);
        batch.normal_source.push(s);
        batch.normals.push(if s == NormalSource::None {
            [0.0; 3]
        } else {
            [0.6 * t.cos(), 0.6 * t.sin(), 0.8]
        });
    }
    for f32_positions in [false, true] {
        let mut input = Mock::new("flags.ply", vec![Some(Batch::Points(batch.clone()))], false);
        input.info.has_normals = true;
        let out = dir.path().join(format!("flags-{f32_positions}.ply"));
        let opts = ConvertOptions {
            f32_positions,
            ..ConvertOptions::default()
        };
        convert_sources(&[&input], &out, &opts, &ConvertProgress::default()).unwrap();
        let (info, back, _) = read_all(&out);
        assert!(
            info.comments
                .iter()
                .any(|c| c.starts_with("ivga: normal flags read from property normal_source")),
            "{:?}",
            info.comments
        );
        assert_eq!(back.normal_source, batch.normal_source);
        assert_eq!(back.rejects.bad_normals, 0);
        for (i, (m, e)) in back.normals.iter().zip(&batch.normals).enumerate() {
            let err = (0..3).map(|a| (m[a] - e[a]).abs()).fold(0f32, f32::max);
            assert!(err <= 4.0 * f32::EPSILON / 2.0, "row {i}: {m:?} vs {e:?}");
        }
    }
}

#[test]
fn existing_output_is_not_overwritten_without_force() {
    let dir = tempdir();
    let input = dir.path().join("in.ply");
    generate(&input, "le", 100, false);
    let out = dir.path().join("out.ply");
    std::fs::write(&out, b"keep me").unwrap();
    let e = convert(
        std::slice::from_ref(&input),
        &out,
        &ConvertOptions::default(),
        &ConvertProgress::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("--force"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), b"keep me");
    let force = ConvertOptions {
        overwrite: true,
        ..ConvertOptions::default()
    };
    convert(&[input], &out, &force, &ConvertProgress::default()).unwrap();
    assert!(std::fs::read(&out).unwrap().starts_with(b"ply\n"));
    assert_eq!(names(dir.path()), ["in.ply", "out.ply"]);
}

/// The binary refuses too: exit code 1, and the message names the flag.
#[test]
fn cli_refuses_to_overwrite_and_exits_1() {
    let dir = tempdir();
    let input = dir.path().join("in.ply");
    generate(&input, "le", 100, false);
    let out = dir.path().join("out.ply");
    std::fs::write(&out, b"keep me").unwrap();
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
        .arg("convert")
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("already exists") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"keep me");
}

/// A source of prepared batches; `None` is a parse error at that span.
struct Mock {
    info: ScanInfo,
    batches: Vec<Option<Batch>>,
}

impl Mock {
    fn new(name: &str, batches: Vec<Option<Batch>>, faces: bool) -> Mock {
        let points: u64 = batches
            .iter()
            .map(|b| match b {
                Some(Batch::Points(p)) => p.len() as u64 + p.rejects.rows_dropped(),
                _ => 0,
            })
            .sum();
        Mock {
            info: ScanInfo {
                path: PathBuf::from(name),
                encoding: Encoding::PlyBinaryLittleEndian,
                file_bytes: 1000,
                elements: Vec::new(),
                declared_points: Some(points),
                declared_faces: faces.then_some(1),
                has_normals: false,
                has_colors: false,
                layout: "x,y,z".into(),
                comments: Vec::new(),
                members: Vec::new(),
            },
            batches,
        }
    }
}

impl ScanSource for Mock {
    fn info(&self) -> &ScanInfo {
        &self.info
    }
    fn chunks(&self, _: usize) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
        Box::new((0..self.batches.len() as u64).map(|i| {
            Ok(ChunkSpan {
                member: 0,
                element: 0,
                first_record: i,
                records: 1,
                bytes: i * 10..(i + 1) * 10,
                first_line: 0,
            })
        }))
    }
    fn parse(&self, span: &ChunkSpan) -> Result<Batch> {
        match self.batches.get(span.first_record as usize) {
            Some(Some(b)) => Ok(b.clone()),
            _ => Err(Error::parse(
                &self.info.path,
                Location::Byte(span.bytes.start),
                "a record",
                "garbage",
            )),
        }
    }
    fn release(&self, _: usize, _: u64) {}
}

fn points(first_row: u64, n: usize, dropped: u64) -> Option<Batch> {
    Some(Batch::Points(PointBatch {
        first_row,
        positions: (0..n)
            .map(|i| [first_row as f64 + i as f64, 0.0, 0.0])
            .collect(),
        rejects: Rejects {
            nan: dropped,
            ..Rejects::default()
        },
        ..PointBatch::default()
    }))
}

fn faces(triangles: Vec<[u32; 3]>) -> Option<Batch> {
    Some(Batch::Faces(FaceBatch {
        triangles,
        ..FaceBatch::default()
    }))
}

/// A source that fails after several batches were written: the error comes
/// back, and neither the output nor a temporary file exists.
#[test]
fn failing_input_mid_stream_leaves_no_file() {
    let dir = tempdir();
    let out = dir.path().join("never.ply");
    let batches = (0..50)
        .map(|i| {
            if i == 40 {
                None
            } else {
                points(i * 1000, 1000, 0)
            }
        })
        .collect();
    let bad = Mock::new("bad.ply", batches, false);
    let cfg = ConvertOptions {
        pipeline: Config {
            chunk_bytes: 4096,
            window: 2,
        },
        ..ConvertOptions::default()
    };
    let e = convert_sources(&[&bad], &out, &cfg, &ConvertProgress::default()).unwrap_err();
    assert!(
        e.to_string().contains("bad.ply") && e.to_string().contains("byte 400"),
        "{e}"
    );
    assert!(
        names(dir.path()).is_empty(),
        "left behind: {:?}",
        names(dir.path())
    );
}

/// Faces of two inputs: the second's indices move past the first's
/// vertices; with rows dropped, indices are shifted past the drop, and a
/// face using a row of a batch with drops is dropped and counted.
#[test]
fn face_indices_follow_offsets_and_dropped_rows() {
    let dir = tempdir();
    let out = dir.path().join("faces.ply");
    let a = Mock::new(
        "a.ply",
        vec![points(0, 4, 0), faces(vec![[0, 1, 2], [1, 2, 3]])],
        true,
    );
    // Rows 0..3 exact, rows 3..6 with one drop (2 kept), rows 6..9 exact.
    let b = Mock::new(
        "b.ply",
        vec![
            points(0, 3, 0),
            points(3, 2, 1),
            points(6, 3, 0),
            faces(vec![[0, 1, 2], [6, 7, 8], [2, 3, 6]]),
        ],
        true,
    );
    let report = convert_sources(
        &[&a, &b],
        &out,
        &ConvertOptions::default(),
        &ConvertProgress::default(),
    )
    .unwrap();
    assert_eq!(
        (report.points, report.triangles, report.dropped_faces),
        (12, 4, 1)
    );
    assert_eq!(report.rejects.nan, 1);
    let (_, back, tris) = read_all(&out);
    assert_eq!(back.len(), 12);
    // b's rows 6, 7, 8 are its output vertices 5, 6, 7, after a's 4.
    assert_eq!(tris, [[0, 1, 2], [1, 2, 3], [4, 5, 6], [9, 10, 11]]);
    assert_eq!(back.positions[9][0], 6.0);
    assert!(
        back.normal_source
            .iter()
            .all(|s| *s == ivga::scan::NormalSource::None)
            || back.normal_source.is_empty()
    );
}
