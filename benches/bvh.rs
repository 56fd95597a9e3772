//! Benchmarks of the triangle tree on a 100k-triangle torus (build,
//! nearest-triangle queries from points near the surface, incoherent rays),
//! and of pass 1 (quadric clustering) over in-memory point batches.
//!
//! Run: `cargo bench --bench bvh -- --quick`. Throughput is reported per
//! element (query, ray or point). The tree runs on one thread and is
//! timed by that thread's CPU time (throughput per CPU second), not wall
//! time: the benchmark machines are shared, and wall time there measures
//! the neighbours as much as the code; clustering and triangulation use
//! the rayon pool and are timed by wall time. Query
//! sets are generated before timing; the fraction of rays that hit is
//! printed with them.

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use ivga::geom::bvh::{Bvh, Ray};
use ivga::scan::{NormalSource, PointBatch};
use ivga::simplify::cluster::{Clusterer, InputKind};

struct Rng(u64);
impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// A torus (R = 1, r = 0.4) as a `nu x nv` quad grid, two triangles per
/// quad: 250 x 200 gives 100,000 triangles.
/// Positions, normals, triangles.
type TriMesh = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[u32; 3]>);

fn torus_mesh(nu: u32, nv: u32) -> TriMesh {
    let mut pos = Vec::new();
    let mut nrm = Vec::new();
    for i in 0..nu {
        for j in 0..nv {
            let u = std::f32::consts::TAU * i as f32 / nu as f32;
            let v = std::f32::consts::TAU * j as f32 / nv as f32;
            let r = 1.0 + 0.4 * v.cos();
            pos.push([r * u.cos(), r * u.sin(), 0.4 * v.sin()]);
            nrm.push([v.cos() * u.cos(), v.cos() * u.sin(), v.sin()]);
        }
    }
    let id = |i: u32, j: u32| (i % nu) * nv + j % nv;
    let mut tris = Vec::new();
    for i in 0..nu {
        for j in 0..nv {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pos, nrm, tris)
}

fn unit(rng: &mut Rng) -> [f32; 3] {
    loop {
        let d = [
            rng.f32() * 2.0 - 1.0,
            rng.f32() * 2.0 - 1.0,
            rng.f32() * 2.0 - 1.0,
        ];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if l > 0.05 && l <= 1.0 {
            return d.map(|c| c / l);
        }
    }
}

/// CPU time of the calling thread (`CLOCK_THREAD_CPUTIME_ID`), in ns.
struct ThreadCpu;

fn thread_cpu_ns() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call's duration,
    // and this clock id is supported by Linux since 2.6.12.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as f64 * 1e9 + ts.tv_nsec as f64
}

impl Measurement for ThreadCpu {
    type Intermediate = f64;
    type Value = f64;
    fn start(&self) -> f64 {
        thread_cpu_ns()
    }
    fn end(&self, start: f64) -> f64 {
        thread_cpu_ns() - start
    }
    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }
    fn zero(&self) -> f64 {
        0.0
    }
    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

/// Prints CPU nanoseconds as `cpu-ms` and throughputs per CPU second.
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, _typical: f64, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v *= 1e-6);
        "cpu-ms"
    }
    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let n = match *t {
            Throughput::Bytes(n) | Throughput::BytesDecimal(n) | Throughput::Elements(n) => n,
        };
        // ns per iteration -> millions of elements per CPU second.
        values.iter_mut().for_each(|v| *v = n as f64 * 1e3 / *v);
        match t {
            Throughput::Elements(_) => "M/cpu-s",
            _ => "MB/cpu-s",
        }
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn hit_fraction(bvh: &Bvh, rays: &[Ray]) -> f64 {
    let hits = rays
        .iter()
        .filter(|r| bvh.intersect(r, f32::INFINITY).is_some())
        .count();
    hits as f64 / rays.len() as f64
}

