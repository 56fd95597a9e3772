//! Triangulation of point-cloud representatives into one surface.
//!
//! Input: a [`Clustering`] of a point cloud (one representative per
//! occupied cell, with a normal where the points had one). Output: a
//! [`Mesh`] over those representatives. Memory: the cell index
//! (`~24 n` bytes), estimated normals (`12 n`), candidate triangles (about
//! six per vertex, `~40` bytes each) and the accepted ones: about `300 n`
//! bytes for `n` representatives. Threads: the umbrellas run on the rayon
//! pool; everything else on the caller's thread.
//!
//! How it works. Every representative is the centre of its own small
//! height-field patch (the Volume-Surface Tree criterion of Boubekeur et
//! al. 2006 applied to the cells at most [`Params::radius_cells`] away):
//! neighbours whose normals lie within [`Params::cone_deg`] of the centre's
//! normal and that lie within 45 degrees of its tangent plane are projected
//! onto that plane and triangulated with spade's 2D Delaunay
//! triangulation; the triangles incident to the centre, lifted back to 3D,
//! are its *umbrella* (Gopi, Krishnan and Silva 2000, "Surface
//! reconstruction based on lower dimensional localized Delaunay
//! triangulation"). Patches are joined by voting rather than stitching:
//! a triangle is proposed by each of its three vertices' umbrellas, and the
//! triangles are accepted greedily, most votes first, as long as every
//! directed edge is used once (so edges stay manifold and orientations
//! agree) and the triangle's wedge at each of its vertices, seen in that
//! vertex's tangent plane, overlaps no wedge already accepted there (so
//! triangles that share no edge cannot stack either). Where two patches meet, the vote picks one of their two
//! triangulations of the seam instead of keeping both (no overlapping
//! layers), and where they disagree, a triangle proposed by a single
//! umbrella closes the notch when two of its edges are already open.
//! Remaining holes of three or four boundary edges are filled. Holes larger
//! than that stay, and they are where the scan has holes (no umbrella
//! proposes a triangle across a gap wider than [`Params::max_edge_cells`]).
//!
//! Before the umbrellas, representatives closer than
//! [`Params::weld_cells`] with agreeing normals are welded: a noisy scan
//! fills a slab of cells around its surface, and the representatives of
//! cells stacked across it land almost on top of each other.
//!
//! Normals: points without normals get the normal of the local covariance
//! of the neighbouring representatives (principal component analysis),
//! oriented by propagation along a minimum spanning tree of the neighbour
//! graph weighted `1 - |n_i . n_j|` (Hoppe et al. 1992), rooted at
//! vertices with measured normals or, in components without any, at the
//! highest vertex with its normal pointing up.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::hash::BuildHasherDefault;

use glam::Vec3;
use rayon::prelude::*;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

use crate::error::{Error, Result};
use crate::simplify::cluster::{CellHasher, CellMap, Clustering, Grid, AXIS_HALF_RANGE};
use crate::simplify::quadric::sym_eigen;
use crate::simplify::Mesh;

/// Tuning of the umbrella construction, in cell units.
#[derive(Debug, Clone, Copy)]
pub struct Params {
    /// Neighbours are looked up in the cells at most this many cells away
    /// on each axis (1 to 4).
    pub radius_cells: i64,
    /// Longest triangle edge, in cells. Neighbouring representatives on a
    /// continuous surface are at most `2 sqrt 3 = 3.46` cells apart (two
    /// face-adjacent cells, representatives at opposite corners); 2.5
    /// keeps all but the worst-placed pairs and closes no real gap wider
    /// than 2.5 cells.
    pub max_edge_cells: f32,
    /// Half-angle of the normal cone of a height-field patch.
    pub cone_deg: f32,
    /// Representatives closer than this (in cells) with agreeing normals
    /// are welded into one before triangulating. A noisy scan fills a slab
    /// of cells around its surface, and the quadrics pull the
    /// representatives of cells stacked across the slab onto nearly the
    /// same point: left apart, they make slivers and stacked umbrellas.
    pub weld_cells: f32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            radius_cells: 2,
            max_edge_cells: 2.5,
            cone_deg: 60.0,
            weld_cells: 0.5,
        }
    }
}

