//! `ivga light` and `ivga query --irradiance` as library calls
//! (`ivga::light::lit`): the typed report matches what was written, and
//! the progress hears of every grid vertex.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use ivga::light::grid::Lookup;
use ivga::light::lit::{self, GridProgress, LightOptions};
use ivga::light::query::LitScene;
use ivga::light::scene::RenderOverrides;
use ivga::light::{QueryPoint, Scene};

/// The library's input session is process-wide (a run notes every file
/// it opens and refuses one that changes under it), so the tests that make
/// runs go one at a time.
static RUNS: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    RUNS.lock().unwrap_or_else(|e| e.into_inner())
}

fn room() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/room.toml"
    ))
}

fn options(output: PathBuf) -> LightOptions {
    LightOptions {
        scene: room(),
        output,
        samples: 1,
        target_error: None,
        budget_bytes: 256 << 20,
        trace: RenderOverrides::default(),
        dilate: true,
        force: false,
    }
}

#[derive(Default)]
struct Counted {
    begun: Mutex<Vec<(String, u64)>>,
    vertices: AtomicU64,
    ended: AtomicU64,
}

impl GridProgress for Counted {
    fn begin(&self, object: &str, vertices: u64) {
        self.begun
            .lock()
            .unwrap()
            .push((object.to_string(), vertices));
    }
    fn advance(&self, vertices: u64) {
        self.vertices.fetch_add(vertices, Ordering::Relaxed);
    }
    fn end(&self) {
        self.ended.fetch_add(1, Ordering::Relaxed);
    }
}

#[test]
fn light_scene_reports_the_grids_it_wrote() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lit");
    let progress = Counted::default();
    let r = lit::light_scene(&options(out.clone()), &progress).unwrap();
    // The room's seven objects all reflect and are all lit.
    assert_eq!(r.grids.len(), 7, "{r:?}");
    assert!(r.without_grid.is_empty(), "{r:?}");
    let begun = progress.begun.lock().unwrap();
    assert_eq!(begun.len(), 7);
    assert_eq!(progress.ended.load(Ordering::Relaxed), 7);
    for (g, (name, n)) in r.grids.iter().zip(begun.iter()) {
        assert_eq!(&g.object, name);
        assert_eq!(g.vertices as u64, *n);
        assert_eq!(g.computed + g.skipped, g.vertices, "{g:?}");
    }
    let total: u64 = r.grids.iter().map(|g| g.vertices as u64).sum();
    assert_eq!(progress.vertices.load(Ordering::Relaxed), total);
    // What was reported is what the folder holds.
    let scene = Scene::load(&lit::scene_path(&out)).unwrap();
    let grids = lit::load_grids(&scene).unwrap();
    for (g, o) in grids.iter().zip(&scene.objects) {
        let grid = g.as_ref().unwrap();
        let report = r.grids.iter().find(|g| g.object == o.name).unwrap();
        assert_eq!(grid.frame.vertex_count(), report.vertices, "{}", o.name);
    }
    // An existing output is refused without force, and kept.
    let e = lit::light_scene(&options(out.clone()), &ivga::pipeline::NoProgress).unwrap_err();
    assert!(e.to_string().contains("pass --force"), "{e}");
    assert!(lit::scene_path(&out).is_file());
}

#[test]
fn lit_scene_answers_named_and_nearest_objects_from_their_grids() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lit");
    let o = LightOptions {
        samples: 8,
        ..options(out.clone())
    };
    lit::light_scene(&o, &ivga::pipeline::NoProgress).unwrap();
    let lit = LitScene::open(&out).unwrap();
    assert_eq!(lit.path, out.join(lit::SCENE_FILE));
    let index = |name: &str| lit.scene.objects.iter().position(|o| o.name == name);
    let floor = QueryPoint {
        position: [0.2, 0.2, 0.0],
        normal: [0.0, 0.0, 1.0],
    };
    let e = lit.irradiance(Some("floor"), &floor, Lookup::default());
    assert_eq!(e.object, index("floor"));
    assert_eq!(e.kind, Some("2d"));
    // The floor sees the lit walls and ceiling: indirect light reaches it.
    assert!(
        e.irradiance.iter().all(|x| x.is_finite() && *x > 0.0),
        "{e:?}"
    );
    // Without a name the nearest surface decides: the back wall at y = 1.
    let back = QueryPoint {
        position: [0.5, 0.999, 0.5],
        normal: [0.0, -1.0, 0.0],
    };
    let e = lit.irradiance(None, &back, Lookup::default());
    assert_eq!(e.object, index("back"));
    assert_eq!(e.kind, Some("2d"));
    // A name that is no object's has no grid to answer.
    let e = lit.irradiance(Some("nothing"), &floor, Lookup::default());
    assert_eq!((e.object, e.kind, e.irradiance), (None, None, [0.0; 3]));
    // Another scene's objects take the grids of the same name: the room
    // as given gets every one of its objects' grids back, in its order.
    let by_name = lit::grids_by_name(&out, &Scene::load(&room()).unwrap()).unwrap();
    assert_eq!(by_name.len(), lit.scene.objects.len());
    let grids = lit::load_grids(&lit.scene).unwrap();
    assert!(by_name.iter().all(|g| g.is_some()));
    assert_eq!(by_name, grids);
}
