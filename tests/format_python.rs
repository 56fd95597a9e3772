//! The independent Python reader (`tools/ivga_read.py`, written from the
//! spec alone) must read exactly what the Rust reader reads from generated
//! assets, and refuse the same damaged files. Where they disagree the spec
//! is ambiguous and is fixed first. Needs a python with numpy and
//! zstandard: `IVGA_PYTHON` names it (`tools/test.sh` sets it to the venv
//! that `tools/setup/python.sh` makes under `target/`), `python3` on PATH
//! otherwise; without them this test fails, it does not skip.

use std::path::Path;
use std::process::Command;

use ivga::format::example::{self, ExampleParams};
use ivga::format::tiles::codec::{angle, TexelCodec};
use ivga::format::{
    oct, Asset, AssetWriter, ChunkKind, GridData, MeshCodec, Precision, TileEncoding, TilePage,
    WriteOptions,
};
use serde_json::Value;

const READER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/ivga_read.py");

/// The interpreter: `IVGA_PYTHON`, else `python3` on PATH.
fn python() -> String {
    std::env::var("IVGA_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

fn require_python() {
    let ok = Command::new(python())
        .args(["-c", "import numpy, zstandard"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{} with numpy and zstandard is needed by {READER}; run tools/test.sh, \
         or set IVGA_PYTHON to the path that tools/setup/python.sh prints",
        python()
    );
}

fn python_read(path: &Path) -> Result<Value, String> {
    let out = Command::new(python())
        .arg(READER)
        .arg("--json")
        .arg(path)
        .output()
        .expect("running python3");
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(serde_json::from_slice(&out.stdout).expect("ivga_read.py printed invalid JSON"))
}

fn f32s(v: &Value) -> Vec<f32> {
    fn walk(v: &Value, out: &mut Vec<f32>) {
        match v {
            Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            Value::Number(n) => out.push(n.as_f64().unwrap() as f32),
            Value::Bool(b) => out.push(f32::from(u8::from(*b))),
            _ => panic!("unexpected JSON {v}"),
        }
    }
    let mut out = Vec::new();
    walk(v, &mut out);
    out
}

fn u64s(v: &Value) -> Vec<u64> {
    fn walk(v: &Value, out: &mut Vec<u64>) {
        match v {
            Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            Value::Number(n) => out.push(n.as_u64().unwrap()),
            _ => panic!("unexpected JSON {v}"),
        }
    }
    let mut out = Vec::new();
    walk(v, &mut out);
    out
}

fn compare_grid(py: &Value, g: &GridData, what: &str) {
    let valid: Vec<f32> = g.valid.iter().map(|&v| f32::from(u8::from(v))).collect();
    assert_eq!(f32s(&py["valid"]), valid, "{what}: validity");
    match &g.full {
        Some((p, v)) => {
            let want = if *p == Precision::F16 { "f16" } else { "f32" };
            assert_eq!(py["precision"], want, "{what}: precision");
            assert_eq!(&f32s(&py["full"]), v, "{what}: full vectors");
        }
        None => assert!(py.get("full").is_none(), "{what}: full form"),
    }
    match &g.compact {
        Some(c) => {
            let colours: Vec<f32> = c.iter().flat_map(|v| v.colour).collect();
            let dirs: Vec<u64> = c.iter().flat_map(|v| v.direction.map(u64::from)).collect();
            assert_eq!(
                f32s(&py["compact_colour"]),
                colours,
                "{what}: compact colours"
            );
            assert_eq!(
                u64s(&py["compact_direction"]),
                dirs,
                "{what}: compact directions"
            );
        }
        None => assert!(py.get("compact_colour").is_none(), "{what}: compact form"),
    }
}

/// Everything the Rust reader sees, compared with the Python reader's JSON.
/// A `TILC` page: Python's level-0 normals (float64, its own frames)
/// against Rust's page (f32 frames, then OCT16): within OCT16's rounding
/// (1e-4 rad) and the frames' f32 rounding, and for BC5 one unit of 255 in
/// each channel more, the rounding of a BC4 palette entry that decoders
/// may do differently (the spec leaves it to them), `2 sqrt(2) / 255`.
fn compare_compact(id: u32, codec: TexelCodec, t: &TilePage, pt: &Value) {
    let normals = f32s(&pt["normals"]);
    assert_eq!(normals.len(), 3 * t.texels.len(), "page {id}");
    let bound = match codec {
        TexelCodec::Bc5 => 2.0 * 2f32.sqrt() / 255.0 + 3e-4,
        _ => 3e-4,
    };
    for (k, q) in t.texels.iter().enumerate() {
        let n = [normals[3 * k], normals[3 * k + 1], normals[3 * k + 2]];
        let e = angle(n, oct::decode(*q));
        assert!(
            e <= bound,
            "page {id} ({}) texel {k}: {e} > {bound}",
            codec.name()
        );
    }
}

fn compare(bytes: &[u8], py: &Value) {
    let a = Asset::open(bytes).unwrap();
    let h = a.header();
    assert_eq!(py["header"]["file_length"], h.file_length);
    assert_eq!(py["header"]["toc_offset"], h.toc_offset);
    assert_eq!(py["header"]["version_minor"], h.version_minor);
    for (e, p) in a.toc().iter().zip(py["toc"].as_array().unwrap()) {
        assert_eq!(p["type"], ivga::format::raw::kind_name(e.raw.kind));
        for (k, v) in [
            ("ident", u64::from(e.raw.ident)),
            ("offset", e.raw.offset),
            ("stored_size", e.raw.stored_size),
            ("raw_size", e.raw.raw_size),
            ("crc32c", u64::from(e.raw.crc32c)),
            ("codec", u64::from(e.raw.codec)),
        ] {
            assert_eq!(p[k], v, "chunk {} {k}", e.index);
        }
    }
    assert_eq!(py["toc"].as_array().unwrap().len(), a.toc().len());
    assert_eq!(
        py["metadata"],
        serde_json::to_value(a.metadata().unwrap()).unwrap()
    );

    let m = a.mesh().unwrap();
    let pm = &py["mesh"];
    assert_eq!(f32s(&pm["positions"]), m.positions.as_flattened());
    if a.toc().iter().any(|e| e.kind == ChunkKind::CompactMesh) {
        // OCT16 normals (section 7.8): the readers may differ by the f32
        // rounding of the normalisation, a few ulp, as for texels.
        let normals = f32s(&pm["normals"]);
        assert_eq!(normals.len(), 3 * m.normals.len());
        for (k, (p, r)) in normals.iter().zip(m.normals.as_flattened()).enumerate() {
            assert!((p - r).abs() < 1e-6, "normal component {k}: {p} vs {r}");
        }
    } else {
        assert_eq!(f32s(&pm["normals"]), m.normals.as_flattened());
    }
    let idx: Vec<u64> = m
        .triangles
        .as_flattened()
        .iter()
        .map(|&i| u64::from(i))
        .collect();
    assert_eq!(u64s(&pm["indices"]), idx);
    let tiles: Vec<u64> = m
        .tiles
        .iter()
        .flat_map(|t| [t.page, t.slot].map(u64::from))
        .collect();
    assert_eq!(u64s(&pm["tiles"]), tiles);
    let colours: Option<Vec<u64>> = m
        .colours
        .as_ref()
        .map(|c| c.as_flattened().iter().map(|&x| u64::from(x)).collect());
    assert_eq!(pm["colours"].is_null(), colours.is_none());
    if let Some(c) = colours {
        assert_eq!(u64s(&pm["colours"]), c);
    }

    assert_eq!(py["tiles"].as_object().unwrap().len(), a.tile_pages().len());
    for id in a.tile_pages() {
        let t = a.tile_page(id).unwrap();
        let pt = &py["tiles"][id.to_string()];
        assert_eq!(pt["resolution"], t.resolution);
        if let Some(h) = a.compact_tile_header(id).unwrap() {
            compare_compact(id, h.codec, &t, pt);
            continue;
        }
        let texels: Vec<u64> = t.texels.iter().flat_map(|q| q.map(u64::from)).collect();
        assert_eq!(u64s(&pt["texels"]), texels, "page {id} texels");
        // Both decode OCT16 in f32 by the spec's formula; they may differ
        // by f32 rounding of the normalisation, a few ulp.
        let normals = f32s(&pt["normals"]);
        for (k, q) in t.texels.iter().enumerate() {
            let n = oct::decode(*q);
            for c in 0..3 {
                assert!(
                    (normals[3 * k + c] - n[c]).abs() < 1e-6,
                    "page {id} texel {k}"
                );
            }
        }
    }
    for id in a.grids3() {
        let g = a.grid3(id).unwrap();
        let pg = &py["grids3"][id.to_string()];
        assert_eq!(u64s(&pg["dims"]), g.dims.map(u64::from));
        assert_eq!(f32s(&pg["origin"]), g.origin);
        assert_eq!(f32s(&pg["spacing"]), g.spacing);
        compare_grid(pg, &g.data, "GRD3");
    }
    for id in a.grids2() {
        let g = a.grid2(id).unwrap();
        let pg = &py["grids2"][id.to_string()];
        assert_eq!(u64s(&pg["dims"]), g.dims.map(u64::from));
        for (k, v) in [
            ("origin", g.origin),
            ("axis_u", g.axis_u),
            ("axis_v", g.axis_v),
            ("normal", g.normal),
        ] {
            assert_eq!(f32s(&pg[k]), v, "GRD2 {k}");
        }
        assert_eq!(f32s(&pg["spacing"]), g.spacing);
        compare_grid(pg, &g.data, "GRD2");
    }
    match a.preview().unwrap() {
        Some(p) => assert_eq!(py["preview"], p.png.len()),
        None => assert!(py["preview"].is_null()),
    }
}

#[test]
fn python_reader_agrees_with_rust_reader() {
    require_python();
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("golden", ExampleParams::GOLDEN, Some(19)),
        ("raw", ExampleParams::GOLDEN, None),
        (
            "f32-dragon-grid",
            ExampleParams {
                mesh_side: 9,
                tile_resolution: 8,
                tiles_per_page: 32,
                grid3_dims: [13, 14, 10],
                grid2_dims: [5, 4],
                full: Some(Precision::F32),
                compact: false,
                preview: false,
            },
            Some(3),
        ),
        (
            "compact-only",
            ExampleParams {
                full: None,
                grid2_dims: [3, 3],
                ..ExampleParams::GOLDEN
            },
            Some(3),
        ),
    ];
    for (name, p, level) in cases {
        let bytes = example::bytes(&p, level).unwrap();
        let path = dir.path().join(format!("{name}.ivga"));
        std::fs::write(&path, &bytes).unwrap();
        let py = python_read(&path)
            .unwrap_or_else(|e| panic!("{name}: ivga_read.py refused a valid file: {e}"));
        compare(&bytes, &py);
    }
}

/// The compact mesh (`MSHC`, 1.2): the Python reader decodes
/// meshoptimizer's vertex and index codecs from their published bitstream
/// and must give the Rust reader's mesh bit for bit (normals to a few ulp),
/// with colours and implied slots and without either.
#[test]
fn python_reader_agrees_on_the_compact_mesh() {
    require_python();
    let dir = tempfile::tempdir().unwrap();
    for (name, colours, reversed_slots, step) in [
        ("compact-colours-implied", true, false, 1.0 / 256.0),
        ("compact-plain-explicit", false, true, 1.0 / 16.0),
    ] {
        let p = ExampleParams::GOLDEN;
        let mut m = example::mesh(&p);
        if !colours {
            m.colours = None;
        }
        if reversed_slots {
            m.tiles.reverse();
        }
        let mut w = AssetWriter::in_memory(WriteOptions::default())
            .with_mesh_codec(MeshCodec::Compact { step });
        w.write_metadata(&example::metadata(&p)).unwrap();
        w.write_mesh(&m).unwrap();
        let pages = example::tile_pages(&p, &example::mesh(&p));
        for page in &pages {
            w.write_tile_page(page).unwrap();
        }
        let bytes = w.finish_to_vec().unwrap();
        let path = dir.path().join(format!("{name}.ivga"));
        std::fs::write(&path, &bytes).unwrap();
        let py = python_read(&path)
            .unwrap_or_else(|e| panic!("{name}: ivga_read.py refused a valid file: {e}"));
        compare(&bytes, &py);
    }
}

/// The compact tile pages (`TILC`, 1.3): the Python reader decodes every
/// codec, BC5 blocks included, against frames it builds from the mesh
/// itself, and gives the Rust reader's normals; the golden file too.
#[test]
fn python_reader_agrees_on_compact_tiles() {
    require_python();
    let dir = tempfile::tempdir().unwrap();
    let golden = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/golden/v1.3-compact-tiles.ivga"
    );
    let py = python_read(Path::new(golden)).unwrap();
    compare(&std::fs::read(golden).unwrap(), &py);
    for codec in TexelCodec::ALL {
        for mesh in [MeshCodec::Float, MeshCodec::Compact { step: 1.0 / 64.0 }] {
            let p = ExampleParams::GOLDEN;
            let m = example::mesh(&p);
            let mut w = AssetWriter::in_memory(WriteOptions::default())
                .with_mesh_codec(mesh)
                .with_tile_encoding(TileEncoding { codec, mips: 1 });
            w.write_metadata(&example::metadata(&p)).unwrap();
            w.write_mesh(&m).unwrap();
            for page in &example::tile_pages(&p, &m) {
                w.write_tile_page(page).unwrap();
            }
            let bytes = w.finish_to_vec().unwrap();
            let path = dir.path().join(format!("{}.ivga", codec.name()));
            std::fs::write(&path, &bytes).unwrap();
            let py = python_read(&path).unwrap_or_else(|e| {
                panic!("{}: ivga_read.py refused a valid file: {e}", codec.name())
            });
            compare(&bytes, &py);
        }
    }
}

/// Both readers refuse the same damage: a sample of bit flips, a cut, a
/// higher major version, a reserved header bit.
#[test]
fn python_reader_refuses_what_rust_refuses() {
    require_python();
    let dir = tempfile::tempdir().unwrap();
    let g = example::bytes(&ExampleParams::GOLDEN, Some(19)).unwrap();
    let mut damaged: Vec<Vec<u8>> = (0..g.len())
        .step_by(331)
        .map(|i| {
            let mut d = g.clone();
            d[i] ^= 1 << (i % 8);
            d
        })
        .collect();
    damaged.push(g[..g.len() - 1].to_vec());
    let mut v2 = g.clone();
    v2[8] = 2;
    damaged.push(v2);
    for (k, d) in damaged.iter().enumerate() {
        let rust_ok = Asset::open(d.as_slice())
            .map(|a| a.verify().is_empty())
            .unwrap_or(false);
        assert!(!rust_ok, "case {k}");
        let path = dir.path().join(format!("damaged-{k}.ivga"));
        std::fs::write(&path, d).unwrap();
        assert!(
            python_read(&path).is_err(),
            "ivga_read.py accepted damaged case {k}"
        );
    }
}

/// One extra chunk: type, ident, flags, codec, stored bytes (raw size 16).
type Extra = ([u8; 4], u32, u16, u8, Vec<u8>);

/// A file of one META chunk (`meta`: stored bytes, codec, raw size) and
/// the `extra` chunks, every CRC right.
fn assemble(meta: (&[u8], u8, u64), extra: &[Extra]) -> Vec<u8> {
    use ivga::format::crc32c::crc32c;
    use ivga::format::raw::*;
    let mut out = vec![0u8; HEADER_SIZE];
    let mut toc = Vec::new();
    let mut push = |kind, ident, flags, codec, stored: &[u8], raw_size, out: &mut Vec<u8>| {
        toc.push(RawTocEntry {
            kind,
            flags,
            codec,
            unused: 0,
            ident,
            crc32c: crc32c(stored),
            offset: out.len() as u64,
            stored_size: stored.len() as u64,
            raw_size,
        });
        out.extend_from_slice(stored);
    };
    push(
        KIND_META,
        0,
        CHUNK_FLAG_REQUIRED,
        meta.1,
        meta.0,
        meta.2,
        &mut out,
    );
    for (kind, ident, flags, codec, stored) in extra {
        push(*kind, *ident, *flags, *codec, stored, 16, &mut out);
    }
    let toc_offset = out.len() as u64;
    let tb: Vec<u8> = toc.iter().flat_map(|e| e.to_bytes()).collect();
    out.extend_from_slice(&tb);
    let h = RawHeader::new(out.len() as u64, toc_offset, toc.len() as u32, crc32c(&tb));
    out[..HEADER_SIZE].copy_from_slice(&h.to_bytes());
    out
}

/// Issue 22, item 14: the cases where the spec was silent or ambiguous
/// and the two readers could differ, now settled by the spec: both accept
/// an optional chunk of an unknown codec (skipped, section 8), a frame
/// with a window above libzstd's default (section 9.2) and duplicates of
/// an unknown type (section 5); both refuse a META with a byte-order mark
/// or without a required member (section 7.1) and a skippable frame as a
/// chunk (section 6).
#[test]
fn python_and_rust_agree_on_the_settled_edge_cases() {
    require_python();
    let dir = tempfile::tempdir().unwrap();
    let json = example::metadata(&ExampleParams::GOLDEN).encode().unwrap();
    let raw = |m: &[u8]| (m.to_vec(), 0u8, m.len() as u64);
    // One zstd frame: content size, window 2^30, one raw block.
    let mut wide = vec![0x28, 0xb5, 0x2f, 0xfd, 0xc0, 20 << 3];
    wide.extend_from_slice(&(json.len() as u64).to_le_bytes());
    let v = (json.len() as u32) << 3 | 1;
    wide.extend_from_slice(&[v as u8, (v >> 8) as u8, (v >> 16) as u8]);
    wide.extend_from_slice(&json);
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend_from_slice(&json);
    let unitless =
        br#"{"tool_version":"t","origin":[0,0,0],"bounds":{"min":[0,0,0],"max":[1,1,1]}}"#;
    // A skippable frame (magic 0x184D2A50) of 4 bytes.
    let skippable = vec![0x50, 0x2a, 0x4d, 0x18, 4, 0, 0, 0, 1, 2, 3, 4];
    let later = || b"a later codec".to_vec();
    let cases: Vec<(&str, Vec<u8>, bool)> = vec![
        (
            "optional chunk of an unknown codec",
            {
                let (m, c, n) = raw(&json);
                assemble((&m, c, n), &[(*b"TILE", 7, 0, 9, later())])
            },
            true,
        ),
        (
            "window of 2^30",
            assemble((&wide, 1, json.len() as u64), &[]),
            true,
        ),
        (
            "two chunks of one unknown type",
            {
                let (m, c, n) = raw(&json);
                let x = b"sixteen bytes!!!".to_vec();
                assemble(
                    (&m, c, n),
                    &[(*b"XTRA", 0, 0, 0, x.clone()), (*b"XTRA", 0, 0, 0, x)],
                )
            },
            true,
        ),
        (
            "META with a byte-order mark",
            {
                let (m, c, n) = raw(&bom);
                assemble((&m, c, n), &[])
            },
            false,
        ),
        (
            "META without units",
            {
                let (m, c, n) = raw(unitless);
                assemble((&m, c, n), &[])
            },
            false,
        ),
        (
            "a skippable frame as the stored bytes",
            assemble((&skippable, 1, json.len() as u64), &[]),
            false,
        ),
    ];
    for (k, (what, bytes, ok)) in cases.iter().enumerate() {
        let rust = Asset::open(bytes.as_slice())
            .map_err(|e| e.to_string())
            .and_then(|a| match a.verify().into_iter().next() {
                Some(f) => Err(f.to_string()),
                None => Ok(()),
            });
        assert_eq!(rust.is_ok(), *ok, "ivga on {what}: {rust:?}");
        let path = dir.path().join(format!("case-{k}.ivga"));
        std::fs::write(&path, bytes).unwrap();
        let py = python_read(&path);
        assert_eq!(py.is_ok(), *ok, "ivga_read.py on {what}: {:?}", py.err());
    }
}
