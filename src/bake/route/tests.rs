use super::*;

#[test]
fn morton_interleaves() {
    assert_eq!(morton3(1, 0, 0), 4);
    assert_eq!(morton3(0, 1, 0), 2);
    assert_eq!(morton3(0, 0, 1), 1);
    assert_eq!(morton3(3, 0, 0), 0b100100);
    assert_eq!(morton3(0x1f_ffff, 0x1f_ffff, 0x1f_ffff), (1u64 << 63) - 1);
}

/// The `pdep` keys are the shifted ones, bit for bit.
#[cfg(target_arch = "x86_64")]
#[test]
fn bmi2_keys_are_the_shifted_keys() {
    if !cpu::bmi2() {
        eprintln!("kernels compared: none (no BMI2 on this CPU: shifted keys alone)");
        return;
    }
    eprintln!("kernels compared: Morton keys, BMI2 pdep against shifts");
    let mut next = crate::bake::lcg(11);
    let edge = [0, 1, 0x10_0000, 0x1f_fffe, 0x1f_ffff];
    let mut cases: Vec<[u32; 3]> = (0..100_000)
        .map(|_| [0; 3].map(|_| (next() * 2_097_152.0) as u32 & 0x1f_ffff))
        .collect();
    cases.extend(
        edge.iter()
            .flat_map(|&a| edge.iter().map(move |&b| [a, b, a ^ b])),
    );
    for [x, y, z] in cases {
        // SAFETY: BMI2 was detected above.
        let fast = unsafe { morton3_bmi2(x, y, z) };
        assert_eq!(fast, morton3(x, y, z), "{x} {y} {z}");
    }
}

fn batch(xs: &[f32]) -> PointBatch {
    PointBatch {
        positions: xs.iter().map(|&x| [f64::from(x), 0.0, 0.0]).collect(),
        normals: vec![[0.0, 0.0, 1.0]; xs.len()],
        normal_source: vec![NormalSource::Measured; xs.len()],
        ..Default::default()
    }
}

/// Points go to the bucket whose key range holds their key, grouped
/// by bucket in span order; a full bucket is handed over whole; drain
/// returns every remainder once.
/// The prefix shortcut gives the bucket of the whole key: the number of
/// bounds at or below it.
#[test]
fn bucket_of_is_the_count_of_bounds_below_the_key() {
    let mut next = crate::bake::lcg(3);
    let (lo, scale) = (Vec3::new(-1.0, -2.0, 0.5), 400_000.0);
    // Triangles clustered on a few sheets, as a scan's mesh is.
    let mut keys: Vec<u64> = (0..5000)
        .map(|i| {
            let s = (i % 3) as f32;
            let p = lo + Vec3::new(next() * 4.0, 0.3 * s + next() * 0.01, next() * 4.0);
            morton_key(p, lo, scale)
        })
        .collect();
    keys.sort_unstable();
    for per in [1, 7, 256] {
        let routes = Routes::new(lo, scale, &keys, per);
        for _ in 0..20_000 {
            let s = (next() * 3.0).floor();
            let p = lo + Vec3::new(next() * 5.0 - 0.5, 0.3 * s + next() * 0.02, next() * 4.0);
            let key = morton_key(p, lo, scale);
            let want = routes.bounds.partition_point(|&k| k <= key) as u32;
            assert_eq!(routes.bucket_of(p.to_array()), want, "{p} per {per}");
        }
    }
}