/// What the triangulation did, for reports.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct TriangulationStats {
    pub vertices: u64,
    /// Vertices whose normal was estimated (PCA) rather than averaged.
    pub estimated_normals: u64,
    /// Vertices that got no normal (too few or collinear neighbours) and so
    /// no umbrella.
    pub without_normal: u64,
    pub candidates: u64,
    pub accepted_by_vote: [u64; 3],
    pub holes_filled: u64,
    /// Representatives welded into a neighbour.
    pub welded: u64,
}

#[derive(Clone, Copy)]
struct Vert2 {
    pos: Point2<f64>,
    id: u32,
}

impl HasPosition for Vert2 {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

/// Cells grouped in blocks of `BLOCK^3`, so that the cells within
/// `radius <= BLOCK` of a cell are found with at most eight hash look-ups
/// (the blocks its neighbourhood overlaps) instead of `(2 radius + 1)^3`.
const BLOCK_SHIFT: u32 = 2;

struct Neighbourhood<'a> {
    /// Block key -> range in `members`.
    blocks: CellMap<(u32, u32)>,
    /// Vertex indices grouped by block.
    members: Vec<u32>,
    keys: &'a [u64],
    radius: i64,
}

impl<'a> Neighbourhood<'a> {
    fn new(keys: &'a [u64], radius: i64) -> Self {
        let radius = radius.clamp(1, 1 << BLOCK_SHIFT);
        let block = |k: u64| {
            let c = Grid::unpack(k);
            Grid::pack(c.map(|x| x >> BLOCK_SHIFT))
        };
        let mut members: Vec<u32> = (0..keys.len() as u32).collect();
        members.sort_unstable_by_key(|&i| block(keys[i as usize]));
        let mut blocks = CellMap::default();
        let mut start = 0usize;
        while start < members.len() {
            let b = block(keys[members[start] as usize]);
            let mut end = start + 1;
            while end < members.len() && block(keys[members[end] as usize]) == b {
                end += 1;
            }
            blocks.insert(b, (start as u32, (end - start) as u32));
            start = end;
        }
        Neighbourhood {
            blocks,
            members,
            keys,
            radius,
        }
    }

    /// The representatives in the cells at most `radius` cells from cell
    /// `i`'s on every axis, `i` excluded.
    fn around(&self, i: usize, out: &mut Vec<u32>) {
        out.clear();
        let Some(&key) = self.keys.get(i) else {
            return;
        };
        let k = Grid::unpack(key);
        let r = self.radius;
        let lo = k.map(|c| (c - r) >> BLOCK_SHIFT);
        let hi = k.map(|c| (c + r) >> BLOCK_SHIFT);
        for bx in lo[0]..=hi[0] {
            for by in lo[1]..=hi[1] {
                for bz in lo[2]..=hi[2] {
                    let b = [bx, by, bz];
                    if b.iter()
                        .any(|&c| !(-AXIS_HALF_RANGE..AXIS_HALF_RANGE).contains(&c))
                    {
                        continue;
                    }
                    let Some(&(start, len)) = self.blocks.get(&Grid::pack(b)) else {
                        continue;
                    };
                    let range = start as usize..(start + len) as usize;
                    for &j in self.members.get(range).unwrap_or(&[]) {
                        let q = Grid::unpack(self.keys[j as usize]);
                        let near = (0..3).all(|a| (q[a] - k[a]).abs() <= r);
                        if near && j as usize != i {
                            out.push(j);
                        }
                    }
                }
            }
        }
    }
}

