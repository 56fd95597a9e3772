//! The baked normal at any point: what `ivga query --normals` answers, so
//! that anyone can check the bake against their own reference.
//!
//! Input: an asset with a mesh (and usually its tile pages), then points in
//! absolute coordinates (the scan's), one at a time. Output: per point its
//! projection onto the low-resolution mesh (the nearest point, at any
//! distance), the triangle, its tile coordinates and the normal baked there
//! ([`crate::format::tiles::sample`], bilinear as a renderer samples).
//! Memory: the mesh, its triangle tree and every tile page (each page is
//! read once, when the asset is opened). Threads: opening runs on the
//! caller's thread; [`Projector::project`] takes `&self` and may run on
//! many at once.

use std::path::Path;

use crate::error::{Error, Result};
use crate::format::tiles::sample::TileSampler;
use crate::format::{self, FormatError, Mesh, TilePage};
use crate::geom::bvh::Bvh;

/// An asset's mesh, tiles and triangle tree, ready to be queried.
pub struct BakedNormals {
    /// The asset frame's origin in absolute coordinates.
    pub origin: [f64; 3],
    mesh: Mesh,
    pages: Vec<TilePage>,
    tree: Bvh,
}

/// One point's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The nearest point of the mesh, absolute coordinates.
    pub point: [f64; 3],
    /// From the query point to `point`.
    pub distance: f64,
    pub triangle: u32,
    /// Barycentric coordinates of `point` for the triangle's second and
    /// third vertices (the tile's coordinates).
    pub u: f32,
    pub v: f32,
    /// The baked normal there (asset frame); `+z` where the triangle has
    /// no tile.
    pub normal: [f32; 3],
}

/// [`BakedNormals`] with its tile lookup built, for answering points.
pub struct Projector<'a> {
    origin: [f64; 3],
    tree: &'a Bvh,
    sampler: TileSampler<'a>,
}

impl BakedNormals {
    /// Reads the asset's metadata, mesh and tile pages and builds the
    /// mesh's triangle tree. Fails when the asset holds no mesh; a chunk's
    /// error names the asset, as opening it does.
    pub fn open(path: &Path) -> Result<BakedNormals> {
        let asset = format::open_file(path)?;
        if !asset.has_mesh() {
            return Err(Error::Invalid(format!(
                "{}: the asset holds no mesh to query",
                path.display()
            )));
        }
        let named = |source: FormatError| Error::Format {
            path: path.to_path_buf(),
            source,
        };
        let meta = asset.metadata().map_err(named)?;
        let mesh = asset.mesh().map_err(named)?;
        let pages = asset
            .tile_pages()
            .into_iter()
            .map(|id| asset.tile_page(id).map_err(named))
            .collect::<Result<Vec<_>>>()?;
        let tree = Bvh::build(&mesh.positions, &mesh.triangles)?;
        Ok(BakedNormals {
            origin: meta.origin,
            mesh,
            pages,
            tree,
        })
    }

    /// The lookup that answers points (sorts the pages by id once).
    pub fn projector(&self) -> Projector<'_> {
        Projector {
            origin: self.origin,
            tree: &self.tree,
            sampler: TileSampler::new(&self.mesh, &self.pages),
        }
    }
}

impl Projector<'_> {
    /// `p`'s projection onto the mesh and the normal baked there; `None`
    /// when the mesh has no triangle to project onto.
    pub fn project(&self, p: [f64; 3]) -> Option<Projection> {
        let o = self.origin;
        // The tree holds the mesh as stored: f32 relative to the origin.
        let q = [
            (p[0] - o[0]) as f32,
            (p[1] - o[1]) as f32,
            (p[2] - o[2]) as f32,
        ];
        let hit = self.tree.nearest(q, f32::INFINITY)?;
        let (u, v) = (hit.bary[1], hit.bary[2]);
        let normal = self
            .sampler
            .normal(hit.tri as usize, u, v)
            .unwrap_or([0.0, 0.0, 1.0]);
        Some(Projection {
            point: [
                o[0] + f64::from(hit.point[0]),
                o[1] + f64::from(hit.point[1]),
                o[2] + f64::from(hit.point[2]),
            ],
            distance: f64::from(hit.dist2).sqrt(),
            triangle: hit.tri,
            u,
            v,
            normal,
        })
    }
}
