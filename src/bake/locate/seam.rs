//! Seam targets: besides its own triangle, a point's splat footprint may
//! reach the tiles of neighbouring triangles (up to [`MAX_SEAMS`]), which
//! must receive it too so that the tiles agree along their shared edges.
//! The kernel keeps the candidates that some lane may take as a seam
//! target as [`SeamRow`]s in a per-querier [`Scratch`] (at most
//! [`MAX_ROWS`] rows, 16.5 KiB), then picks each lane's seam targets from
//! them.

use super::{Location, EMPTY_LOCATION};
use crate::bake::lanes::Row;

/// Most seam targets one point can have besides its own triangle.
pub const MAX_SEAMS: usize = 6;

/// A point's own triangle and the neighbours its footprint reaches.
#[derive(Debug, Clone, Copy)]
pub struct Targets {
    pub own: Location,
    pub seams: [Location; MAX_SEAMS],
    pub seam_count: usize,
}

impl Targets {
    /// No triangle yet (what [`Querier::locate_group`](super::Querier::locate_group) overwrites).
    pub const EMPTY: Targets = Targets {
        own: EMPTY_LOCATION,
        seams: [EMPTY_LOCATION; MAX_SEAMS],
        seam_count: 0,
    };
}

/// How much farther than the point's own triangle a seam target may be, as
/// a fraction of the reach. The diagonal's padding reaches three texels
/// past the hypotenuse (at R = 16, about a fifth of a leg, where legs are
/// about the cell and so the reach), which a smaller slack would cut
/// off. The seam targets' share of pass 2 is measured by
/// `tools/bench/bench-seam-cost.sh`, which edits this line in a scratch build.
pub(super) const SEAM_SLACK: f32 = 0.25;

/// One candidate that some lanes may take as a seam target: which lanes,
/// and every lane's distance, tile coordinates and height.
#[derive(Clone, Copy)]
pub(super) struct SeamRow {
    pub(super) id: u32,
    pub(super) lanes: u32,
    pub(super) d2: Row,
    pub(super) u: Row,
    pub(super) v: Row,
    pub(super) h: Row,
}

/// The seam candidates of one group, in list order (see [`MAX_ROWS`]),
/// and a row the kernel writes the other candidates into (see
/// `locate_lanes`).
pub(super) struct Scratch {
    pub(super) rows: [SeamRow; MAX_ROWS + 1],
    pub(super) n_rows: usize,
}

/// Seam rows kept per group: candidates whose tile square, grown by its
/// margin, holds some lane's projection and that can be near enough for
/// it (measured on the 20M-point statue: about 3 a group; a dense cell's
/// whole list is about 30). Rows beyond these are dropped; the lists are
/// read nearest first, so only seam targets farther than 64 candidates
/// of the cell's list can be lost (the nearest is tracked apart).
pub(super) const MAX_ROWS: usize = 64;
