//! The indirect light's WGSL (`render::gpu::indirect`) against the CPU
//! reconstructions of `light::grid`: the room fixture's lit grids and a
//! hand-made grid with poisoned invalid vertices, evaluated at many points
//! and normals by the probe compute pass, each answer within a bound
//! derived from the storage (f16: 2^-11 relative), the filter's weight
//! precision and the invalid vertices' weight ε; the structs shared with
//! the shader against naga's layout.

use std::path::PathBuf;
use std::sync::OnceLock;

use glam::DVec3;
use ivga::light::grid::{self, Frame, Grid, Lookup, Vectors};
use ivga::light::lit::{self, LightOptions};
use ivga::light::scene::RenderOverrides;
use ivga::light::Scene;
use ivga::render::gpu::indirect::{
    self, GpuGrid, GpuHeader, Indirect, IndirectOptions, IndirectReconstruction, ProbeQuery,
    NO_GRID,
};
use ivga::render::gpu::shaders::{validate, MODULES};
use ivga::render::gpu::Gpu;

use crate::gpu;

/// The room fixture lit at 4 paths a vertex (the values need not be
/// accurate, only the same on both sides), its grids in scene order.
/// Built once for the binary.
pub fn lit_room() -> &'static (tempfile::TempDir, Vec<Option<Grid>>) {
    static ROOM: OnceLock<(tempfile::TempDir, Vec<Option<Grid>>)> = OnceLock::new();
    ROOM.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("lit");
        let o = LightOptions {
            scene: PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/fixtures/scenes/room.toml"
            )),
            output: out.clone(),
            samples: 4,
            target_error: None,
            budget_bytes: 256 << 20,
            trace: RenderOverrides::default(),
            dilate: true,
            force: false,
        };
        let _one = ROOM_RUNS.lock().unwrap_or_else(|e| e.into_inner());
        lit::light_scene(&o, &ivga::pipeline::NoProgress).unwrap();
        let scene = Scene::load(&lit::scene_path(&out)).unwrap();
        let grids = lit::load_grids(&scene).unwrap();
        (dir, grids)
    })
}

/// A deterministic stream of numbers in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn unit(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(
                2.0 * self.next() - 1.0,
                2.0 * self.next() - 1.0,
                2.0 * self.next() - 1.0,
            );
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }
}

/// Points over grid `g`'s box and half a cell beyond (clamping), a 2D
/// grid's within a tenth of a cell of its plane, with random normals.
fn points(g: &Grid, count: usize, rng: &mut Lcg) -> Vec<(DVec3, DVec3)> {
    let f = &g.frame;
    (0..count)
        .map(|_| {
            let mut p = f.origin;
            for a in 0..3 {
                let span = f64::from(f.dims[a].max(1) - 1);
                let s = if f.dims[a] > 1 {
                    f.spacing[a]
                } else {
                    f.spacing[0]
                };
                let t = if f.dims[a] > 1 {
                    -0.5 + (span + 1.0) * rng.next()
                } else {
                    0.2 * rng.next() - 0.1
                };
                p += f.axes[a] * (t * s);
            }
            (p, rng.unit())
        })
        .collect()
}

/// The corners of `p`'s cell with their trilinear weights (this test's own
/// model of the interpolation, from the frame alone).
fn corners(f: &Frame, p: DVec3) -> Vec<(usize, f64)> {
    let local = f.to_local(p - f.origin);
    let mut axis = [[(0u32, 1.0f64); 2]; 3];
    let mut count = [1usize; 3];
    for a in 0..3 {
        let n = f.dims[a];
        if n < 2 {
            continue;
        }
        let x = (local[a] / f.spacing[a]).clamp(0.0, f64::from(n - 1));
        let i = (x.floor() as u32).min(n - 2);
        let t = x - f64::from(i);
        axis[a] = [(i, 1.0 - t), (i + 1, t)];
        count[a] = 2;
    }
    let mut out = Vec::new();
    for k in 0..count[2] {
        for j in 0..count[1] {
            for i in 0..count[0] {
                let w = axis[0][i].1 * axis[1][j].1 * axis[2][k].1;
                out.push((f.index([axis[0][i].0, axis[1][j].0, axis[2][k].0]), w));
            }
        }
    }
    out
}

