//! Compact tile pages (`TILC`, format 1.3) through the library: `ivga
//! build`'s tile codecs and mips written, read back by every tile reader
//! within each codec's error bound, verified, inherited by `ivga bake`,
//! and the appearance of a local-oct8 asset against an OCT16 one within
//! what the codec's angular error predicts.

use std::path::{Path, PathBuf};

use ivga::bake::build as bake;
use ivga::bake::layout::Resolution as TileResolution;
use ivga::format::params::MipsParam;
use ivga::format::tiles::codec::{angle, TexelCodec};
use ivga::format::tiles::compact::{level_resolution, LevelFormat};
use ivga::format::{oct, ChunkKind};
use ivga::pipeline::asset::{self, BakeOptions, BuildOptions, Output, RebakeOptions, TileChoice};
use ivga::pipeline::pass::Inputs;
use ivga::pipeline::NoProgress;
use ivga::simplify::build::{Params, Resolution};
use ivga::simplify::quality::QualitySample;

const SCAN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/statue-1k-binary-le.ply"
);

fn statue() -> Inputs {
    Inputs {
        paths: vec![PathBuf::from(SCAN)],
        options: Default::default(),
    }
}

fn bake_options() -> BakeOptions {
    BakeOptions {
        params: bake::Params::new(TileResolution::Fixed(6)),
        measure: false,
    }
}

fn output(path: PathBuf, tiles: TileChoice, mesh: asset::MeshChoice) -> Output {
    Output {
        path,
        force: false,
        zstd_level: Some(asset::DEFAULT_ZSTD_LEVEL),
        mesh,
        tiles,
    }
}

/// `ivga build` of the fixture statue with `codec` and `mips`.
fn build(path: &Path, codec: Option<TexelCodec>, mips: Option<u8>, mesh: asset::MeshChoice) {
    let mut simplify = Params::new(Resolution::Cell(0.05));
    simplify.quality_sample = QualitySample::Points(200);
    asset::build(
        &BuildOptions {
            inputs: statue(),
            simplify,
            bake: bake_options(),
            output: output(path.to_path_buf(), TileChoice { codec, mips }, mesh),
            resume: false,
            preset: None,
        },
        &NoProgress,
    )
    .unwrap();
}

/// The largest angle between the level-0 normals of two assets' pages.
fn worst_angle(a: &Path, b: &Path) -> f32 {
    let (a, b) = (
        ivga::format::open_file(a).unwrap(),
        ivga::format::open_file(b).unwrap(),
    );
    assert_eq!(a.tile_pages(), b.tile_pages());
    let mut worst = 0f32;
    for id in a.tile_pages() {
        let (p, q) = (a.tile_page(id).unwrap(), b.tile_page(id).unwrap());
        assert_eq!(
            (p.resolution, p.texels.len()),
            (q.resolution, q.texels.len())
        );
        for (x, y) in p.texels.iter().zip(&q.texels) {
            worst = worst.max(angle(oct::decode(*x), oct::decode(*y)));
        }
    }
    worst
}

/// The codecs' bounds (module `format::tiles::codec`'s tests): OCT16's
/// 1e-4 rad, one step of 2/255 on the octahedron for 8 bits (at most
/// `3 sqrt(2) / 255` = 0.0166 rad); BC5 fits 8 levels between two
/// endpoints per 4x4 block and channel, so each of the local `x`, `y` is
/// within half a level, at most `1/14` of the channel's range of 2: an
/// angle of at most `sqrt(2) / 7` for a normal near its prediction. Each
/// plus OCT16's rounding of the decoded page (1e-4).
fn bound(codec: TexelCodec) -> f32 {
    match codec {
        TexelCodec::Oct16 | TexelCodec::LocalOct16 => 3e-4,
        TexelCodec::Oct8 | TexelCodec::LocalOct8 => 3.0 * 2f32.sqrt() / 255.0 + 2e-4,
        TexelCodec::Bc5 => 2f32.sqrt() / 7.0 + 2e-4,
    }
}