/// Triangulates the representatives of a point-cloud clustering. Fails with
/// a message naming the cause when they span no surface (all on one line,
/// a single cell, a single point).
pub fn triangulate(c: &Clustering, params: &Params) -> Result<(Mesh, TriangulationStats)> {
    let n = c.positions.len();
    let mut stats = TriangulationStats {
        vertices: n as u64,
        ..Default::default()
    };
    if n < 3 {
        return Err(Error::Invalid(format!(
            "{} points fall into {n} cell(s) of size {}: no surface to triangulate; choose a smaller cell",
            c.stats.points, c.grid.cell
        )));
    }
    let nb = Neighbourhood::new(&c.keys, params.radius_cells);
    let h = c.grid.cell as f32;

    let normals = estimate_normals(c, &nb, &mut stats);
    let (alive, welded_pos) = weld(c, &nb, &normals, params.weld_cells * h);
    stats.welded = alive.iter().filter(|a| !**a).count() as u64;
    let pos = &welded_pos;

    let cos_cone = params.cone_deg.to_radians().cos();
    let max_edge = params.max_edge_cells * h;
    let umbrellas: Vec<Vec<[u32; 3]>> = (0..n)
        .into_par_iter()
        .map_init(Vec::new, |scratch, i| {
            if alive[i] {
                let ctx = Umbrellas {
                    pos,
                    normals: &normals,
                    alive: &alive,
                    nb: &nb,
                    cos_cone,
                    max_edge,
                };
                umbrella(i, &ctx, scratch)
            } else {
                Vec::new()
            }
        })
        .collect();

    // Votes per unordered triangle; the orientation is the first proposer's
    // (all proposers agree once the normals are consistently oriented).
    let mut votes: HashMap<[u32; 3], (u8, [u32; 3]), BuildHasherDefault<CellHasher>> =
        HashMap::default();
    for t in umbrellas.iter().flatten() {
        let mut s = *t;
        s.sort_unstable();
        votes
            .entry(s)
            .and_modify(|v| v.0 = v.0.saturating_add(1))
            .or_insert((1, *t));
    }
    drop(umbrellas);
    stats.candidates = votes.len() as u64;
    let mut cands: Vec<(u8, f32, [u32; 3])> = votes
        .into_values()
        .map(|(v, t)| (v, min_angle_quality(pos, t), t))
        .collect();
    // Most votes first, then the best-shaped; ties by index for determinism.
    cands.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(b.1.total_cmp(&a.1)).then(a.2.cmp(&b.2)));

    let mut directed: HashSet<u64, BuildHasherDefault<CellHasher>> = HashSet::default();
    let mut undirected: HashMap<u64, u8, BuildHasherDefault<CellHasher>> = HashMap::default();
    let mut fans = Fans::new(pos, &normals);
    let mut triangles = Vec::new();
    let edges = |t: &[u32; 3]| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])];
    let mut deferred = Vec::new();
    for &(v, _, t) in &cands {
        if v < 2 {
            deferred.push(t);
            continue;
        }
        if edges(&t)
            .iter()
            .any(|&(a, b)| directed.contains(&dkey(a, b)))
            || !fans.fits(&t)
        {
            continue;
        }
        accept(&t, &mut directed, &mut undirected, &mut triangles);
        fans.add(&t, triangles.len() as u32 - 1);
        stats.accepted_by_vote[(v.min(3) - 1) as usize] += 1;
    }
    // Single-vote triangles close notches: accepted only where two of their
    // edges are already open boundary edges.
    for t in deferred {
        let es = edges(&t);
        if es.iter().any(|&(a, b)| directed.contains(&dkey(a, b))) {
            continue;
        }
        let open = es
            .iter()
            .filter(|&&(a, b)| undirected.get(&ukey(a, b)) == Some(&1))
            .count();
        if open >= 2 && fans.fits(&t) {
            accept(&t, &mut directed, &mut undirected, &mut triangles);
            fans.add(&t, triangles.len() as u32 - 1);
            stats.accepted_by_vote[0] += 1;
        }
    }
    stats.holes_filled = fill_small_holes(pos, &mut triangles, &mut directed, max_edge * 1.5);

    if triangles.is_empty() {
        return Err(Error::Invalid(format!(
            "the {n} representatives (cell size {}) span no surface: the points lie on a line \
             or are too sparse for cells of this size",
            crate::error::short_number(c.grid.cell)
        )));
    }
    // Keep the vertices the triangles use, in their original order.
    let mut remap = vec![u32::MAX; n];
    for t in &triangles {
        for &v in t {
            remap[v as usize] = 0;
        }
    }
    let mut mesh = Mesh {
        origin: c.grid.origin,
        cell: c.grid.cell,
        ..Default::default()
    };
    for (i, r) in remap.iter_mut().enumerate() {
        if *r == 0 {
            *r = mesh.positions.len() as u32;
            mesh.positions.push(pos[i]);
            mesh.normals.push(normals[i]);
            if let Some(col) = c.colors.get(i) {
                mesh.colours.push(*col);
            }
        }
    }
    mesh.triangles = triangles
        .iter()
        .map(|t| t.map(|v| remap[v as usize]))
        .collect();
    Ok((mesh, stats))
}