/// The spherical harmonics of bands 0-2 (the same as light/grid.rs).
fn sh(d: DVec3) -> [f64; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        0.282_094_791_773_878_1,
        0.488_602_511_902_919_9 * y,
        0.488_602_511_902_919_9 * z,
        0.488_602_511_902_919_9 * x,
        1.092_548_430_592_079 * x * y,
        1.092_548_430_592_079 * y * z,
        0.315_391_565_252_520_05 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079 * x * z,
        0.546_274_215_296_039_5 * (x * x - y * y),
    ]
}

/// Per channel, the most the GPU may differ from the CPU at `(p, n)`:
/// each stored value is off by at most 2^-11 of itself (f16, rounded to
/// nearest); the filter's weights by `q` per unit of the corners' spread;
/// the invalid corners' weight ε moves the renormalised mean by `ε W_i /
/// (W_v + ε W_i)` of the spread (0 with no valid or no invalid corner),
/// and amplify the filter's weight errors by `1 / (W_v + ε W_i)` in a
/// mixed cell.
/// The harmonics' irradiance is `Σ_k Y_k c_k`; the paper's `Σ_i n_i² C_i
/// (n · U_i / |U_i|)`, a unit vector moving by at most `2 |δU| / |U|`.
fn bound(g: &Grid, p: DVec3, n: DVec3, r: IndirectReconstruction, eps: f64, q: f64) -> [f64; 3] {
    let cs = corners(&g.frame, p);
    let cs: Vec<(usize, f64)> = cs.into_iter().filter(|c| c.1 > 0.0).collect();
    let wv: f64 = cs.iter().filter(|c| g.valid[c.0]).map(|c| c.1).sum();
    let wi: f64 = cs.iter().filter(|c| !g.valid[c.0]).map(|c| c.1).sum();
    let e = if wv > 0.0 && wi > 0.0 {
        eps * wi / (wv + eps * wi)
    } else {
        0.0
    };
    // The filtered weight, and relative to the largest corner weight: a
    // weight error δ of the filter moves the mean by δ / that of the
    // spread (the ε weights amplify it in a cell mostly invalid).
    let alpha = wv + eps * wi;
    let relative = if wv > 0.0 { alpha } else { 1.0 };
    // Per quantity: the largest magnitude and the spread over the corners.
    let stats = |x: &dyn Fn(usize) -> f64| -> f64 {
        let v: Vec<f64> = cs.iter().map(|c| x(c.0)).collect();
        let max = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let spread =
            v.iter().fold(f64::MIN, |m, &x| m.max(x)) - v.iter().fold(f64::MAX, |m, &x| m.min(x));
        // Below 2^-14 an f16 is subnormal: steps of 2^-24 in `a x`.
        2f64.powi(-11) * max + 2f64.powi(-25) / alpha + (q / relative + e) * spread
    };
    let nl = g.frame.to_local(n).normalize();
    match r {
        IndirectReconstruction::Harmonics => {
            let coeffs: Vec<(usize, [[f32; 3]; 9])> = cs
                .iter()
                .map(|c| (c.0, grid::harmonic_coefficients(&g.vectors[c.0])))
                .collect();
            let at = |i: usize| &coeffs.iter().find(|c| c.0 == i).unwrap().1;
            let y = sh(nl);
            std::array::from_fn(|ch| {
                let sum: f64 = (0..9)
                    .map(|k| y[k].abs() * stats(&|i| f64::from(at(i)[k][ch])))
                    .sum();
                sum * (1.0 + 2f64.powi(-10)) + 1e-6
            })
        }
        IndirectReconstruction::Paper => {
            let compact: Vec<(usize, Vectors)> = cs
                .iter()
                .map(|c| (c.0, grid::compact_as_vectors(&g.vectors[c.0])))
                .collect();
            let at = |i: usize| &compact.iter().find(|c| c.0 == i).unwrap().1;
            std::array::from_fn(|ch| {
                let mut t = 0.0;
                for a in 0..3 {
                    let d = if nl[a] >= 0.0 { 2 * a } else { 2 * a + 1 };
                    let dc = stats(&|i| f64::from(at(i)[d][0][ch]));
                    let cmax = cs
                        .iter()
                        .fold(0.0f64, |m, c| m.max(f64::from(at(c.0)[d][0][ch]).abs()));
                    // The CPU's interpolated direction (validity rule).
                    let (mut u, mut w) = (DVec3::ZERO, 0.0);
                    for c in &cs {
                        if g.valid[c.0] || wv == 0.0 {
                            u += at(c.0)[d][1].as_dvec3() * c.1;
                            w += c.1;
                        }
                    }
                    let len = (u / w).length();
                    let du = 3f64.sqrt()
                        * (0..3)
                            .map(|j| stats(&|i| f64::from(at(i)[d][1][j])))
                            .fold(0.0, f64::max);
                    let dn = if len > 0.0 { 2.0 * du / len } else { 2.0 };
                    t += nl[a] * nl[a] * (dc + (cmax + dc) * dn);
                }
                t * (1.0 + 2f64.powi(-10)) + 1e-6
            })
        }
    }
}

