//! The streamer's residency decisions on the device, and the tile pool in
//! the forward pass and in `ivga render`.

use std::sync::Arc;

use glam::Mat4;
use ivga::format::tiles::atlas::Atlas;
use ivga::format::{self, Asset, Mesh, TilePage};
use ivga::render::camera::Camera;
use ivga::render::gpu::pages::{PageImage, TileUpload};
use ivga::render::gpu::stream::{FrameView, StreamCounters, StreamParams, Streamer};
use ivga::render::gpu::tiles::{page_shapes, TilePool, GUTTER};
use ivga::render::gpu::Gpu;

use super::gpu;
use super::tiles::{baked_statue, check_against_cpu, example_asset};

/// A camera at angle `theta` on a circle of `radius` at `height` over the
/// example's centre `(1, 1, 0)`, looking at it: close enough that only part
/// of the height field is in view.
fn orbit(theta: f32, radius: f32, height: f32) -> FrameView {
    let c = [1.0, 1.0, 0.0];
    let eye = [
        1.0 + radius * theta.cos(),
        1.0 + radius * theta.sin(),
        height,
    ];
    let cam = Camera::look_at(
        eye,
        c,
        [0.0, 0.0, 1.0],
        50f32.to_radians(),
        96,
        64,
        0.01,
        10.0,
    )
    .expect("a camera");
    FrameView::new(&cam, Mat4::IDENTITY)
}

/// Every frame's counters and residency (by pool index) for `views`.
fn replay<S: format::RangeSource + Send + Sync + 'static>(
    g: &Gpu,
    asset: &Arc<Asset<S>>,
    mesh: &Mesh,
    budget: u64,
    views: &[FrameView],
) -> (Streamer, Vec<(StreamCounters, Vec<bool>)>) {
    let params = StreamParams {
        upload_bytes_per_frame: 3 * 36 * 36 * 4,
        max_in_flight: 4,
        workers: 2,
        upload: TileUpload::AsStored,
    };
    let mut s = Streamer::new(g, Arc::clone(asset), mesh, 0, budget, params).expect("a streamer");
    let pages = s.pool().shapes().len() as u32;
    let frames = views
        .iter()
        .map(|v| {
            let c = s.update(g, v, true).expect("an update");
            (c, (0..pages).map(|i| s.is_resident(i)).collect())
        })
        .collect();
    (s, frames)
}

/// On the height field in 64 pages of 32 tiles (36 x 36 atlases), with a
/// pool of 12 layers: a camera that stops reaches full detail, the pool
/// never passes its budget, an orbit evicts, the same cameras give the
/// same residency frame by frame with two decoding threads, and what the
/// streamer made resident shades as the CPU sampler does.
#[test]
fn streaming_is_deterministic_within_budget_and_reaches_full_detail() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let asset = Arc::new(format::open_file(&example_asset(dir.path(), 33, 32)).expect("opens"));
    let mesh = asset.mesh().expect("a mesh");
    let layer = 36 * 36 * 4;
    let budget = 12 * layer + layer / 2;
    let mut views: Vec<FrameView> = vec![orbit(0.0, 0.5, 0.3); 12];
    views.extend((0..40).map(|k| orbit(k as f32 * 0.15, 0.5, 0.3)));
    let (streamer, a) = replay(g, &asset, &mesh, budget, &views);
    let (_, b) = replay(g, &asset, &mesh, budget, &views);
    assert_eq!(a, b, "the same cameras, the same residency");
    for (c, resident) in &a {
        assert_eq!(c.pages_capacity, 12);
        assert!(
            c.pool_bytes <= budget && c.resident_bytes <= c.pool_bytes,
            "{c:?}"
        );
        assert!(
            c.pages_resident <= 12
                && resident.iter().filter(|&&r| r).count() == c.pages_resident as usize
        );
        assert!(
            c.pages_visible > 0 && c.pages_visible < 64,
            "a close-up sees part: {c:?}"
        );
    }
    let still = &a[11].0;
    assert!(
        still.full_detail,
        "a camera that stops gets full detail: {still:?}"
    );
    assert_eq!(still.pages_evicted, 0, "{still:?}");
    let last = &a.last().expect("frames").0;
    assert!(
        last.pages_evicted > 0 && last.pages_requested > 12,
        "{last:?}"
    );
    let uploaded = last.pages_requested - last.pages_dropped - u64::from(last.pages_in_flight);
    assert_eq!(last.bytes_uploaded, uploaded * layer, "{last:?}");
    assert!(streamer.failures().is_empty());
    let pages: Vec<TilePage> = streamer
        .pool()
        .shapes()
        .iter()
        .map(|s| asset.tile_page(s.id).expect("page"))
        .collect();
    let (tiled, vertex) = check_against_cpu(g, streamer.pool(), &mesh, 0, &pages);
    assert!(tiled > 0 && vertex > 0, "{tiled} {vertex}");
}