/// The triangles accepted around each vertex, as angular wedges in the
/// vertex's tangent plane. A new triangle must not overlap, at any of its
/// vertices, a wedge already there: the umbrella of a manifold vertex is a
/// set of disjoint wedges (two triangles can overlap in space without
/// sharing an edge, which the directed-edge rule alone does not see).
struct Fans<'a> {
    pos: &'a [[f32; 3]],
    normals: &'a [[f32; 3]],
    /// Per vertex: (start angle, angular width) of each incident triangle.
    wedges: Vec<Vec<(f32, f32)>>,
}

impl<'a> Fans<'a> {
    fn new(pos: &'a [[f32; 3]], normals: &'a [[f32; 3]]) -> Self {
        Fans {
            pos,
            normals,
            wedges: vec![Vec::new(); pos.len()],
        }
    }

    /// The wedge of triangle `t` at its `k`-th vertex; `None` when the
    /// vertex has no normal; width >= pi means the triangle is seen from
    /// behind (a fold).
    fn wedge(&self, t: &[u32; 3], k: usize) -> Option<(f32, f32)> {
        let v = t[k] as usize;
        let n = *self.normals.get(v)?;
        if n == [0.0; 3] {
            return None;
        }
        let (t1, t2) = frame(Vec3::from(n))?;
        let p = Vec3::from(self.pos[v]);
        let ang = |j: usize| {
            let d = Vec3::from(self.pos[t[j] as usize]) - p;
            d.dot(t2).atan2(d.dot(t1))
        };
        let a = ang((k + 1) % 3);
        let b = ang((k + 2) % 3);
        let w = (b - a).rem_euclid(std::f32::consts::TAU);
        Some((a, w))
    }

    fn fits(&self, t: &[u32; 3]) -> bool {
        // Wedges may touch (shared edges): overlaps below ~0.06 degrees are
        // rounding.
        const EPS: f32 = 1e-3;
        (0..3).all(|k| {
            let Some((a, w)) = self.wedge(t, k) else {
                return true;
            };
            if w >= std::f32::consts::PI {
                return false;
            }
            self.wedges[t[k] as usize].iter().all(|&(b, x)| {
                let inside = |s: f32, start: f32, width: f32| {
                    let r = (s - start).rem_euclid(std::f32::consts::TAU);
                    r > EPS && r < width - EPS
                };
                // Two arcs overlap iff one starts strictly inside the other,
                // or they start together.
                !(inside(a, b, x) || inside(b, a, w) || ((a - b).abs() < EPS && w > EPS && x > EPS))
            })
        })
    }

    fn add(&mut self, t: &[u32; 3], _id: u32) {
        for k in 0..3 {
            if let Some(wd) = self.wedge(t, k) {
                self.wedges[t[k] as usize].push(wd);
            }
        }
    }
}

/// A right-handed tangent frame `(t1, t2)` with `t1 x t2 = n`.
fn frame(n: Vec3) -> Option<(Vec3, Vec3)> {
    let helper = if n.x.abs() < 0.6 { Vec3::X } else { Vec3::Y };
    let t1 = normalize(helper.cross(n))?;
    Some((t1, n.cross(t1)))
}

fn accept(
    t: &[u32; 3],
    directed: &mut HashSet<u64, BuildHasherDefault<CellHasher>>,
    undirected: &mut HashMap<u64, u8, BuildHasherDefault<CellHasher>>,
    triangles: &mut Vec<[u32; 3]>,
) {
    for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
        directed.insert(dkey(a, b));
        *undirected.entry(ukey(a, b)).or_insert(0) += 1;
    }
    triangles.push(*t);
}