/// The filter's weight error per unit of the corners' spread: the
/// trilinear weights' fractions quantised to 8 bits (Direct3D's minimum
/// subtexel precision, what common hardware does; lavapipe's filter
/// shows errors of that size too), truncated or rounded: at most 2^-8 an
/// axis, three nested axes.
const FILTER_ERROR: f64 = 3.0 / 256.0;

struct Outcome {
    checked: usize,
    mixed: Vec<f64>,
}

/// Probes every grid of `grids` at `per_grid` points with the GPU and the
/// CPU, asserting each answer within [`bound`]; returns the relative
/// errors at points whose cell mixes valid and invalid corners.
fn check(g: &Gpu, grids: &[Option<Grid>], options: IndirectOptions, per_grid: usize) -> Outcome {
    let r = options.reconstruction;
    let ind = Indirect::upload(g, grids, options).unwrap();
    let q = FILTER_ERROR;
    let mut rng = Lcg(27);
    let mut queries = Vec::new();
    let mut owners = Vec::new();
    for (o, grid) in grids.iter().enumerate() {
        let Some(grid) = grid else { continue };
        for (p, n) in points(grid, per_grid, &mut rng) {
            queries.push((ind.grid_of_object[o], p, n));
            owners.push(o);
        }
    }
    // No grid: zero.
    queries.push((NO_GRID, DVec3::ZERO, DVec3::Z));
    let got = ind.probe(g, &queries).unwrap();
    assert_eq!(got.last(), Some(&[0.0f32; 3]), "no grid gives zero");
    let lookup = Lookup {
        reconstruction: r.cpu(),
        ..Lookup::default()
    };
    let mut mixed = Vec::new();
    for (k, &o) in owners.iter().enumerate() {
        let grid = grids[o].as_ref().unwrap();
        let (_, p, n) = queries[k];
        let cpu = grid.irradiance_with(p, n, lookup);
        let tol = bound(grid, p, n, r, f64::from(options.epsilon), q);
        for c in 0..3 {
            let (a, b) = (f64::from(got[k][c]), f64::from(cpu.irradiance[c]));
            assert!(
                (a - b).abs() <= tol[c],
                "{r:?} ε {}: grid of {} at {p} n {n} channel {c}: GPU {a} CPU {b}, bound {}",
                options.epsilon,
                grid.object,
                tol[c]
            );
        }
        if cpu.any_valid && !cpu.all_valid {
            let scale = cpu.irradiance.iter().fold(0.0f32, |m, x| m.max(*x));
            if scale > 0.0 {
                let worst = (0..3)
                    .map(|c| (got[k][c] - cpu.irradiance[c]).abs() / scale)
                    .fold(0.0f32, f32::max);
                mixed.push(f64::from(worst));
            }
        }
    }
    Outcome {
        checked: owners.len(),
        mixed,
    }
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn indirect_structs_match_the_shader_layout() {
    let m = MODULES.iter().find(|m| m.name == "indirect_probe").unwrap();
    let module = validate(m).unwrap();
    let layout = |name: &str| -> (u32, Vec<(String, u32)>) {
        let ty = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not in the shader"))
            .1;
        match &ty.inner {
            naga::TypeInner::Struct { members, span } => (
                *span,
                members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect(),
            ),
            other => panic!("{name} is {other:?}"),
        }
    };
    let (size, members) = layout("IndirectHeader");
    assert_eq!(size as usize, std::mem::size_of::<GpuHeader>());
    let offsets = [
        ("mode", std::mem::offset_of!(GpuHeader, mode)),
        ("count", std::mem::offset_of!(GpuHeader, count)),
        ("slab_depth", std::mem::offset_of!(GpuHeader, slab_depth)),
        ("slabs", std::mem::offset_of!(GpuHeader, slabs)),
        ("inv_size", std::mem::offset_of!(GpuHeader, inv_size)),
    ];
    for ((name, off), (m, o)) in offsets.iter().zip(&members) {
        assert_eq!((*name, *off as u32), (m.as_str(), *o));
    }
    let (size, members) = layout("IndirectGrid");
    assert_eq!(size as usize, std::mem::size_of::<GpuGrid>());
    let axes = std::mem::offset_of!(GpuGrid, axes);
    let offsets = [
        ("origin", std::mem::offset_of!(GpuGrid, origin)),
        ("axis0", axes),
        ("axis1", axes + 16),
        ("axis2", axes + 32),
        ("last", std::mem::offset_of!(GpuGrid, last)),
        ("offset", std::mem::offset_of!(GpuGrid, offset)),
    ];
    assert_eq!(members.len(), offsets.len());
    for ((name, off), (m, o)) in offsets.iter().zip(&members) {
        assert_eq!((*name, *off as u32), (m.as_str(), *o));
    }
    let (size, members) = layout("IndirectGrids");
    assert_eq!(members[1].1 as usize, std::mem::size_of::<GpuHeader>());
    assert_eq!(size as usize, std::mem::size_of::<GpuHeader>() + 96);
    let (size, members) = layout("ProbeQuery");
    assert_eq!(size as usize, std::mem::size_of::<ProbeQuery>());
    assert_eq!(members[1].1 as usize, std::mem::offset_of!(ProbeQuery, n));
}

#[test]
fn atlas_boxes_do_not_overlap_and_2d_grids_share_a_column() {
    // Boxes with their borders: 2D grids three texels deep.
    let dims = [
        [35, 35, 3],
        [35, 32, 3],
        [22, 23, 35],
        [35, 35, 3],
        [7, 6, 5],
    ];
    let l = indirect::layout(&dims, 2048, 2048 / 12).unwrap();
    for (i, a) in dims.iter().enumerate() {
        let oa = l.offsets[i];
        for ax in 0..3 {
            assert!(oa[ax] + a[ax] <= l.size[ax], "box {i} outside the atlas");
        }
        for (j, b) in dims.iter().enumerate().skip(i + 1) {
            let ob = l.offsets[j];
            let apart = (0..3).any(|ax| oa[ax] + a[ax] <= ob[ax] || ob[ax] + b[ax] <= oa[ax]);
            assert!(apart, "boxes {i} and {j} overlap: {oa:?} {ob:?}");
        }
    }
    // The walls and the small box share one column: two columns wide.
    assert_eq!(l.size, [57, 35, 35]);
    assert!(indirect::layout(&[[3000, 2, 2]], 2048, 170).is_none());
    assert!(indirect::layout(&[[3, 2, 171]], 2048, 170).is_none());
}

#[test]
fn indirect_light_matches_the_cpu_on_the_lit_room() {
    let Some(g) = gpu() else { return };
    let (_dir, grids) = lit_room();
    assert!(grids.iter().flatten().count() >= 6, "the room's grids");
    for r in [
        IndirectReconstruction::Harmonics,
        IndirectReconstruction::Paper,
    ] {
        let options = IndirectOptions {
            reconstruction: r,
            ..IndirectOptions::default()
        };
        let mut out = check(g, grids, options, 600);
        let ind = Indirect::upload(g, grids, options).unwrap();
        eprintln!(
            "room {r:?}: {} points, atlas {:?} x {} slabs, {} bytes; cells with invalid corners: {} points, relative error median {:.2e} p95 {:.2e} max {:.2e}",
            out.checked,
            ind.atlas.size,
            r.slabs(),
            ind.bytes(),
            out.mixed.len(),
            percentile(&mut out.mixed, 0.5),
            percentile(&mut out.mixed, 0.95),
            percentile(&mut out.mixed, 1.0),
        );
        assert!(!out.mixed.is_empty(), "the box's floor cells were probed");
    }
}

/// A 5 x 4 x 3 grid and a rotated 2D grid with random vectors, a third of
/// the vertices invalid and holding values three times as large (as a
/// poor dilation would): the cells mixing both are where ε shows.
fn poisoned_grids() -> Vec<Option<Grid>> {
    let mut rng = Lcg(5);
    let mut make = |frame: Frame| {
        let n = frame.vertex_count();
        let valid: Vec<bool> = (0..n).map(|i| i % 3 != 1).collect();
        let vectors = (0..n)
            .map(|i| {
                let s = if valid[i] { 1.0 } else { 3.0 };
                std::array::from_fn(|d| {
                    std::array::from_fn(|_| {
                        let v = (grid::direction(d).as_dvec3() + 0.4 * rng.unit())
                            * (s * (1.0 + 4.0 * rng.next()));
                        v.as_vec3()
                    })
                })
            })
            .collect();
        Grid {
            object: "poisoned".into(),
            frame,
            valid,
            vectors,
        }
    };
    let a = DVec3::new(1.0, 1.0, 0.0).normalize();
    let b = DVec3::new(-1.0, 1.0, 0.5).normalize();
    let plane = Frame {
        origin: DVec3::new(-1.0, 0.5, 2.0),
        axes: [a, b, a.cross(b)],
        spacing: [0.3, 0.2, 0.0],
        dims: [4, 3, 1],
    };
    let boxed = Frame {
        origin: DVec3::new(0.5, -0.2, 0.1),
        axes: [DVec3::X, DVec3::Y, DVec3::Z],
        spacing: [0.25, 0.3, 0.2],
        dims: [5, 4, 3],
    };
    vec![Some(make(boxed)), None, Some(make(plane))]
}

#[test]
fn invalid_corners_are_renormalised_within_epsilon() {
    let Some(g) = gpu() else { return };
    let grids = poisoned_grids();
    for r in [
        IndirectReconstruction::Harmonics,
        IndirectReconstruction::Paper,
    ] {
        for eps in [1.0 / 16.0, 1.0 / 128.0, 1.0 / 1024.0, 1.0 / 8192.0] {
            let options = IndirectOptions {
                reconstruction: r,
                epsilon: eps,
            };
            let mut out = check(g, &grids, options, 2000);
            assert!(out.mixed.len() > 100, "mixed cells probed");
            eprintln!(
                "poisoned {r:?} ε 2^{}: {} mixed-cell points, relative error median {:.2e} p95 {:.2e} max {:.2e}",
                eps.log2(),
                out.mixed.len(),
                percentile(&mut out.mixed, 0.5),
                percentile(&mut out.mixed, 0.95),
                percentile(&mut out.mixed, 1.0),
            );
        }
    }
}

/// The room fixture without its box, lit at 64 paths a vertex: walls
/// only, whose vertex normals are their geometric normals, so that the
/// GPU's shading normals (the mesh's vertex normals) and the CPU's (the
/// geometric normal of a mesh without tiles) agree. The box's are smoothed
/// across its edges on the GPU, which is the forward pass's choice and
/// shows as a difference that is not the grids'.
fn lit_walls() -> &'static (tempfile::TempDir, PathBuf) {
    static WALLS: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    WALLS.get_or_init(|| {
        let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/scenes");
        let room = std::fs::read_to_string(format!("{fixtures}/room.toml")).unwrap();
        // Every object but the box (the last), meshes by absolute path.
        let start = room.find("name = \"box\"").unwrap();
        let cut = room[..start].rfind("[[object]]").unwrap();
        let light = room.find("[[light]]").unwrap();
        let walls = format!("{}{}", &room[..cut], &room[light..])
            .replace("mesh = \"", &format!("mesh = \"{fixtures}/"));
        light_variant("walls", walls, 64)
    })
}