#[test]
fn every_codec_writes_1_3_and_reads_back_within_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.ivga");
    build(&plain, None, None, asset::MeshChoice::Float);
    let a = ivga::format::open_file(&plain).unwrap();
    assert_eq!(
        a.header().version_minor,
        1,
        "the default stays format 1.0's TILE"
    );
    assert!(a.toc().iter().all(|e| e.kind != ChunkKind::CompactTilePage));
    for codec in TexelCodec::ALL {
        let path = dir.path().join(format!("{}.ivga", codec.name()));
        build(&path, Some(codec), Some(2), asset::MeshChoice::Float);
        let a = ivga::format::open_file(&path).unwrap();
        assert_eq!(a.header().version_minor, 3);
        let kinds: Vec<ChunkKind> = a.toc().iter().map(|e| e.kind).collect();
        assert!(!kinds.contains(&ChunkKind::TilePage));
        assert!(kinds.contains(&ChunkKind::CompactTilePage));
        assert!(a.verify().is_empty(), "{:?}", a.verify());
        let e = worst_angle(&plain, &path);
        assert!(e < bound(codec), "{}: {e}", codec.name());
        let b = a
            .metadata()
            .unwrap()
            .build_params("t")
            .unwrap()
            .bake
            .unwrap();
        assert_eq!(b.tile_codec.as_deref(), Some(codec.name()));
        assert_eq!(b.tile_mips, Some(MipsParam::Count(2)));
        // Levels 6, 3, 2 and each level's image.
        for id in a.tile_pages() {
            let h = a.compact_tile_header(id).unwrap().unwrap();
            assert_eq!((h.codec, h.levels, h.resolution), (codec, 3, 6));
            for l in 0..3 {
                let img = a.tile_level_image(id, l).unwrap();
                assert_eq!(img.resolution, level_resolution(6, l));
                let per_texel = match img.format {
                    LevelFormat::Bc5Local => 1,
                    LevelFormat::Oct16 => 4,
                };
                assert_eq!(img.bytes.len() as u32, per_texel * img.width * img.height);
                assert_eq!(
                    img.format == LevelFormat::Bc5Local,
                    codec == TexelCodec::Bc5
                );
            }
            assert!(a.tile_level_image(id, 3).is_err());
        }
    }
}

/// The local codecs encode against the mesh a reader decodes: with a
/// compact mesh, its quantised positions and OCT16 normals.
#[test]
fn local_codecs_over_a_compact_mesh_and_all_mips() {
    let dir = tempfile::tempdir().unwrap();
    let compact = asset::MeshChoice::Compact {
        step_cells: 1.0 / 256.0,
    };
    let (plain, local) = (dir.path().join("p.ivga"), dir.path().join("l.ivga"));
    build(&plain, None, None, compact);
    build(&local, Some(TexelCodec::LocalOct8), Some(u8::MAX), compact);
    let e = worst_angle(&plain, &local);
    assert!(e < bound(TexelCodec::LocalOct8), "{e}");
    let a = ivga::format::open_file(&local).unwrap();
    let id = a.tile_pages()[0];
    // 6, 3, 2, 1.
    assert_eq!(a.compact_tile_header(id).unwrap().unwrap().levels, 4);
    let b = a
        .metadata()
        .unwrap()
        .build_params("t")
        .unwrap()
        .bake
        .unwrap();
    assert_eq!(
        b.tile_mips,
        Some(MipsParam::All(ivga::format::params::AllTag::All))
    );
}

/// `ivga bake` without --tile-codec writes the codec and mips the asset
/// had; with one, the one given.
#[test]
fn rebake_keeps_the_asset_codec() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("s.ivga");
    build(
        &src,
        Some(TexelCodec::Bc5),
        Some(1),
        asset::MeshChoice::Float,
    );
    let rebake = |name: &str, tiles: TileChoice| {
        let out = dir.path().join(name);
        asset::rebake(
            &RebakeOptions {
                asset: src.clone(),
                scans: statue(),
                bake: bake_options(),
                output: output(out.clone(), tiles, asset::MeshChoice::Float),
            },
            &NoProgress,
        )
        .unwrap();
        let a = ivga::format::open_file(&out).unwrap();
        a.compact_tile_header(a.tile_pages()[0]).unwrap()
    };
    let h = rebake("kept.ivga", TileChoice::default()).unwrap();
    assert_eq!((h.codec, h.levels), (TexelCodec::Bc5, 2));
    let h = rebake(
        "oct8.ivga",
        TileChoice {
            codec: Some(TexelCodec::Oct8),
            mips: None,
        },
    )
    .unwrap();
    assert_eq!((h.codec, h.levels), (TexelCodec::Oct8, 2));
    let plain = TileChoice {
        codec: Some(TexelCodec::Oct16),
        mips: Some(0),
    };
    assert!(
        rebake("plain.ivga", plain).is_none(),
        "oct16 without mips is TILE"
    );
}