/// A page whose stored bytes fail their CRC is reported (naming the page)
/// and never requested again; its triangles keep their vertex normals and
/// the others stream on.
#[test]
fn a_corrupt_page_is_reported_and_keeps_its_vertex_normals() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let mut bytes = std::fs::read(example_asset(dir.path(), 9, 10)).expect("the file");
    let offset = {
        let a = Asset::open(bytes.as_slice()).expect("opens");
        let e = a
            .toc()
            .iter()
            .find(|e| e.kind == format::ChunkKind::TilePage && e.raw.ident == 3)
            .expect("page 3");
        e.raw.offset as usize + 20
    };
    bytes[offset] ^= 0x55;
    let asset = Arc::new(Asset::open(bytes).expect("opens"));
    let mesh = asset.mesh().expect("a mesh");
    let whole = {
        let cam = Camera::look_at(
            [1.0, 1.0, 4.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            60f32.to_radians(),
            64,
            64,
            0.1,
            10.0,
        )
        .expect("a camera");
        FrameView::new(&cam, Mat4::IDENTITY)
    };
    let (s, frames) = replay(g, &asset, &mesh, 1 << 20, &[whole; 8]);
    let last = frames.last().expect("frames").0;
    assert_eq!(last.pages_failed, 1, "{last:?}");
    assert!(
        last.full_detail && last.pages_visible_resident == last.pages_visible,
        "{last:?}"
    );
    let message = s.failures()[0].to_string();
    assert!(
        message.contains("tile page 3") && message.contains("CRC-32C"),
        "{message}"
    );
    let p3 = s
        .pool()
        .shapes()
        .iter()
        .position(|p| p.id == 3)
        .expect("page 3") as u32;
    assert!(!s.is_resident(p3));
}

/// The forward pass composed with `normals.wgsl` and the pool's bind group
/// renders the baked statue: with its pages resident the image differs from
/// the vertex-normal stand-in's where the surface is (the baked normals
/// are not the vertex normals), and with none resident it is the
/// stand-in's image to rounding (the fallback renormalises a unit vector:
/// a few ULP, scaled by radiances of order 1).
#[test]
fn the_forward_pass_shades_with_the_resident_tiles() {
    use ivga::render::gpu::forward::{ForwardPass, FrameOptions, StandIns};
    use ivga::render::gpu::scene::{GpuScene, SceneData};
    use ivga::render::gpu::shadow::ShadowMaps;
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = baked_statue(dir.path());
    let data = SceneData::from_asset(&path, 96, 96).expect("the scene");
    let camera = data.default_camera.expect("a framing camera");
    let scene = GpuScene::upload(&g.device, &g.queue, data);
    let asset = format::open_file(&path).expect("opens");
    let mesh = asset.mesh().expect("a mesh");
    let shapes: Vec<_> = page_shapes(&asset)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("headers");
    let mut pool =
        TilePool::new(g, &mesh, 0, &shapes, 1 << 30, TileUpload::Decoded).expect("a pool");
    let stand_ins = StandIns::new(&g.device);
    let opts = FrameOptions::default();
    let shadows = ShadowMaps::render(g, &scene, 256).expect("shadow maps");
    let draw = |normals: &ivga::render::gpu::forward::Plugin| {
        let pass = ForwardPass::new(g, &scene, &stand_ins.indirect(), normals).expect("compiles");
        pass.render(
            g,
            &scene,
            &shadows,
            &camera,
            &opts,
            &stand_ins.indirect(),
            normals,
        )
        .expect("renders")
    };
    let vertex = draw(&stand_ins.normals());
    let none_resident = draw(&pool.plugin());
    for (i, s) in shapes.iter().enumerate() {
        let page = asset.tile_page(s.id).expect("a page");
        pool.upload(
            &g.queue,
            i as u32,
            &PageImage::oct16(&Atlas::pack(&page, GUTTER).expect("atlas"), s.tiles),
        )
        .expect("room");
    }
    pool.flush(&g.queue);
    let tiled = draw(&pool.plugin());
    assert!(
        vertex.covered() > 500,
        "{} pixels covered",
        vertex.covered()
    );
    let diff = |a: &[f32; 4], b: &[f32; 4]| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f32::max);
    let same = vertex
        .pixels
        .iter()
        .zip(&none_resident.pixels)
        .all(|(a, b)| diff(a, b) <= 1e-5 * (1.0 + a[0].max(a[1]).max(a[2])));
    assert!(same, "no page resident: the vertex normals' image");
    let changed = vertex
        .pixels
        .iter()
        .zip(&tiled.pixels)
        .filter(|(a, b)| diff(a, b) > 1e-3)
        .count();
    assert!(
        changed > vertex.covered() / 4,
        "{changed} of {} pixels shaded differently",
        vertex.covered()
    );
}

