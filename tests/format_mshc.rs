//! The compact mesh (`MSHC`, format 1.2): what it keeps of a mesh (the
//! triangle order, each triangle's corner order and tile address, positions
//! within `step x sqrt(3) / 2`, OCT16 normals), the version it makes a file,
//! and that every damaged or hostile payload is refused cleanly.

use ivga::format::example::{self, ExampleParams};
use ivga::format::raw::{KIND_MSHC, VERSION_MINOR, VERSION_MINOR_COMPACT_MESH};
use ivga::format::{
    mesh_codec, oct, Asset, AssetWriter, ChunkRef, FormatError, Mesh, MeshCodec, TileAddress,
    WriteOptions,
};

const CHUNK: ChunkRef = ChunkRef {
    index: 1,
    kind: KIND_MSHC,
    ident: 0,
    offset: 0,
};
const CAP: u64 = 1 << 32;

fn mesh() -> Mesh {
    example::mesh(&ExampleParams::GOLDEN)
}

fn step(m: &Mesh) -> f32 {
    // The golden example's cell is its grid spacing; a 256th of the mesh's
    // edge length stands in for it here.
    let edge = m.positions.iter().map(|p| p[0]).fold(0.0f32, f32::max);
    edge / 256.0
}

/// The decoded mesh is the original with its vertices permuted: the same
/// triangles in the same order and corner order, tile addresses and
/// colours, positions within the bound, normals as OCT16 gives them.
fn assert_same_up_to_bound(m: &Mesh, d: &Mesh, step: f32) {
    assert_eq!(d.positions.len(), m.positions.len());
    assert_eq!(d.triangles.len(), m.triangles.len());
    assert_eq!(d.tiles, m.tiles);
    let bound = mesh_codec::max_error(step) * 1.0001;
    for (t, (a, b)) in m.triangles.iter().zip(&d.triangles).enumerate() {
        for k in 0..3 {
            let (i, j) = (a[k] as usize, b[k] as usize);
            let p = m.positions[i];
            let q = d.positions[j];
            let e = (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f32>().sqrt();
            assert!(e <= bound, "triangle {t} corner {k}: error {e} > {bound}");
            assert_eq!(d.normals[j], oct::decode(oct::encode(m.normals[i])));
            if let (Some(c), Some(dc)) = (&m.colours, &d.colours) {
                assert_eq!(dc[j], c[i]);
            }
        }
    }
}

#[test]
fn round_trip_keeps_triangles_tiles_and_the_bound() {
    let m = mesh();
    let s = step(&m);
    let p = mesh_codec::encode(&m, s).unwrap();
    let d = mesh_codec::decode(CHUNK, &p, CAP).unwrap();
    assert_same_up_to_bound(&m, &d, s);
    // The example's pages are filled in triangle order: slots implied.
    assert_eq!(p[8] & 2, 2);
}

#[test]
fn explicit_slots_and_no_colours_round_trip() {
    let mut m = mesh();
    m.colours = None;
    m.tiles.reverse();
    m.tiles[3] = TileAddress::NONE;
    let s = step(&m) * 4.0;
    let p = mesh_codec::encode(&m, s).unwrap();
    assert_eq!(p[8], 0, "neither colours nor implied slots");
    let d = mesh_codec::decode(CHUNK, &p, CAP).unwrap();
    assert!(d.colours.is_none());
    assert_same_up_to_bound(&m, &d, s);
}

#[test]
fn empty_mesh_round_trips() {
    let m = Mesh::default();
    let p = mesh_codec::encode(&m, 0.5).unwrap();
    assert_eq!(mesh_codec::decode(CHUNK, &p, CAP).unwrap(), m);
}

#[test]
fn writer_sets_version_1_2_only_with_a_compact_mesh() {
    let p = ExampleParams::GOLDEN;
    let float = example::bytes(&p, Some(19)).unwrap();
    assert_eq!(
        Asset::open(float.as_slice())
            .unwrap()
            .header()
            .version_minor,
        VERSION_MINOR
    );
    let m = example::mesh(&p);
    let s = step(&m);
    let mut w = AssetWriter::in_memory(WriteOptions::default())
        .with_mesh_codec(MeshCodec::Compact { step: s });
    example::write(&mut w, &p).unwrap();
    let compact = w.finish_to_vec().unwrap();
    let a = Asset::open(compact.as_slice()).unwrap();
    assert_eq!(a.header().version_minor, VERSION_MINOR_COMPACT_MESH);
    assert!(a.has_mesh());
    assert!(a.verify().is_empty(), "{:?}", a.verify());
    assert_same_up_to_bound(&m, &a.mesh().unwrap(), s);
    assert!(compact.len() < float.len());
}

#[test]
fn truncated_at_every_length_is_refused() {
    let m = mesh();
    let p = mesh_codec::encode(&m, step(&m)).unwrap();
    for n in 0..p.len() {
        assert!(
            mesh_codec::decode(CHUNK, &p[..n], CAP).is_err(),
            "cut at {n} of {}",
            p.len()
        );
    }
}

/// Rewrites the header's counts and stream lengths.
fn set_u32(p: &mut [u8], at: usize, v: u32) {
    p[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn every_byte_changed_is_refused_or_decodes_in_range() {
    // meshoptimizer's decoders may turn damage into garbage: whatever
    // decodes must still index inside the mesh and be finite.
    let mut m = mesh();
    m.positions.truncate(64);
    m.normals.truncate(64);
    m.colours = None;
    m.triangles.retain(|t| t.iter().all(|&i| i < 64));
    m.tiles.truncate(m.triangles.len());
    let p = mesh_codec::encode(&m, 0.01).unwrap();
    for at in 0..p.len() {
        for x in [0x00, 0xff, p[at] ^ 0x55] {
            let mut q = p.clone();
            q[at] = x;
            if let Ok(d) = mesh_codec::decode(CHUNK, &q, CAP) {
                let v = d.positions.len() as u32;
                assert!(d.triangles.iter().flatten().all(|&i| i < v), "byte {at}");
                assert!(d.positions.iter().flatten().all(|x| x.is_finite()));
            }
        }
    }
}

#[test]
fn indices_out_of_range_are_refused() {
    let m = mesh();
    let mut p = mesh_codec::encode(&m, step(&m)).unwrap();
    // One vertex fewer: the vertex stream no longer matches either, but the
    // index check must be what a decoder meets if the records decode.
    let v = u32::from_le_bytes(p[0..4].try_into().unwrap());
    set_u32(&mut p, 0, v - 1);
    assert!(mesh_codec::decode(CHUNK, &p, CAP).is_err());
}

#[test]
fn counts_that_would_allocate_too_much_are_refused_before_allocating() {
    let m = mesh();
    let mut p = mesh_codec::encode(&m, step(&m)).unwrap();
    set_u32(&mut p, 0, u32::MAX);
    set_u32(&mut p, 4, u32::MAX);
    match mesh_codec::decode(CHUNK, &p, CAP) {
        Err(FormatError::TooLarge { .. }) => {}
        other => panic!("expected TooLarge, got {other:?}"),
    }
    // Within the cap, but more triangles than the index stream can hold.
    let mut p = mesh_codec::encode(&m, step(&m)).unwrap();
    set_u32(&mut p, 4, 1 << 20);
    assert!(matches!(
        mesh_codec::decode(CHUNK, &p, CAP),
        Err(FormatError::Payload { .. })
    ));
}

#[test]
fn an_asset_with_both_mesh_and_mshc_is_refused() {
    let p = ExampleParams::GOLDEN;
    let m = example::mesh(&p);
    let mut w = AssetWriter::in_memory(WriteOptions::default());
    example::write(&mut w, &p).unwrap();
    w.add_chunk(
        KIND_MSHC,
        0,
        true,
        &mesh_codec::encode(&m, step(&m)).unwrap(),
    )
    .unwrap();
    let b = w.finish_to_vec().unwrap();
    assert!(matches!(
        Asset::open(b.as_slice()),
        Err(FormatError::Duplicate { .. })
    ));
}
