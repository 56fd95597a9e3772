//! Tests of `.conf` sets: line syntax and errors, transforms on synthetic
//! members, and the alignment of the real bunny range scans.

use super::*;
use crate::geom::nearest::PointGrid;
use crate::pipeline::{self, Config, NoProgress};
use crate::scan::{NormalSource, PointBatch};

fn parse(text: &str) -> Result<ConfFile> {
    ConfFile::parse(Path::new("t.conf"), text.as_bytes())
}

fn err_of(text: &str) -> String {
    parse(text).expect_err("an error").to_string()
}

#[test]
fn accepts_camera_comments_blank_lines_and_both_mesh_keywords() {
    let text = "# set\r\ncamera 0 0 1 0 0 0 1\r\n\r\nbmesh a.xyz 1 2 3 0 0 0 1 # first\r\nmesh b.xyz 0 0 0 0 0 0.7071068 0.7071068\r\n";
    let conf = parse(text).expect("valid");
    assert_eq!(conf.entries.len(), 2);
    assert_eq!(conf.entries[0].file, "a.xyz");
    assert_eq!(conf.entries[0].line, 4);
    assert_eq!(conf.entries[0].translation, [1.0, 2.0, 3.0]);
    assert_eq!(conf.entries[1].line, 5);
    let q = conf.entries[1].quaternion;
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-15, "renormalised: {norm}");
    assert!(conf.comments.iter().any(|c| c.starts_with("camera")));
}

#[test]
fn bad_lines_are_errors_with_their_line() {
    let e = err_of("bmesh a.ply 0 0 0 0 0 1\n");
    assert!(
        e.contains("line 1") && e.contains("9 tokens") && e.contains("8 tokens"),
        "{e}"
    );
    let e = err_of("# c\nbmesh a.ply 0 0 zero 0 0 0 1\n");
    assert!(
        e.contains("line 2") && e.contains("tz") && e.contains("zero"),
        "{e}"
    );
    let e = err_of("bmesh a.ply 0 0 0 0 0 0 1\nbmesh b.ply 0 0 0 0 0 0 0\n");
    assert!(e.contains("line 2") && e.contains("non-zero"), "{e}");
    let e = err_of("bmesh a.ply 0 0 0 0 0 0 1.01\n");
    assert!(
        e.contains("line 1") && e.contains("unit rotation quaternion") && e.contains("norm 1.01"),
        "{e}"
    );
    let e = err_of("bmesh a.ply nan 0 0 0 0 0 1\n");
    assert!(e.contains("finite number for tx"), "{e}");
    let e = err_of("scan a.ply 0 0 0 0 0 0 1\n");
    assert!(
        e.contains("line 1") && e.contains("camera, bmesh or mesh"),
        "{e}"
    );
    let e = err_of("# nothing\ncamera 0 0 0 0 0 0 1\n");
    assert!(e.contains("at least one bmesh"), "{e}");
    let e = ConfFile::parse(Path::new("t.conf"), b"bmesh \xff.ply 0 0 0 0 0 0 1\n")
        .expect_err("not UTF-8")
        .to_string();
    assert!(e.contains("UTF-8") && e.contains("\\xff"), "{e}");
}

#[test]
fn quaternion_within_tolerance_is_renormalised() {
    let conf = parse("bmesh a.ply 0 0 0 0 0 0 1.0009\n").expect("within 1e-3");
    assert_eq!(conf.entries[0].quaternion, [0.0, 0.0, 0.0, 1.0]);
}