#[test]
fn buckets_by_key_range() {
    let keys: Vec<u64> = (0..8).map(|i| morton3(i * 100, 0, 0)).collect();
    let routes = Routes::new(Vec3::ZERO, 1.0, &keys, 2);
    assert_eq!(routes.buckets(), 4);
    assert_eq!(routes.triangles(3), (6, 8));
    assert_eq!(routes.triangles(9), (8, 8));
    assert_eq!(routes.bucket_of([199.0, 0.0, 0.0]), 0);
    assert_eq!(routes.bucket_of([200.0, 0.0, 0.0]), 1);
    assert_eq!(routes.bucket_of(f32::NAN.into_pt().p), 0);
    let r = routes.route(&batch(&[700.0, 0.0, 150.0, 199.0, 650.0]), [0.0; 3], true);
    assert_eq!(r.runs, vec![(0, 3), (3, 5)]);
    let xs: Vec<f32> = r.points.iter().map(|p| p.p[0]).collect();
    assert_eq!(xs, vec![0.0, 150.0, 199.0, 700.0, 650.0]);
    let mut b = Buckets::new(routes.buckets(), 2);
    let mut full = Vec::new();
    b.append(&r, &mut full);
    assert_eq!(
        full.len(),
        2,
        "three points in bucket 0 and two in 3 fill two buffers"
    );
    assert_eq!((full[0].0, full[0].1.len()), (0, 2));
    assert_eq!((full[1].0, full[1].1.len()), (3, 2));
    let rest = b.drain();
    assert_eq!(rest.len(), 1);
    assert_eq!((rest[0].0, rest[0].1[0].p[0]), (0, 199.0));
    assert!(b.drain().is_empty());

    // Prepared buffers (written ahead) and recycled ones hand over the
    // same points; a recycled buffer comes back empty, its allocation
    // reused.
    for expect in [0, 1, 2, 5] {
        let mut p = Buckets::reserved(routes.buckets(), 2);
        p.touch(expect);
        let mut again = Vec::new();
        p.append(&r, &mut again);
        assert_eq!(again, full, "prepared for {expect}");
        let reused: Vec<*const Pending> = again.iter().map(|(_, v)| v.as_ptr()).collect();
        p.recycle(again.into_iter().map(|(_, v)| v));
        let mut third = Vec::new();
        p.append(&r, &mut third);
        let got: Vec<(u32, Vec<f32>)> = third
            .iter()
            .map(|(b, v)| (*b, v.iter().map(|q| q.p[0]).collect()))
            .collect();
        assert_eq!(
            got,
            vec![
                (0, vec![199.0, 0.0]),
                (0, vec![150.0, 199.0]),
                (3, vec![700.0, 650.0])
            ]
        );
        assert!(third.iter().any(|(_, v)| reused.contains(&v.as_ptr())));
        assert!(p.drain().is_empty());
    }
}

