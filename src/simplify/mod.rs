//! Out-of-core simplification: uniform resampling and the low-resolution
//! mesh.
//!
//! Input: the point (and face) batches of one streaming pass over a scan.
//! Output: a low-resolution [`Mesh`] whose size depends on the cell size,
//! not on the input; a [`crate::geom::bvh::Bvh`] over its triangles; and a
//! [`quality::QualityReport`] measured by streaming the original points
//! against that tree.
//!
//! - [`cluster`]: vertex clustering with error quadrics (Lindstrom 2000);
//!   memory `cells x cluster::BYTES_PER_CELL` (+16 bytes per input vertex
//!   for meshes; + a fixed `cluster::pending_bytes(window, span records, threads)`
//!   for points).
//! - [`quadric`]: the quadric and its truncated pseudo-inverse minimiser.
//! - [`triangulate`]: representatives of a point cloud -> one surface, by
//!   voting over 2D Delaunay umbrellas of local height-field patches.
//! - [`quality`]: distances, normal agreement, topology, overlap measure.
//! - [`build`]: the whole streamed build (sample, pass 1, surface, tree,
//!   pass 2, hashes) that `ivga simplify` runs.
//!
//! Threads: mesh clustering runs on the caller's thread (the pipeline's
//! consumer); point clustering, triangulation and quality use the rayon
//! pool.

pub mod build;
pub mod cluster;
pub mod quadric;
pub mod quality;
pub mod triangulate;

use crate::geom::triangle::{cross3, dot3, sub3};

/// A low-resolution triangle mesh, positions relative to an `f64` origin.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub origin: [f64; 3],
    /// The clustering cell size, in world units (the unit of the quality
    /// figures).
    pub cell: f64,
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals (zero where unknown).
    pub normals: Vec<[f32; 3]>,
    /// Vertex colours; empty when the scan had none (the asset's `None`).
    pub colours: Vec<[u8; 4]>,
    /// Counter-clockwise seen from outside (along the normals).
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Checks what every stage taking a mesh relies on, so that they can
    /// index its arrays: one normal per position (and one colour, when
    /// there are colours), and every triangle's indices below the vertex
    /// count. A mesh from [`build`] or from a checked asset passes; one a
    /// library caller assembled may not, and is refused here rather than
    /// read as zeros.
    pub fn check(&self) -> crate::Result<()> {
        let v = self.positions.len();
        if self.normals.len() != v || !(self.colours.is_empty() || self.colours.len() == v) {
            return Err(crate::Error::Invalid(format!(
                "mesh of {v} vertices with {} normals and {} colours",
                self.normals.len(),
                self.colours.len()
            )));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= v))
        {
            return Err(crate::Error::Invalid(format!(
                "mesh triangle {t} indexes past its {v} vertices: {:?}",
                self.triangles[t]
            )));
        }
        Ok(())
    }

    /// The mesh of a mesh-input clustering: its surviving faces, over its
    /// representatives, with unreferenced representatives dropped.
    pub fn from_mesh_clustering(c: &cluster::Clustering) -> Mesh {
        let mut remap = vec![u32::MAX; c.positions.len()];
        let mut m = Mesh {
            origin: c.grid.origin,
            cell: c.grid.cell,
            ..Default::default()
        };
        for f in &c.faces {
            let mut t = [0u32; 3];
            for j in 0..3 {
                let v = f[j] as usize;
                if remap[v] == u32::MAX {
                    remap[v] = m.positions.len() as u32;
                    m.positions.push(c.positions[v]);
                    m.normals.push(c.normals[v]);
                    if !c.colors.is_empty() {
                        m.colours.push(c.colors[v]);
                    }
                }
                t[j] = remap[v];
            }
            m.triangles.push(t);
        }
        m
    }

    /// The mesh as the container stores it, with one tile address per
    /// triangle. The inverse of [`Mesh::from_asset`] but for the tiles:
    /// no colours is `None` there, an empty list here.
    pub fn to_asset(&self, tiles: Vec<crate::format::TileAddress>) -> crate::format::Mesh {
        crate::format::Mesh {
            positions: self.positions.clone(),
            normals: self.normals.clone(),
            colours: (!self.colours.is_empty()).then(|| self.colours.clone()),
            triangles: self.triangles.clone(),
            tiles,
        }
    }

    /// An asset's mesh as the stages that take a [`Mesh`] want it (a
    /// rebake), with the asset's origin and the cell size it was built
    /// with; its tile addresses are dropped.
    pub fn from_asset(mesh: crate::format::Mesh, origin: [f64; 3], cell: f64) -> Mesh {
        Mesh {
            origin,
            cell,
            positions: mesh.positions,
            normals: mesh.normals,
            colours: mesh.colours.unwrap_or_default(),
            triangles: mesh.triangles,
        }
    }

    /// The unit normal of triangle `t` (zero when degenerate).
    pub fn triangle_normal(&self, t: usize) -> [f32; 3] {
        let Some(tri) = self.triangles.get(t) else {
            return [0.0; 3];
        };
        let p = tri.map(|i| self.positions.get(i as usize).copied().unwrap_or_default());
        let c = cross3(sub3(p[1], p[0]), sub3(p[2], p[0]));
        let l = dot3(c, c).sqrt();
        if l > 0.0 {
            c.map(|x| x / l)
        } else {
            [0.0; 3]
        }
    }
}