/// Largest deviation of `R^T R` from the identity.
fn orthonormality_error(r: &[[f64; 3]; 3]) -> f64 {
    let mut worst = 0f64;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            worst = worst.max((dot - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    worst
}

#[test]
fn conventions_are_eight_distinct_rigid_motions() {
    let q = [0.1, -0.3, 0.2, 0.9].map(|x: f64| x / (0.01f64 + 0.09 + 0.04 + 0.81).sqrt());
    let t = [1.0, 2.0, 3.0];
    let all = Convention::all();
    assert!(all.contains(&Convention::STANFORD));
    let motions: Vec<Rigid> = all.iter().map(|&c| Rigid::from_conf(t, q, c)).collect();
    for (k, m) in motions.iter().enumerate() {
        assert!(orthonormality_error(&m.rotation) < 1e-15);
        for other in &motions[..k] {
            assert_ne!(m, other);
        }
    }
    // The brief's two readings: p' = R p + t and its inverse R^T (p - t).
    let fwd = Rigid::from_conf(
        t,
        q,
        Convention {
            scalar_last: true,
            inverse: false,
            translate_after: true,
        },
    );
    let inv = Rigid::from_conf(
        t,
        q,
        Convention {
            scalar_last: true,
            inverse: true,
            translate_after: false,
        },
    );
    let p = [0.3, -0.7, 2.5];
    let round = inv.apply(fwd.apply(p));
    for k in 0..3 {
        assert!((round[k] - p[k]).abs() < 1e-14);
    }
}

/// Every point of `src` through the pipeline, with the member of each.
fn read_set(src: &dyn ScanSource, chunk: usize) -> (PointBatch, Vec<usize>) {
    let cfg = Config {
        chunk_bytes: chunk,
        window: 4,
    };
    let mut all = PointBatch::default();
    let mut member = Vec::new();
    pipeline::run(src, &cfg, &NoProgress, |span, batch| {
        if let Batch::Points(b) = batch {
            member.extend(std::iter::repeat_n(span.member, b.len()));
            all.positions.extend(b.positions);
            all.normals.extend(b.normals);
            all.normal_source.extend(b.normal_source);
            all.rejects.add(&b.rejects);
        }
        Ok(())
    })
    .expect("pipeline run");
    (all, member)
}

/// A member scan: `world` points and normals moved by the inverse of
/// `motion`, written as an xyz+normal file, so that the set maps them back.
fn write_member(dir: &Path, name: &str, world: &[([f64; 3], [f64; 3])], motion: &Rigid) {
    let rt = transpose(motion.rotation);
    let mut text = String::new();
    for (p, n) in world {
        let d = [
            p[0] - motion.translation[0],
            p[1] - motion.translation[1],
            p[2] - motion.translation[2],
        ];
        let l = mul(&rt, d);
        let ln = mul(&rt, *n);
        text.push_str(&format!(
            "{:e} {:e} {:e} {:e} {:e} {:e}\n",
            l[0], l[1], l[2], ln[0], ln[1], ln[2]
        ));
    }
    std::fs::write(dir.join(name), text).expect("write member");
}

#[test]
fn members_are_moved_into_the_common_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Points on a unit sphere about (10, -5, 2), normals outward.
    let world: Vec<([f64; 3], [f64; 3])> = (0..400)
        .map(|k| {
            let z = -1.0 + (2 * k + 1) as f64 / 400.0;
            let phi = k as f64 * 2.399_963_229_728_653; // golden angle
            let r = (1.0 - z * z).sqrt();
            let n = [r * phi.cos(), r * phi.sin(), z];
            ([10.0 + n[0], -5.0 + n[1], 2.0 + n[2]], n)
        })
        .collect();
    let (a, b) = world.split_at(200);
    let qb = [0.2, -0.4, 0.1, 0.8].map(|x: f64| x / (0.04f64 + 0.16 + 0.01 + 0.64).sqrt());
    let tb = [0.5, -1.5, 3.0];
    let motion_b = Rigid::from_conf(tb, qb, Convention::STANFORD);
    write_member(dir.path(), "a.xyz", a, &Rigid::IDENTITY);
    write_member(dir.path(), "b.xyz", b, &motion_b);
    let conf = format!(
        "camera 0 0 5 0 0 0 1\nbmesh a.xyz 0 0 0 0 0 0 1\nbmesh b.xyz {} {} {} {} {} {} {}\n",
        tb[0], tb[1], tb[2], qb[0], qb[1], qb[2], qb[3]
    );
    let path = dir.path().join("set.conf");
    std::fs::write(&path, conf).expect("write conf");
    let set = crate::scan::open(&path, &OpenOptions::default()).expect("open set");
    let info = set.info();
    assert_eq!(info.encoding, Encoding::RegisteredSet);
    assert_eq!(info.members.len(), 2);
    assert_eq!(info.layout, "x,y,z,nx,ny,nz");
    assert!(info.has_normals);
    let (got, member) = read_set(set.as_ref(), 4096);
    assert_eq!(got.len(), world.len());
    assert_eq!(member, [vec![0; 200], vec![1; 200]].concat());
    // `{:e}` prints the shortest round-trip digits, so the only error is
    // the f64 rounding of two rigid motions on coordinates of size ~10:
    // a few ulps, far below 1e-12.
    for ((p, n), (w, wn)) in got.positions.iter().zip(&got.normals).zip(&world) {
        for k in 0..3 {
            assert!((p[k] - w[k]).abs() < 1e-12, "{p:?} vs {w:?}");
            assert!((n[k] as f64 - wn[k]).abs() < 1e-6, "{n:?} vs {wn:?}");
        }
    }
    assert!(got
        .normal_source
        .iter()
        .all(|&s| s == NormalSource::Measured));
}

#[test]
fn missing_and_nested_members_name_the_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("a.xyz"), "0 0 0\n").expect("write");
    let path = dir.path().join("m.conf");
    std::fs::write(
        &path,
        "bmesh a.xyz 0 0 0 0 0 0 1\nbmesh gone.ply 0 0 0 0 0 0 1\n",
    )
    .expect("write");
    let e = ConfSet::open(&path, &OpenOptions::default())
        .err()
        .expect("missing")
        .to_string();
    assert!(
        e.contains("m.conf")
            && e.contains("line 2")
            && e.contains("gone.ply")
            && e.contains("does not exist"),
        "{e}"
    );
    std::fs::write(&path, "bmesh m.conf 0 0 0 0 0 0 1\n").expect("write");
    let e = ConfSet::open(&path, &OpenOptions::default())
        .err()
        .expect("nested")
        .to_string();
    assert!(e.contains("itself a .conf"), "{e}");
}