/// The appearance of a local-oct8 asset against the OCT16 asset of the
/// same build, pixel by pixel, within what local-oct8's angular error
/// predicts. Shading is Lambertian (`render::shade`): channel `k` of a
/// pixel is `rho_k / pi x sum_i E_ik max(0, n . l_i)` plus ambient, so a
/// normal moved by `d` radians moves it by at most `rho_k / pi x sum_i
/// E_ik x d` (the chord is shorter than the arc, `max(0, .)` is
/// 1-Lipschitz, the `l_i` are unit). The renderer's normal is the bilinear
/// blend `b` of four texels each within the codec's bound `e`,
/// renormalised: it moves by at most `2 e / |b|`, and `|b| >= 1/2` when
/// the four texels are within 120 degrees of each other, so `d <= 4 e`.
/// The pixel's ΔE 1976 is then at most the largest ΔE from its colour to
/// a corner of that box of colours (Lab is smooth at this scale; 5% for
/// its curvature).
#[test]
fn appearance_of_local_oct8_is_within_its_angular_error() {
    use ivga::render::appearance::{appearance, AppearanceOptions};
    use ivga::render::color::{delta_e76, linear_to_lab};
    use ivga::render::compare::{compare, PixelDiff};

    let dir = tempfile::tempdir().unwrap();
    let (plain, local) = (dir.path().join("p.ivga"), dir.path().join("l.ivga"));
    build(&plain, None, None, asset::MeshChoice::Float);
    build(
        &local,
        Some(TexelCodec::LocalOct8),
        None,
        asset::MeshChoice::Float,
    );
    let opts = AppearanceOptions {
        width: 160,
        height: 160,
        ..Default::default()
    };
    let scan = ivga::scan::open(Path::new(SCAN), &Default::default()).unwrap();
    let render = |p: &Path| appearance(p, &[&*scan], &opts, &NoProgress).unwrap();
    let (a, b) = (render(&plain), render(&local));
    assert_eq!(a.camera, b.camera);
    let diff = compare(&a.mesh_image, &b.mesh_image).unwrap();

    let d = 4.0 * bound(TexelCodec::LocalOct8);
    let l = &a.lighting;
    let step: [f32; 3] = std::array::from_fn(|k| {
        let e: f32 = l.lights.iter().map(|x| x.irradiance[k]).sum();
        l.albedo[k] / std::f32::consts::PI * e * d
    });
    let (mut n, mut moved, mut sum, mut sum_bound) = (0, 0, 0.0, 0.0);
    for (p, c) in diff.pixels.iter().zip(&a.mesh_image.pixels) {
        let (PixelDiff::Both(de), Some(c)) = (p, c) else {
            continue;
        };
        let lab = linear_to_lab(*c);
        let predicted = (0..8)
            .map(|corner| {
                let q: [f32; 3] = std::array::from_fn(|k| {
                    let sign = if corner >> k & 1 == 1 { 1.0 } else { -1.0 };
                    (c[k] + sign * step[k]).max(0.0)
                });
                delta_e76(lab, linear_to_lab(q))
            })
            .fold(0.0, f64::max)
            * 1.05;
        assert!(
            f64::from(*de) <= predicted,
            "ΔE {de} > {predicted} at {c:?}"
        );
        n += 1;
        moved += usize::from(*de > 0.0);
        sum += f64::from(*de);
        sum_bound += predicted;
    }
    eprintln!(
        "{n} pixels: mean ΔE {:.4} (bound {:.4}), {moved} changed",
        sum / n as f64,
        sum_bound / n as f64
    );
    assert!(n > 1000, "{n} pixels compared");
    assert!(
        moved > 0,
        "the codec changed no pixel: the test would prove nothing"
    );
    assert!(
        sum <= sum_bound,
        "mean ΔE {} > {}",
        sum / n as f64,
        sum_bound / n as f64
    );
}

mod common;
use common::ivga;

