//! `ivga info`, `ivga verify` and `ivga extract` as library calls
//! (`ivga::format::info`, `ivga::format::extract`), on the golden
//! example asset: the typed outcomes account for the file.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ivga::format::example::{self, ExampleParams};
use ivga::format::extract::{self, ExtractOptions, MeshCoordinates};
use ivga::format::info;
use ivga::format::{AssetWriter, ChunkKind, WriteOptions};

/// The library's input session is process-wide (a run notes every file
/// it opens and refuses one that changes under it), so the tests that make
/// runs go one at a time.
static RUNS: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    RUNS.lock().unwrap_or_else(|e| e.into_inner())
}

fn asset(dir: &Path) -> PathBuf {
    let p = dir.join("a.ivga");
    std::fs::write(
        &p,
        example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap(),
    )
    .unwrap();
    p
}

#[test]
fn info_sums_every_chunk_into_its_part() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    let i = info::info(&a).unwrap();
    let file = std::fs::metadata(&a).unwrap().len();
    assert_eq!(i.header.file_length, file);
    assert_eq!(i.toc.len(), 7);
    let stored: u64 = i.parts.iter().map(|p| p.stored_bytes).sum();
    assert_eq!(stored + i.header_and_toc_bytes, file);
    assert_eq!(
        i.parts.iter().map(|p| p.chunks).sum::<u64>(),
        i.toc.len() as u64
    );
    // Two tile pages (9 vertices, 8 triangles, 4 tiles a page).
    let tiles = i
        .parts
        .iter()
        .find(|p| p.kind == ChunkKind::TilePage)
        .unwrap();
    assert_eq!(tiles.chunks, 2);
    let m = i.metadata.unwrap();
    assert_eq!(m.origin, example::metadata(&ExampleParams::GOLDEN).origin);
}

#[test]
fn verify_tells_faults_from_a_sound_file() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    let v = info::verify(&a).unwrap();
    assert!(v.ok() && v.chunks == 7, "{v:?}");
    let mut b = std::fs::read(&a).unwrap();
    let mid = b.len() / 2;
    b[mid] ^= 4;
    std::fs::write(&a, &b).unwrap();
    let v = info::verify(&a).unwrap();
    assert!(!v.ok() && v.limits.is_empty(), "{v:?}");
    assert!(v
        .faults
        .iter()
        .any(|f| f.to_string().contains("CRC-32C mismatch")));
    // Cut short, it does not even open: one fault, no chunk counted.
    std::fs::write(&a, &b[..100]).unwrap();
    let v = info::verify(&a).unwrap();
    assert_eq!((v.chunks, v.faults.len()), (0, 1), "{v:?}");
}

#[test]
fn extract_lists_what_it_wrote_and_what_was_missing() {
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let a = asset(dir.path());
    let d = dir.path();
    let o = ExtractOptions {
        file: a.clone(),
        mesh: Some(d.join("out/m.ply")),
        coordinates: MeshCoordinates::Scan,
        tiles: Some(d.join("tiles")),
        gutter: 1,
        grid: Some(d.join("grid")),
        force: false,
    };
    let x = extract::extract(&o).unwrap();
    assert!(x.warnings.is_empty(), "{x:?}");
    // The mesh, two pages (PNG and EXR each), two z slices of the 3D grid
    // and the 2D grid (EXR and PNG each).
    assert_eq!(x.written.len(), 1 + 2 * 2 + 3 * 2, "{x:?}");
    assert_eq!(x.written[0], d.join("out/m.ply"));
    assert!(x.written.iter().all(|p| p.is_file()), "{x:?}");
    // Existing outputs are kept without force.
    assert!(extract::extract(&o).is_err());
    // An asset with no grids: asked for, said, nothing written.
    let bare = d.join("bare.ivga");
    let p = ExampleParams::GOLDEN;
    let mut w = AssetWriter::in_memory(WriteOptions {
        overwrite: false,
        zstd_level: None,
    });
    w.write_metadata(&example::metadata(&p)).unwrap();
    let m = example::mesh(&p);
    w.write_mesh(&m).unwrap();
    for page in example::tile_pages(&p, &m) {
        w.write_tile_page(&page).unwrap();
    }
    std::fs::write(&bare, w.finish_to_vec().unwrap()).unwrap();
    let x = extract::extract(&ExtractOptions {
        file: bare,
        mesh: None,
        tiles: None,
        grid: Some(d.join("none")),
        ..o
    })
    .unwrap();
    assert!(x.written.is_empty());
    assert_eq!(x.warnings.len(), 1, "{x:?}");
    assert!(x.warnings[0].contains("holds no grids"), "{x:?}");
}