/// `text`, a variant of the room fixture, written as `NAME.toml` in a
/// temporary folder and lit there by `ivga light` at `samples` paths a
/// vertex; returns the folder and the lit scene.
pub fn light_variant(name: &str, text: String, samples: u32) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join(format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let out = dir.path().join("lit");
    let o = LightOptions {
        scene,
        output: out.clone(),
        samples,
        target_error: None,
        budget_bytes: 256 << 20,
        trace: RenderOverrides::default(),
        dilate: true,
        force: false,
    };
    let _one = ROOM_RUNS.lock().unwrap_or_else(|e| e.into_inner());
    lit::light_scene(&o, &ivga::pipeline::NoProgress).unwrap();
    (dir, lit::scene_path(&out))
}

/// `light_scene` runs go one at a time in a process (its input session is
/// process-wide).
pub static ROOM_RUNS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Mean CIE ΔE 1976 between two linear images, both scaled by the exposure
/// that puts the reference's 99th-percentile luminance at white (as
/// `tools/bench/image_delta_e.py` does), over the pixels either covers.
fn mean_delta_e(reference: &[[f32; 3]], test: &[[f32; 3]]) -> f64 {
    use ivga::render::color::{delta_e76, linear_to_lab};
    let mut y: Vec<f32> = reference
        .iter()
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .collect();
    y.sort_by(f32::total_cmp);
    let k = 1.0 / y[(y.len() - 1) * 99 / 100].max(1e-12);
    let (mut sum, mut n) = (0.0, 0usize);
    for (a, b) in reference.iter().zip(test) {
        if a.iter().chain(b).all(|c| *c == 0.0) {
            continue;
        }
        sum += delta_e76(
            linear_to_lab(a.map(|c| c * k)),
            linear_to_lab(b.map(|c| c * k)),
        );
        n += 1;
    }
    sum / n.max(1) as f64
}