fn bench_bvh(c: &mut Criterion<ThreadCpu>) {
    let (pos, nrm, tris) = torus_mesh(250, 200);
    let mut g = c.benchmark_group("bvh_100k");
    g.throughput(Throughput::Elements(tris.len() as u64));
    g.bench_function("build_binned_sah", |b| b.iter(|| Bvh::build(&pos, &tris)));
    let bvh = Bvh::build(&pos, &tris).unwrap();
    eprintln!(
        "tree: {} triangles, {} wide nodes, depth {}, {} bytes ({:.1} per triangle)",
        bvh.triangles(),
        bvh.nodes(),
        bvh.depth(),
        bvh.bytes(),
        bvh.bytes() as f64 / bvh.triangles() as f64
    );

    // Points near the surface: a vertex moved off the surface by up to
    // 0.01 (about half a triangle edge) along a random direction.
    let mut rng = Rng(1);
    let queries: Vec<[f32; 3]> = (0..100_000)
        .map(|_| {
            let k = (rng.f32() * pos.len() as f32) as usize % pos.len();
            let d = unit(&mut rng);
            let s = 0.01 * rng.f32();
            [0, 1, 2].map(|a| pos[k][a] + s * d[a])
        })
        .collect();
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function("nearest_near_surface", |b| {
        b.iter(|| queries.iter().filter_map(|&q| bvh.nearest(q, 0.05)).count())
    });

    // Incoherent rays, as a lighting pass casts them: from a point on the
    // surface (lifted 1e-4 along the normal) in a uniformly random
    // direction of the outer hemisphere.
    let rays: Vec<Ray> = (0..100_000)
        .map(|_| {
            let k = (rng.f32() * pos.len() as f32) as usize % pos.len();
            let n = nrm[k];
            let mut d = unit(&mut rng);
            if d[0] * n[0] + d[1] * n[1] + d[2] * n[2] < 0.0 {
                d = d.map(|x| -x);
            }
            Ray {
                origin: [0, 1, 2].map(|a| pos[k][a] + 1e-4 * n[a]),
                dir: d,
            }
        })
        .collect();
    // Fully incoherent rays: uniform origins in the torus's bounding box
    // (2.8 x 2.8 x 0.8), uniform directions.
    let rays_box: Vec<Ray> = (0..100_000)
        .map(|_| Ray {
            origin: [
                rng.f32() * 2.8 - 1.4,
                rng.f32() * 2.8 - 1.4,
                rng.f32() * 0.8 - 0.4,
            ],
            dir: unit(&mut rng),
        })
        .collect();
    eprintln!(
        "hit fraction: surface hemisphere rays {:.3}, bounding-box rays {:.3}",
        hit_fraction(&bvh, &rays),
        hit_fraction(&bvh, &rays_box)
    );
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("rays_bbox_closest_hit", |b| {
        b.iter(|| {
            rays_box
                .iter()
                .filter_map(|r| bvh.intersect(r, f32::INFINITY))
                .count()
        })
    });
    g.bench_function("rays_incoherent_closest_hit", |b| {
        b.iter(|| {
            rays.iter()
                .filter_map(|r| bvh.intersect(r, f32::INFINITY))
                .count()
        })
    });
    g.bench_function("rays_incoherent_occluded", |b| {
        b.iter(|| {
            rays.iter()
                .filter(|r| bvh.occluded(r, f32::INFINITY))
                .count()
        })
    });
    // The same rays through the batch entry points, which trace several
    // at once (same answers, checked by the library's tests).
    let mut hits = vec![None; rays.len()];
    g.bench_function("rays_incoherent_closest_hit_many", |b| {
        b.iter(|| {
            bvh.intersect_many(&rays, f32::INFINITY, &mut hits);
            hits.iter().filter(|h| h.is_some()).count()
        })
    });
    let mut occluded = vec![false; rays.len()];
    g.bench_function("rays_incoherent_occluded_many", |b| {
        b.iter(|| {
            bvh.occluded_many(&rays, f32::INFINITY, &mut occluded);
            occluded.iter().filter(|&&o| o).count()
        })
    });
    g.finish();
}