/// The command line end to end on a local-oct8 asset with mips: `build`
/// writes it, `info` names the chunks, `verify` passes it and finds a
/// flipped byte, `extract --tiles` reads its pages, and `light` copies
/// them as they were stored.
#[test]
fn the_commands_read_compact_pages() {
    let dir = tempfile::tempdir().unwrap();
    let path = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let asset = path("a.ivga");
    let ok = |args: &[&str]| {
        let r = ivga(args);
        assert!(
            r.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        String::from_utf8_lossy(&r.stdout).to_string()
    };
    ok(&[
        "-q",
        "build",
        SCAN,
        "--cell",
        "0.05",
        "--tile-res",
        "6",
        "--tile-codec",
        "local-oct8",
        "--tile-mips",
        "1",
        "-o",
        &asset,
    ]);
    assert!(ok(&["info", &asset]).contains("compact normal-map tiles"));
    ok(&["verify", &asset]);
    ok(&["-q", "extract", &asset, "--tiles", &path("tiles")]);
    let pngs = std::fs::read_dir(path("tiles")).unwrap().count();
    assert!(pngs > 0);

    let scene = path("scene.toml");
    std::fs::write(
        &scene,
        format!(
            "[[object]]\nname = \"statue\"\nasset = \"{asset}\"\n\
             [[light]]\ntype = \"sky\"\nradiance = [1, 1, 1]\n"
        ),
    )
    .unwrap();
    ok(&["-q", "light", &scene, "-o", &path("lit"), "--samples", "2"]);
    let before = ivga::format::open_file(Path::new(&asset)).unwrap();
    let after = ivga::format::open_file(&dir.path().join("lit/statue.ivga")).unwrap();
    assert_eq!(after.header().version_minor, 3);
    let stored = |a: &ivga::format::Asset<ivga::format::FileSource>| {
        a.toc()
            .iter()
            .filter(|e| e.kind == ChunkKind::CompactTilePage)
            .map(|e| a.stored_bytes(e).unwrap())
            .collect::<Vec<_>>()
    };
    assert!(!stored(&before).is_empty());
    assert_eq!(stored(&before), stored(&after));
    assert!(after.verify().is_empty());

    // One byte of the first page's stored bytes flipped: verify names it.
    let e = before
        .toc()
        .iter()
        .find(|e| e.kind == ChunkKind::CompactTilePage)
        .unwrap()
        .raw;
    let mut bytes = std::fs::read(&asset).unwrap();
    bytes[e.offset as usize + 3] ^= 0x10;
    let bad = path("bad.ivga");
    std::fs::write(&bad, &bytes).unwrap();
    let r = ivga(&["verify", &bad]);
    assert!(!r.status.success());
    let msg = String::from_utf8_lossy(&r.stdout).to_string() + &String::from_utf8_lossy(&r.stderr);
    assert!(msg.contains("TILC"), "{msg}");
}

/// A `TILE` and a `TILC` of one page id are a duplicate (spec 7.9).
#[test]
fn tile_and_tilc_of_one_page_are_refused() {
    use ivga::format::tiles::compact;
    use ivga::format::{AssetWriter, WriteOptions};
    let m = ivga::format::example::metadata(&ivga::format::example::ExampleParams::GOLDEN);
    let page = ivga::format::TilePage {
        page: 0,
        resolution: 2,
        texels: vec![[32768, 32768]; 8],
    };
    let mut w = AssetWriter::in_memory(WriteOptions::default());
    w.write_metadata(&m).unwrap();
    w.write_tile_page(&page).unwrap();
    let p = compact::encode(&page, TexelCodec::Oct8, 0, &[]);
    w.add_chunk(*b"TILC", 0, true, &p).unwrap();
    let bytes = w.finish_to_vec().unwrap();
    let e = ivga::format::Asset::open(bytes.as_slice()).unwrap_err();
    assert!(e.to_string().contains("ident 0"), "{e}");
}

/// A local-codec page in a file without a mesh decodes against flat
/// frames: no triangle names its slots (spec 7.9).
#[test]
fn a_local_page_without_a_mesh_uses_flat_frames() {
    use ivga::format::tiles::codec::TileFrame;
    use ivga::format::tiles::compact;
    use ivga::format::{AssetWriter, WriteOptions};
    let m = ivga::format::example::metadata(&ivga::format::example::ExampleParams::GOLDEN);
    let n = [0.3f32, -0.2, 0.93];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let page = ivga::format::TilePage {
        page: 5,
        resolution: 3,
        texels: vec![oct::encode(n.map(|x| x / l)); 18],
    };
    let mut w = AssetWriter::in_memory(WriteOptions::default());
    w.write_metadata(&m).unwrap();
    let frames = vec![TileFrame::FLAT; 2];
    let p = compact::encode(&page, TexelCodec::LocalOct8, 0, &frames);
    w.add_chunk(*b"TILC", 5, true, &p).unwrap();
    let bytes = w.finish_to_vec().unwrap();
    let a = ivga::format::Asset::open(bytes.as_slice()).unwrap();
    let back = a.tile_page(5).unwrap();
    for (x, y) in page.texels.iter().zip(&back.texels) {
        assert!(angle(oct::decode(*x), oct::decode(*y)) < bound(TexelCodec::LocalOct8));
    }
}