/// A budget below one pool layer is refused before anything is allocated,
/// with the layer's size in the message.
#[test]
fn a_budget_below_one_page_is_refused_with_the_sizes() {
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let asset = Arc::new(format::open_file(&example_asset(dir.path(), 9, 10)).expect("opens"));
    let mesh = asset.mesh().expect("a mesh");
    // 10 tiles of 4 x 4: 4 x 3 cells of 6 texels, 24 x 18 texels.
    let layer = 24 * 18 * 4;
    let e = Streamer::new(
        g,
        Arc::clone(&asset),
        &mesh,
        0,
        layer - 1,
        StreamParams::default(),
    )
    .expect_err("too small");
    let message = e.to_string();
    assert!(
        message.contains(&format!("{} bytes", layer - 1))
            && message.contains(&format!("takes {layer} bytes")),
        "{message}"
    );
    let s = Streamer::new(g, asset, &mesh, 0, layer, StreamParams::default()).expect("one layer");
    assert_eq!(s.counters().pages_capacity, 1);
}

/// `ivga render --gpu-budget --json` streams the baked statue's page and
/// reports it; the image is written.
#[test]
fn ivga_render_reports_the_streamed_tiles() {
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = baked_statue(dir.path());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(["--json", "render"])
        .arg(&path)
        .args(["--gpu-budget", "1", "--width", "64", "--height", "64", "-o"])
        .arg(dir.path().join("statue.png"))
        .output()
        .expect("ivga runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let c = &report["tiles"]["counters"];
    assert_eq!(c["pages_resident"], 1, "{report}");
    assert_eq!(c["full_detail"], true, "{report}");
    assert!(
        c["pool_bytes"].as_u64().expect("bytes") <= 1 << 20,
        "{report}"
    );
    assert!(dir.path().join("statue.png").is_file());
}

/// Two tiled assets in one scene (the height field twice, the second
/// moved and turned 90 degrees about `z`; page ids repeat) share one pool
/// and one budget: both objects' pages are streamed, the first object's
/// lookups are the CPU sampler's as for an asset alone, and the second's
/// are the CPU's turned by its own rotation.
#[test]
fn every_tiled_object_of_a_scene_shares_one_pool() {
    use ivga::format::tiles::sample::TileSampler;
    use ivga::render::gpu::scene::SceneData;
    use ivga::render::gpu::stream::scene_streamer;
    let Some(g) = gpu() else { return };
    let dir = tempfile::tempdir().expect("a temp dir");
    let asset_path = example_asset(dir.path(), 9, 10);
    let scene = dir.path().join("two.toml");
    let a = asset_path.display();
    // The asset sits at its origin `m` (geo-referenced): the second copy,
    // `t + R (p + m)`, lands 4 m beside the first where `t = m - R m + (4,
    // 0, 0)`, `R (x, y, z) = (-y, x, z)`.
    let [mx, my, _] = format::open_file(&asset_path)
        .expect("opens")
        .metadata()
        .expect("metadata")
        .origin;
    let t = [mx + my + 4.0, my - mx, 0.0];
    std::fs::write(
        &scene,
        format!(
            "[[object]]\nname = \"a\"\nasset = \"{a}\"\n\
             [[object]]\nname = \"b\"\nasset = \"{a}\"\ntranslate = {t:?}\nrotate = [0, 0, 90]\n"
        ),
    )
    .expect("the scene");
    let data = SceneData::load(&scene, 64, 64).expect("the scene loads");
    let mut s = scene_streamer(g, &data, 1 << 30)
        .expect("a streamer")
        .expect("tiles");
    assert_eq!(s.objects, vec![0, 1]);
    let asset = format::open_file(&asset_path).expect("opens");
    let mesh = asset.mesh().expect("a mesh");
    let pages: Vec<TilePage> = asset
        .tile_pages()
        .iter()
        .map(|&id| asset.tile_page(id).expect("a page"))
        .collect();
    assert_eq!(s.streamer.pool().shapes().len(), 2 * pages.len());
    // From high above the middle of both (the world's bounds), every page
    // is in view.
    let (lo, hi) = data.bounds;
    let mid = 0.5 * (lo + hi);
    let cam = Camera::look_at(
        (mid + glam::Vec3::Z * 20.0).to_array(),
        mid.to_array(),
        [0.0, 1.0, 0.0],
        60f32.to_radians(),
        64,
        64,
        0.1,
        100.0,
    )
    .expect("a camera");
    let view = FrameView::new(&cam, s.model);
    let mut c = StreamCounters::default();
    for _ in 0..4 * pages.len() {
        c = s.streamer.update(g, &view, true).expect("an update");
        if c.full_detail && c.pages_in_flight == 0 {
            break;
        }
    }
    assert_eq!(c.pages_resident as usize, 2 * pages.len(), "{c:?}");
    let first = |k: usize| data.objects[k].uniform.first_triangle;
    let pool = s.streamer.pool();
    let (tiled, _) = check_against_cpu(g, pool, &mesh, first(0), &pages);
    assert!(tiled > 1000, "{tiled}");
    // The second object: texel centres of every triangle, against the
    // CPU's normal turned by 90 degrees about z, `(x, y, z) -> (-y, x, z)`,
    // within the lookup's bound (the rotation's three products and two
    // sums a component add 5 eps).
    let sampler = TileSampler::new(&mesh, &pages);
    let r = 4usize;
    let queries: Vec<super::tiles::Query> = (0..mesh.triangles.len())
        .map(|tri| super::tiles::Query {
            tri: first(1) + tri as u32,
            u: 0.5 / r as f32,
            v: 1.5 / r as f32,
            pad: 0,
            n_vertex: [0.0, 0.0, 1.0, 0.0],
        })
        .collect();
    let got = super::tiles::evaluate(g, pool, &queries);
    for (q, n) in queries.iter().zip(&got) {
        let tri = (q.tri - first(1)) as usize;
        let m = sampler.normal(tri, q.u, q.v).expect("a normal");
        let want = [-m[1], m[0], m[2]];
        let a = mesh.tiles[tri];
        let page = pages.iter().find(|p| p.page == a.page).expect("its page");
        let tile = page.tile(a.slot as usize).expect("its slot");
        let b = super::tiles::bound(r, super::tiles::blend_len(tile, r, q.u, q.v), 0.0)
            + 5.0 * super::tiles::EPS;
        let err = super::tiles::angle([n[0], n[1], n[2]], want);
        assert!(err <= b, "object b, triangle {tri}: {err:e} rad > {b:e}");
        assert_eq!(n[3], 2.0, "object b, triangle {tri} resident");
    }
}