#[inline]
fn dkey(a: u32, b: u32) -> u64 {
    ((a as u64) << 32) | b as u64
}

#[inline]
fn ukey(a: u32, b: u32) -> u64 {
    dkey(a.min(b), a.max(b))
}

/// Welds representatives closer than `radius` whose normals agree within
/// 60 degrees (or that lack one), heaviest cell first: the survivor moves
/// to the count-weighted mean of what it absorbed. Returns which vertices
/// survive and the positions (absorbed ones keep theirs, unused).
fn weld(
    c: &Clustering,
    nb: &Neighbourhood,
    normals: &[[f32; 3]],
    radius: f32,
) -> (Vec<bool>, Vec<[f32; 3]>) {
    let n = c.positions.len();
    let mut alive = vec![true; n];
    let mut pos = c.positions.clone();
    if radius <= 0.0 {
        return (alive, pos);
    }
    let mut done = vec![false; n];
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by(|&a, &b| {
        c.counts[b as usize]
            .cmp(&c.counts[a as usize])
            .then(a.cmp(&b))
    });
    let mut scratch = Vec::new();
    for &i in &order {
        let i = i as usize;
        done[i] = true;
        if !alive[i] {
            continue;
        }
        nb.around(i, &mut scratch);
        let p = c.positions[i];
        let ni = normals[i];
        let mut w = c.counts[i] as f64;
        let mut acc = p.map(|x| x as f64 * w);
        for &j in &scratch {
            let j = j as usize;
            if done[j] || !alive[j] {
                continue;
            }
            let d = Vec3::from(c.positions[j]) - Vec3::from(p);
            let nj = normals[j];
            let agree =
                ni == [0.0; 3] || nj == [0.0; 3] || Vec3::from(ni).dot(Vec3::from(nj)) >= 0.5;
            if d.length_squared() < radius * radius && agree {
                alive[j] = false;
                let wj = c.counts[j] as f64;
                for a in 0..3 {
                    acc[a] += c.positions[j][a] as f64 * wj;
                }
                w += wj;
            }
        }
        if w > 0.0 {
            pos[i] = acc.map(|x| (x / w) as f32);
        }
    }
    (alive, pos)
}

/// Smallest angle's sine-like measure: `2 area / longest edge^2`, 0 for
/// slivers, `sqrt(3)/2` for equilateral triangles.
fn min_angle_quality(pos: &[[f32; 3]], t: [u32; 3]) -> f32 {
    // `t` is a triangle over `pos` (the triangulation's own indices).
    let [a, b, c] = t.map(|i| Vec3::from(pos[i as usize]));
    let area2 = (b - a).cross(c - a).length();
    let l = [b - a, c - b, a - c].map(Vec3::length_squared);
    let longest = l[0].max(l[1]).max(l[2]);
    if longest > 0.0 {
        area2 / longest
    } else {
        0.0
    }
}

fn normalize(v: Vec3) -> Option<Vec3> {
    let l = v.length();
    (l > 0.0 && l.is_finite()).then(|| v / l)
}