/// The GPU's image of the lit room's walls with the grids' light alone (`ivga
/// render --light indirect`) against the CPU's shading of the same camera
/// from the same grids (`ivga reference --camera main --quantity grid
/// --grids LIT`, the same reconstruction): the per-point agreement above
/// leaves them differing where the CPU averages jittered samples over a
/// pixel and the GPU takes its centre (edges, and the per-vertex noise of
/// a grid lit at 64 paths); the gate is a mean ΔE of 1. (With the
/// box, the GPU's smoothed vertex normals on it differ from the CPU's face
/// normals; see [`lit_walls`].)
#[test]
fn the_lit_walls_indirect_image_matches_the_cpu_grid_shading() {
    use ivga::light::integrator::{self, Quantity};
    use ivga::render::gpu::forward::{FrameOptions, LightMode};
    use ivga::render::gpu::render::{draw_with, prepare, DrawOptions, RenderOptions, View};
    let Some(g) = gpu() else { return };
    let (_dir, scene_path) = lit_walls();
    let scene = Scene::load(scene_path).unwrap();
    let world = ivga::light::World::load(&scene).unwrap();
    let grids = lit::load_grids(&scene).unwrap();
    let camera = scene.camera("main").unwrap();
    let settings = ivga::light::scene::RenderSettings {
        samples: 4,
        ..scene.render
    };
    for r in [
        IndirectReconstruction::Harmonics,
        IndirectReconstruction::Paper,
    ] {
        let lookup = Lookup {
            reconstruction: r.cpu(),
            ..Lookup::default()
        };
        let (cpu, _) = integrator::render_with(
            &world,
            camera,
            Quantity::Grid,
            &settings,
            Some(&grids),
            lookup,
            &|_| {},
        );
        let o = RenderOptions {
            input: scene_path.clone(),
            view: View::Named("main".into()),
            width: None,
            height: None,
            fov_deg: None,
            frame: FrameOptions {
                light: LightMode::Indirect,
                normal_maps: false,
            },
        };
        let options = IndirectOptions {
            reconstruction: r,
            ..IndirectOptions::default()
        };
        let draw = DrawOptions {
            indirect: options,
            ..DrawOptions::default()
        };
        let (image, _) = draw_with(g, prepare(&o).unwrap(), &o.frame, draw).unwrap();
        let gpu_pixels = image.to_image().pixels;
        assert_eq!(gpu_pixels.len(), cpu.pixels.len());
        let de = mean_delta_e(&cpu.pixels, &gpu_pixels);

        eprintln!("lit walls, indirect only, {r:?}: mean ΔE {de:.3} against the CPU");
        assert!(
            de <= 1.0,
            "{r:?}: mean ΔE {de} against the CPU grid shading"
        );
    }
}