const BUNNY_CONF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/scans/bunny-range/bun.conf"
);

/// Every position of one scan file, as read.
fn read_positions(path: &Path) -> Vec<[f64; 3]> {
    let src = crate::scan::open(path, &OpenOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    read_set(src.as_ref(), 1 << 20).0.positions
}

/// The median distance from each point to its nearest other point.
fn median_spacing(points: &[[f64; 3]]) -> f64 {
    let (lo, hi) = bounds(points);
    let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    // Surface samples: n points over an area of about diag^2 are about
    // diag / sqrt(n) apart; search up to four times that.
    let guess = diag / (points.len().max(1) as f64).sqrt();
    let grid = PointGrid::new(points, guess);
    let mut d: Vec<f64> = (0..points.len())
        .step_by(7)
        .filter_map(|k| grid.nearest(points[k], 4.0 * guess, Some(k)).map(|h| h.1))
        .collect();
    median(&mut d)
}

fn bounds(points: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

fn median(v: &mut [f64]) -> f64 {
    quantile(v, 0.5)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// Scan-to-scan distances of a set of aligned scans.
struct Residual {
    /// Distances to the nearest point of another scan, over the overlap.
    overlap: Vec<f64>,
    /// Points tested.
    tested: usize,
    /// Mean over all tested points of min(distance, cap): a score that
    /// also punishes losing the overlap.
    capped_mean: f64,
}

/// For every ordered pair of scans (A, B) and every `stride`-th point of A:
/// the distance to the nearest point of B, if within `cap`.
fn residual(scans: &[Vec<[f64; 3]>], cap: f64, stride: usize) -> Residual {
    let grids: Vec<PointGrid> = scans.iter().map(|s| PointGrid::new(s, cap)).collect();
    let mut overlap = Vec::new();
    let mut tested = 0;
    let mut capped = 0.0;
    for (a, pts) in scans.iter().enumerate() {
        for (b, grid) in grids.iter().enumerate().filter(|(b, _)| *b != a) {
            let _ = b;
            for p in pts.iter().step_by(stride) {
                tested += 1;
                match grid.nearest(*p, cap, None) {
                    Some((_, d)) => {
                        overlap.push(d);
                        capped += d;
                    }
                    None => capped += cap,
                }
            }
        }
    }
    Residual {
        capped_mean: capped / tested.max(1) as f64,
        overlap,
        tested,
    }
}

/// The real bunny scans: the convention in use must be the best of the
/// eight, and its residual below the point spacing.
///
/// Rule: the spacing `s` is the median nearest-neighbour distance within
/// each scan (median over scans). For each ordered pair of scans, a point
/// of one is in the overlap when the nearest point of the other is within
/// `3 s`; the residual is that distance, over the overlap. Conventions are
/// ranked by the mean of `min(d, 3 s)` over all points, which also counts
/// the overlap a wrong convention loses.
///
/// Bound: two exact samplings of the same surface, each with spacing `s`,
/// put a point of one at most `s / sqrt(2)` (square grid) and on average
/// about `0.38 s` from the nearest point of the other; a misalignment adds
/// to that. A mean residual below `s` therefore means the scans agree to
/// within the sampling, while a wrong rotation of even a few degrees moves
/// points by `0.05 m x 0.05 rad = 2.5 mm`, several times `s`.
#[test]
fn bunny_alignment() {
    let conf_path = Path::new(BUNNY_CONF);
    assert!(conf_path.is_file(), "test data {BUNNY_CONF} is missing");
    let conf = ConfFile::parse(conf_path, &std::fs::read(conf_path).expect("read bun.conf"))
        .expect("parse");
    let dir = conf_path.parent().expect("conf has a directory");
    let raw: Vec<Vec<[f64; 3]>> = conf
        .entries
        .iter()
        .map(|e| read_positions(&dir.join(&e.file)))
        .collect();
    assert_eq!(raw.len(), 3);
    let mut spacings: Vec<f64> = raw.iter().map(|s| median_spacing(s)).collect();
    let s = median(&mut spacings);
    let cap = 3.0 * s;

    let moved = |conv: Convention| -> Vec<Vec<[f64; 3]>> {
        conf.entries
            .iter()
            .zip(&raw)
            .map(|(e, pts)| {
                let m = Rigid::from_conf(e.translation, e.quaternion, conv);
                pts.iter().map(|p| m.apply(*p)).collect()
            })
            .collect()
    };
    let mut scores: Vec<(Convention, f64, f64)> = Convention::all()
        .iter()
        .map(|&c| {
            let r = residual(&moved(c), cap, 5);
            (
                c,
                r.capped_mean,
                r.overlap.len() as f64 / r.tested.max(1) as f64,
            )
        })
        .collect();
    scores.sort_by(|a, b| a.1.total_cmp(&b.1));
    for (c, score, frac) in &scores {
        println!(
            "{c:?}: mean min(d, 3s) = {:.4} mm, overlap {:.1}%",
            score * 1e3,
            frac * 100.0
        );
    }
    assert_eq!(
        scores[0].0,
        Convention::STANFORD,
        "the best convention is the one in use"
    );

    // The set as the reader delivers it, all points.
    let set = ConfSet::open(conf_path, &OpenOptions::default()).expect("open bun.conf");
    let (got, member) = read_set(&set, 1 << 20);
    let scans: Vec<Vec<[f64; 3]>> = (0..3)
        .map(|k| {
            got.positions
                .iter()
                .zip(&member)
                .filter(|(_, &m)| m == k)
                .map(|(p, _)| *p)
                .collect()
        })
        .collect();
    let mut r = residual(&scans, cap, 1);
    let frac = r.overlap.len() as f64 / r.tested as f64;
    let mean = r.overlap.iter().sum::<f64>() / r.overlap.len().max(1) as f64;
    let med = median(&mut r.overlap);
    let p95 = quantile(&mut r.overlap, 0.95);
    println!(
        "spacing s = {:.4} mm; overlap (nearest within 3s) {:.1}% of {} point-pairs; residual mean {:.4} mm, median {:.4} mm, 95th pct {:.4} mm",
        s * 1e3,
        frac * 100.0,
        r.tested,
        mean * 1e3,
        med * 1e3,
        p95 * 1e3
    );
    assert!(frac > 0.2, "the scans overlap: {frac}");
    assert!(mean < s, "mean residual {mean} below the spacing {s}");
}