/// Cell normals where the points had them; PCA normals, oriented along a
/// minimum spanning tree (Hoppe 1992), elsewhere.
fn estimate_normals(
    c: &Clustering,
    nb: &Neighbourhood,
    stats: &mut TriangulationStats,
) -> Vec<[f32; 3]> {
    let n = c.positions.len();
    let pos = &c.positions;
    let known: Vec<bool> = c.normals.iter().map(|v| *v != [0.0; 3]).collect();
    let mut normals = c.normals.clone();
    if known.iter().all(|&k| k) {
        return normals;
    }
    let pca: Vec<Option<[f32; 3]>> = (0..n)
        .into_par_iter()
        .map_init(Vec::new, |scratch, i| {
            if known[i] {
                return None;
            }
            nb.around(i, scratch);
            if scratch.len() < 2 {
                return None;
            }
            let p = pos[i];
            let mut m = [0.0f64; 6];
            let mut mean = [0.0f64; 3];
            let pts: Vec<[f64; 3]> = std::iter::once(p)
                .chain(scratch.iter().map(|&j| pos[j as usize]))
                .map(|q| {
                    [
                        (q[0] - p[0]) as f64,
                        (q[1] - p[1]) as f64,
                        (q[2] - p[2]) as f64,
                    ]
                })
                .collect();
            for q in &pts {
                for a in 0..3 {
                    mean[a] += q[a] / pts.len() as f64;
                }
            }
            for q in &pts {
                let d = [q[0] - mean[0], q[1] - mean[1], q[2] - mean[2]];
                m[0] += d[0] * d[0];
                m[1] += d[0] * d[1];
                m[2] += d[0] * d[2];
                m[3] += d[1] * d[1];
                m[4] += d[1] * d[2];
                m[5] += d[2] * d[2];
            }
            let (vals, vecs) = sym_eigen(m);
            let mut order = [0usize, 1, 2];
            order.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
            // A line-like neighbourhood (second eigenvalue ~ 0) has no
            // normal; 1e-4 of the largest is a 1% aspect ratio.
            if vals[order[1]] <= 1e-4 * vals[order[2]] {
                return None;
            }
            let v = vecs[order[0]];
            normalize(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)).map(<[f32; 3]>::from)
        })
        .collect();
    for (i, p) in pca.into_iter().enumerate() {
        if let Some(v) = p {
            normals[i] = v;
            stats.estimated_normals += 1;
        }
    }
    // Orientation by Prim's algorithm over the neighbour graph.
    let mut visited: Vec<bool> = (0..n).map(|i| known[i] || normals[i] == [0.0; 3]).collect();
    let mut heap: BinaryHeap<Reverse<(u32, u32, u32)>> = BinaryHeap::new();
    let mut scratch = Vec::new();
    let push_from = |i: usize,
                     heap: &mut BinaryHeap<Reverse<(u32, u32, u32)>>,
                     scratch: &mut Vec<u32>,
                     visited: &[bool],
                     normals: &[[f32; 3]]| {
        nb.around(i, scratch);
        for &j in scratch.iter() {
            if !visited[j as usize] {
                let w = 1.0
                    - Vec3::from(normals[i])
                        .dot(Vec3::from(normals[j as usize]))
                        .abs();
                heap.push(Reverse((w.max(0.0).to_bits(), j, i as u32)));
            }
        }
    };
    for i in 0..n {
        if known[i] {
            push_from(i, &mut heap, &mut scratch, &visited, &normals);
        }
    }
    let mut by_height: Vec<u32> = (0..n as u32).collect();
    by_height.sort_unstable_by(|&a, &b| pos[b as usize][2].total_cmp(&pos[a as usize][2]));
    let mut next_root = 0usize;
    loop {
        while let Some(Reverse((_, j, from))) = heap.pop() {
            let (j, from) = (j as usize, from as usize);
            if visited[j] {
                continue;
            }
            if Vec3::from(normals[j]).dot(Vec3::from(normals[from])) < 0.0 {
                normals[j] = normals[j].map(|x| -x);
            }
            visited[j] = true;
            push_from(j, &mut heap, &mut scratch, &visited, &normals);
        }
        while next_root < n && visited[by_height[next_root] as usize] {
            next_root += 1;
        }
        let Some(&root) = by_height.get(next_root) else {
            break;
        };
        let root = root as usize;
        if normals[root][2] < 0.0 {
            normals[root] = normals[root].map(|x| -x);
        }
        visited[root] = true;
        push_from(root, &mut heap, &mut scratch, &visited, &normals);
    }
    stats.without_normal = normals.iter().filter(|v| **v == [0.0; 3]).count() as u64;
    normals
}

/// The triangles around representative `i` in the 2D Delaunay
/// triangulation of its height-field neighbourhood, oriented along its
/// normal.
struct Umbrellas<'a> {
    pos: &'a [[f32; 3]],
    normals: &'a [[f32; 3]],
    alive: &'a [bool],
    nb: &'a Neighbourhood<'a>,
    cos_cone: f32,
    max_edge: f32,
}