/// Every normal survives the 16-byte record within the OCT16 bound,
/// `-z` and its neighbours (whose code could be the "none" code)
/// included.
#[test]
fn pending_normals_round_trip() {
    let cases = [
        [0.0, 0.0, -1.0],
        [-1e-7, -1e-7, -1.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [-0.6, 0.0, -0.8],
        [0.48, -0.6, 0.64],
    ];
    for n in cases {
        let got = Pending::new([0.0; 3], Some(n)).normal().expect("kept");
        let (a, b) = (
            glam::DVec3::from(got.map(f64::from)),
            glam::DVec3::from(n.map(f64::from)).normalize(),
        );
        let deg = a.cross(b).length().atan2(a.dot(b)).to_degrees();
        assert!(deg < 0.005, "{n:?} -> {got:?}: {deg} deg");
    }
    assert_eq!(std::mem::size_of::<Pending>(), 16);
}

/// Points without a normal are left out, and counted, when normals
/// are splatted; kept (with a zero normal) otherwise.
#[test]
fn points_without_normals() {
    let routes = Routes::new(Vec3::ZERO, 1.0, &[0, 1], 1);
    let mut p = batch(&[1.0, 2.0, 3.0]);
    p.normal_source[1] = NormalSource::None;
    let r = routes.route(&p, [1.0, 0.0, 0.0], true);
    assert_eq!((r.seen, r.without_normal, r.points.len()), (3, 1, 2));
    let xs: Vec<f32> = r.points.iter().map(|q| q.p[0]).collect();
    assert_eq!(xs, vec![0.0, 2.0], "relative to the origin");
    let r = routes.route(&p, [0.0; 3], false);
    assert_eq!((r.without_normal, r.points.len()), (0, 3));
    let bare: Vec<&Pending> = r.points.iter().filter(|q| !q.has_normal()).collect();
    assert_eq!(bare.len(), 1);
    assert_eq!((bare[0].p[0], bare[0].normal()), (2.0, None));
    let n = r.points[0].normal().expect("a normal");
    assert!((n[2] - 1.0).abs() < 1e-6 && n[0].abs() < 1e-4, "{n:?}");
}

trait IntoPt {
    fn into_pt(self) -> Pending;
}
impl IntoPt for f32 {
    fn into_pt(self) -> Pending {
        Pending::new([self; 3], None)
    }
}

/// A binary PLY span routed by columns gives the points, order and
/// counts of the same span parsed and routed as a batch: bad normals
/// (zero, NaN) read as none, rows with a NaN position are dropped by
/// both, and with `need_normal` the same points are left out.
#[test]
fn columns_route_as_the_parsed_batch() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let path = dir.path().join("cols.ply");
    let n = 300;
    let mut data = Vec::new();
    let mut rnd = crate::bake::lcg(3);
    for i in 0..n {
        let mut p = [rnd() * 800.0, rnd() * 10.0, rnd() * 10.0];
        let mut m = [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5];
        match i % 37 {
            5 => m = [0.0; 3],
            11 => m[1] = f32::NAN,
            23 => p[2] = f32::NAN,
            _ => {}
        }
        for x in p.iter().chain(&m) {
            data.extend_from_slice(&x.to_le_bytes());
        }
    }
    let header = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\n\
         property float y\nproperty float z\nproperty float nx\nproperty float ny\n\
         property float nz\nend_header\n"
    );
    let mut bytes = header.into_bytes();
    bytes.extend_from_slice(&data);
    std::fs::write(&path, &bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));

    let keys: Vec<u64> = (0..8).map(|i| morton3(i * 100, 0, 0)).collect();
    let routes = Routes::new(Vec3::ZERO, 1.0, &keys, 2);
    // The plain copy of `route_fixed` too, where the AVX2 one is taken,
    // and the AVX2 one both with and without `pdep` where the CPU has
    // BMI2.
    let mut plain = Routes::new(Vec3::ZERO, 1.0, &keys, 2);
    plain.avx2 = false;
    let mut other_keys = Routes::new(Vec3::ZERO, 1.0, &keys, 2);
    other_keys.pdep = !other_keys.pdep;
    eprintln!(
        "kernels compared: route_fixed {} (pdep {}), {} (pdep {}) and plain, against the \
         parsed batch's route",
        if routes.avx2 { "AVX2" } else { "plain" },
        routes.pdep,
        if other_keys.avx2 { "AVX2" } else { "plain" },
        other_keys.pdep
    );
    let source = crate::scan::open(&path, &crate::scan::OpenOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let origin = [10.0, 0.0, 0.0];
    let (mut spans, mut seen, mut left_out) = (0, 0, 0);
    for span in source.chunks(1000) {
        let span = span.unwrap_or_else(|e| panic!("{e}"));
        spans += 1;
        let Ok(crate::scan::Batch::Points(batch)) = source.parse(&span) else {
            panic!("a point batch");
        };
        let fixed = source
            .fixed_points(&span)
            .unwrap_or_else(|e| panic!("{e}"))
            .expect("binary records");
        for need_normal in [false, true] {
            let a = routes.route(&batch, origin, need_normal);
            let b = routes
                .route_fixed(&fixed, origin, need_normal)
                .expect("columns");
            let c = plain
                .route_fixed(&fixed, origin, need_normal)
                .expect("columns");
            let d = other_keys
                .route_fixed(&fixed, origin, need_normal)
                .expect("columns");
            for b in [&b, &c, &d] {
                assert_eq!(a.points, b.points);
                assert_eq!(a.runs, b.runs);
                assert_eq!((a.seen, a.without_normal), (b.seen, b.without_normal));
            }
            if need_normal {
                (seen, left_out) = (seen + b.seen, left_out + b.without_normal);
            }
        }
    }
    assert!(spans > 3, "several spans: {spans}");
    // 300 rows, 8 of them with a NaN position; 16 bad normals among
    // the others.
    assert_eq!((seen, left_out), (292, 16));
}