/// The linear RGB pixels of an EXR, row-major.
fn read_exr(path: &std::path::Path) -> Vec<[f32; 3]> {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| (res.0, vec![[0.0f32; 3]; res.0 * res.1]),
        |px: &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = px.0;
            px.1[pos.1 * w + pos.0] = [r, g, b];
        },
    )
    .unwrap();
    image.layer_data.channel_data.pixels.1
}

/// The same check through the commands: `ivga render --light indirect
/// --reconstruction paper` against `ivga reference --quantity grid --grids
/// LIT --reconstruction paper-compact`, and the two reconstructions
/// differing from each other (the option reaches the shading on both
/// sides).
#[test]
fn ivga_render_and_reference_take_the_same_reconstruction() {
    let Some(_) = gpu() else { return };
    let (_dir, scene) = lit_walls();
    let lit = scene.parent().unwrap();
    let out = tempfile::tempdir().unwrap();
    let run = |args: &[&std::ffi::OsStr]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
            .arg("--quiet")
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let mut images = Vec::new();
    for (gpu_r, cpu_r) in [("paper", "paper-compact"), ("harmonics", "harmonics")] {
        let g = out.path().join(format!("gpu-{gpu_r}.exr"));
        let c = out.path().join(format!("cpu-{cpu_r}.exr"));
        run(&[
            "render".as_ref(),
            scene.as_os_str(),
            "--camera".as_ref(),
            "main".as_ref(),
            "--light".as_ref(),
            "indirect".as_ref(),
            "--reconstruction".as_ref(),
            gpu_r.as_ref(),
            "-o".as_ref(),
            g.as_os_str(),
        ]);
        run(&[
            "reference".as_ref(),
            scene.as_os_str(),
            "--camera".as_ref(),
            "main".as_ref(),
            "--quantity".as_ref(),
            "grid".as_ref(),
            "--grids".as_ref(),
            lit.as_os_str(),
            "--reconstruction".as_ref(),
            cpu_r.as_ref(),
            "--samples".as_ref(),
            "4".as_ref(),
            "-o".as_ref(),
            c.as_os_str(),
        ]);
        let (gi, ci) = (read_exr(&g), read_exr(&c));
        let de = mean_delta_e(&ci, &gi);
        assert!(de <= 1.0, "{gpu_r}: mean ΔE {de} between the commands");
        images.push(gi);
    }
    // Paper and harmonics differ by far more than the GPU and CPU do.
    let apart = mean_delta_e(&images[1], &images[0]);
    assert!(
        apart > 1.0,
        "the reconstructions differ by a mean ΔE of only {apart}"
    );
}