fn umbrella(i: usize, ctx: &Umbrellas, scratch: &mut Vec<u32>) -> Vec<[u32; 3]> {
    let Umbrellas {
        pos,
        normals,
        alive,
        nb,
        cos_cone,
        max_edge,
    } = *ctx;
    let n = Vec3::from(normals[i]);
    if n == Vec3::ZERO {
        return Vec::new();
    }
    let p = Vec3::from(pos[i]);
    // A tangent frame (t1, t2, n), right-handed, so that counter-clockwise
    // in (t1, t2) is counter-clockwise seen from the normal's side.
    let Some((t1, t2)) = frame(n) else {
        return Vec::new();
    };
    nb.around(i, scratch);
    let inv_scale = 1.0 / max_edge as f64;
    let mut verts = Vec::with_capacity(scratch.len() + 1);
    verts.push(Vert2 {
        pos: Point2::new(0.0, 0.0),
        id: i as u32,
    });
    for &j in scratch.iter() {
        if !alive[j as usize] {
            continue;
        }
        let d = Vec3::from(pos[j as usize]) - p;
        let dist2 = d.length_squared();
        if dist2 > max_edge * max_edge || dist2 == 0.0 {
            continue;
        }
        let nj = Vec3::from(normals[j as usize]);
        if nj != Vec3::ZERO && nj.dot(n) < cos_cone {
            continue;
        }
        let height = d.dot(n);
        if height * height > 0.5 * dist2 {
            continue;
        }
        verts.push(Vert2 {
            pos: Point2::new(d.dot(t1) as f64 * inv_scale, d.dot(t2) as f64 * inv_scale),
            id: j,
        });
    }
    if verts.len() < 3 {
        return Vec::new();
    }
    let Ok(dt) = DelaunayTriangulation::<Vert2>::bulk_load(verts) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for f in dt.inner_faces() {
        let ids = f.vertices().map(|v| v.data().id);
        if !ids.contains(&(i as u32)) {
            continue;
        }
        let [a, b, c] = ids.map(|k| Vec3::from(pos[k as usize]));
        let long = [b - a, c - b, a - c]
            .iter()
            .any(|e| e.length_squared() > max_edge * max_edge);
        if long {
            continue;
        }
        let Some(fnrm) = normalize((b - a).cross(c - a)) else {
            continue;
        };
        if fnrm.dot(n) < cos_cone {
            continue;
        }
        out.push(ids);
    }
    out
}

/// Fills boundary loops of three or four edges whose edges are all
/// shorter than `max_edge`; returns the number of loops filled.
fn fill_small_holes(
    pos: &[[f32; 3]],
    triangles: &mut Vec<[u32; 3]>,
    directed: &mut HashSet<u64, BuildHasherDefault<CellHasher>>,
    max_edge: f32,
) -> u64 {
    let loops = crate::simplify::quality::boundary_loops(triangles);
    let mut filled = 0;
    let len2 = |a: u32, b: u32| {
        (Vec3::from(pos[a as usize]) - Vec3::from(pos[b as usize])).length_squared()
    };
    for lp in loops {
        // A boundary loop runs along existing triangles' edges; the patch
        // must run the other way.
        let tris: Vec<[u32; 3]> = match *lp.as_slice() {
            [a, b, c] => vec![[a, c, b]],
            [a, b, c, d] => {
                if len2(a, c) <= len2(b, d) {
                    vec![[a, c, b], [a, d, c]]
                } else {
                    vec![[b, d, c], [b, a, d]]
                }
            }
            _ => continue,
        };
        let ok = lp
            .iter()
            .zip(lp.iter().cycle().skip(1))
            .all(|(&a, &b)| len2(a, b) <= max_edge * max_edge)
            && tris.iter().all(|t| {
                [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
                    .iter()
                    .all(|&(a, b)| !directed.contains(&dkey(a, b)))
            });
        if ok {
            for t in tris {
                for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    directed.insert(dkey(a, b));
                }
                triangles.push(t);
            }
            filled += 1;
        }
    }
    filled
}
