//! `ivga light` and `ivga query --irradiance` as library calls
//! (`ivga::light::lit`): the typed report matches what was written, and
//! the progress hears of every grid vertex.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use ivga::light::lit::{self, GridProgress, LightOptions};
use ivga::light::scene::RenderOverrides;
use ivga::light::Scene;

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
