//! Shared by the scan parser targets: read a source whole through
//! `chunks(target)` and `parse`, and check that how the data is cut does not
//! change what is read.

use ivga::scan::{Batch, NormalSource, Rejects, ScanSource};

/// Everything a source delivered, in file order, as bit patterns (positions
/// and normals of kept rows are finite, so bits compare exactly).
#[derive(Debug, Default, PartialEq)]
pub struct Read {
    positions: Vec<[u64; 3]>,
    normals: Vec<[u32; 3]>,
    sources: Vec<NormalSource>,
    colors: Vec<[u8; 4]>,
    triangles: Vec<[u32; 3]>,
    rejects: Rejects,
    rejected_faces: u64,
}

/// Reads `src` in spans of about `target` bytes; `None` if a span could not
/// be cut or parsed (an error is an answer, as long as it is not a panic).
pub fn read(src: &dyn ScanSource, target: usize) -> Option<Read> {
    let mut out = Read::default();
    for span in src.chunks(target) {
        match src.parse(&span.ok()?).ok()? {
            Batch::Points(p) => {
                // The batch invariants of `PointBatch`.
                assert!(p.normals.is_empty() || p.normals.len() == p.positions.len());
                assert_eq!(p.normals.len(), p.normal_source.len());
                assert!(p.colors.is_empty() || p.colors.len() == p.positions.len());
                assert!(p.positions.iter().flatten().all(|v| v.is_finite()));
                out.positions
                    .extend(p.positions.iter().map(|q| q.map(f64::to_bits)));
                out.normals
                    .extend(p.normals.iter().map(|n| n.map(f32::to_bits)));
                out.sources.extend_from_slice(&p.normal_source);
                out.colors.extend_from_slice(&p.colors);
                out.rejects.add(&p.rejects);
            }
            Batch::Faces(f) => {
                out.triangles.extend_from_slice(&f.triangles);
                out.rejected_faces += f.rejected_faces;
            }
        }
    }
    Some(out)
}

/// Reads `src` in small spans and in one span per element: both must fail,
/// or both succeed with the same data.
pub fn check(src: &dyn ScanSource, small: usize) {
    let cut = read(src, small);
    let whole = read(src, usize::MAX);
    match (&cut, &whole) {
        (Some(a), Some(b)) => assert_eq!(a, b, "spans of {small} bytes read differently"),
        (None, None) => {}
        _ => panic!(
            "spans of {small} bytes: {}, one span: {}",
            if cut.is_some() { "read" } else { "failed" },
            if whole.is_some() { "read" } else { "failed" },
        ),
    }
}