/// Pass 1 on synthetic batches of 1M points with normals on a sphere of
/// radius 1, cells of 0.01 (~190k occupied cells), in file-like order
/// (points sorted along a space-filling-ish sweep so consecutive points
/// share cells, as scanner rows do).
fn bench_cluster(c: &mut Criterion) {
    let mut rng = Rng(2);
    let n = 1_000_000;
    let mut pts: Vec<([f64; 3], [f32; 3])> = (0..n)
        .map(|_| {
            let d = unit(&mut rng);
            (d.map(|x| x as f64), d)
        })
        .collect();
    pts.sort_by(|a, b| {
        let key = |p: &[f64; 3]| {
            (
                (p[2] * 100.0).floor() as i64,
                (p[1] * 100.0).floor() as i64,
                p[0],
            )
        };
        let (ka, kb) = (key(&a.0), key(&b.0));
        ka.0.cmp(&kb.0)
            .then(ka.1.cmp(&kb.1))
            .then(ka.2.total_cmp(&kb.2))
    });
    let batches: Vec<PointBatch> = pts
        .chunks(65_536)
        .map(|ch| PointBatch {
            positions: ch.iter().map(|p| p.0).collect(),
            normals: ch.iter().map(|p| p.1).collect(),
            normal_source: vec![NormalSource::Measured; ch.len()],
            ..Default::default()
        })
        .collect();
    let mut g = c.benchmark_group("cluster_pass1");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("points_with_normals_1M", |b| {
        b.iter_batched(
            || Clusterer::new(InputKind::Points, 0.01, None).unwrap(),
            |mut cl| {
                for bt in &batches {
                    cl.add_points(bt).unwrap();
                }
                cl.cells()
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// Triangulation and tree building of a low-resolution mesh, timed
/// separately (the issue asks for both): a torus sampled by 1M points with
/// normals, cells of 0.01 (about 190k representatives, 380k triangles).
fn bench_lowres(c: &mut Criterion) {
    let mut rng = Rng(3);
    let tau = std::f32::consts::TAU;
    let mut pos = Vec::new();
    let mut nrm = Vec::new();
    while pos.len() < 1_000_000 {
        let (u, v) = (rng.f32() * tau, rng.f32() * tau);
        if rng.f32() * 1.4 > 1.0 + 0.4 * v.cos() {
            continue;
        }
        let r = 1.0 + 0.4 * v.cos();
        pos.push([
            (r * u.cos()) as f64,
            (r * u.sin()) as f64,
            (0.4 * v.sin()) as f64,
        ]);
        nrm.push([v.cos() * u.cos(), v.cos() * u.sin(), v.sin()]);
    }
    let n = pos.len();
    let batch = PointBatch {
        positions: pos,
        normals: nrm,
        normal_source: vec![NormalSource::Measured; n],
        ..Default::default()
    };
    let mut cl = Clusterer::new(InputKind::Points, 0.01, None).unwrap();
    cl.add_points(&batch).unwrap();
    let clustering = cl.finish().unwrap();
    let params = ivga::simplify::triangulate::Params::default();
    let (mesh, _) = ivga::simplify::triangulate::triangulate(&clustering, &params).unwrap();
    let mut g = c.benchmark_group("lowres_torus_1m_points");
    g.sample_size(10);
    g.throughput(Throughput::Elements(clustering.positions.len() as u64));
    g.bench_function("triangulate", |b| {
        b.iter(|| ivga::simplify::triangulate::triangulate(&clustering, &params).unwrap())
    });
    g.throughput(Throughput::Elements(mesh.triangles.len() as u64));
    g.bench_function("bvh_build", |b| {
        b.iter(|| Bvh::build(&mesh.positions, &mesh.triangles).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = single_thread;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = bench_bvh
}
// Clustering and triangulation run on the rayon pool: wall time.
criterion_group!(multi_thread, bench_cluster, bench_lowres);
criterion_main!(single_thread, multi_thread);
