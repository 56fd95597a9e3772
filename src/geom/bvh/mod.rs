//! The triangle tree: a bounding-volume hierarchy over the low-resolution
//! triangles, for nearest-triangle queries (baking normal maps from every
//! original point) and ray casting (lighting).
//!
//! Input: triangle vertex positions as `f32` relative to an origin (see
//! [`crate::scan::Origin`]). Output: a binary SAH tree, built and then
//! collapsed into a flattened eight-wide tree, whose leaves are blocks of
//! at most [`MAX_LEAF`] = 4 triangles stored lane by lane as `v0, e1, e2`
//! (the form Möller–Trumbore wants), tested four at once.
//!
//! Memory, for `n` triangles in `L` leaves (`L <= n`; `n / 3.84` on the
//! 100k-triangle torus of `benches/bvh.rs`) and `W` wide nodes (`W < L`,
//! since every node has at least two children; `L / 3.85` on the torus):
//! `160 L + 256 W` bytes, a 144-byte block and 16 bytes of input indices
//! per leaf and 256 bytes per node; 59 bytes per triangle on the torus,
//! `416 n` at worst. The binary tree (33 bytes a node, `2 n` nodes) exists
//! only during the build. Built by one thread; queries take `&self` and
//! run on any number of threads, each with a traversal stack of
//! `SHALLOW` entries (776 bytes) on its own stack, `DEEP` for
//! degenerate trees: sized from the tree's depth (see `stack_fits`), so
//! it cannot overflow. The batch queries ([`Bvh::intersect_many`],
//! [`Bvh::occluded_many`]) hold `IN_FLIGHT` = 6 such stacks and ray
//! states, about 5 KB of the calling thread's stack, and allocate
//! nothing.
//!
//! Why this layout. On incoherent rays the cost is the chain of dependent
//! loads from the root to the leaves (the tree outgrows the L2 cache at
//! ~70k triangles), and even in cache a node's test is a chain of
//! dependent operations (load, slab, compare, pick the next child) of
//! some 50 cycles. Eight children a node (as Embree's BVH8, Wald et al.
//! 2014) make the chain a third shorter than four did (depth 6 instead of
//! 9 on the torus), and a node is exactly four cache lines: the children's
//! bounds axis by axis (192 bytes, so that one AVX2 operation, or two SSE
//! ones, does one plane of all eight slab tests), the eight child
//! references, and per octant of ray directions the order to visit the
//! children in. That order is the collapsed binary subtree's, each split
//! visited lower child first when the ray goes up its axis, so a ray
//! needs no sort: it goes on at once with the first child met and pushes
//! the others met (AVX2: two permutations and one store, no loop; see
//! `simd.rs`). The AVX2 kernels are chosen at run time
//! (asking [`crate::cpu`], once per tree); the build targets the
//! x86_64 baseline, where the same arithmetic runs as SSE, and gives the
//! same answers bit for bit (the tests compare both paths). Each axis's
//! entry plane is chosen once per ray from the direction's sign, and every
//! child pushed is prefetched at once, so that its cache misses overlap
//! the work on its siblings. A leaf of four triangles is tested in one
//! pass without an early exit (the branch would be mispredicted). What
//! was measured and rejected (two-block leaves, SAH-chosen smaller
//! leaves, no prefetch, and, earlier, quantised nodes):
//! `docs/bench/tree.md`.
//!
//! Batches. A single ray's traversal is one chain of dependent steps
//! behind hard-to-predict branches, and it leaves most of the core idle.
//! [`Bvh::intersect_many`] and [`Bvh::occluded_many`] trace six rays in
//! turn, one step each, each step prefetching what that ray reads next
//! (AMAC, see `Bvh::many`): nearly twice the rays per CPU second on a
//! tree larger than the caches (docs/bench/tree.md), with the same answers
//! bit for bit. Callers with many rays at hand (a lighting pass)
//! should use them.
//!
//! On exact ties (two triangles hit at the same `t`), which one
//! [`Bvh::intersect`] reports depends on the visiting order and is
//! unspecified, as it always was.
//!
//! Why binned SAH (Wald 2007, "On fast construction of SAH-based bounding
//! volume hierarchies") rather than a Morton-ordered build (LBVH, Karras
//! 2012): the lighting stage casts many incoherent rays per triangle, and
//! the SAH places splits by the probability that a random ray visits a
//! child, while a Morton order splits at spatial-median bits whatever the
//! triangles' sizes; LBVH buys build speed that this pipeline does not
//! need (a build costs a small fraction of the ray casting that follows
//! it: `benches/bvh.rs`, docs/bench/tree.md).
//!
//! Files: the tree's types and its leaf test here; [`Bvh::build`] in
//! `build.rs` (binned SAH, then the collapse to eight wide); the single
//! queries (nearest point, first hit, any hit, all hits) in `query.rs`;
//! the batch queries in `batch.rs`; the lane-parallel kernels and the
//! only unsafe code of the tree in `simd.rs`.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

mod batch;
mod build;
mod query;
mod simd;
#[cfg(test)]
mod tests;

use simd::{prefetch, F4};

/// Largest number of triangles in a leaf: one block of four.
pub const MAX_LEAF: usize = 4;
const MAX_DEPTH: usize = 60;

/// A ray, relative to the same origin as the triangles.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub origin: [f32; 3],
    pub dir: [f32; 3],
}

/// The nearest point of the mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index of the triangle in the builder's input order.
    pub tri: u32,
    pub point: [f32; 3],
    pub dist2: f32,
    /// Barycentric coordinates of `point` for the triangle's vertices.
    pub bary: [f32; 3],
}

/// A ray's first hit: `origin + t dir = (1-u-v) v0 + u v1 + v v2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    pub tri: u32,
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Bvh {
    /// The binary SAH tree collapsed to eight children per node; node 0 is
    /// the root.
    wide: Vec<Wide>,
    /// One block per leaf, in the order the collapse reaches the leaves.
    blocks: Vec<Tri4>,
    /// Per block, the input index of each lane's triangle, or [`PAD`].
    ids: Vec<[u32; 4]>,
    triangles: usize,
    /// Wide nodes on the longest root-to-leaf path.
    depth: usize,
    /// The largest vertex coordinate magnitude, for the rounding
    /// tolerance of [`Bvh::nearest`].
    scale: f32,
    /// Whether this CPU runs AVX2 and FMA (checked once, at build): then
    /// queries take the eight-lane node test of `simd.rs`, else two
    /// four-lane SSE halves. Both give the same answers, bit for bit.
    avx2: bool,
}

impl Bvh {
    pub fn triangles(&self) -> usize {
        self.triangles
    }

    /// Nodes of the eight-wide tree.
    pub fn nodes(&self) -> usize {
        self.wide.len()
    }

    /// Wide nodes on the longest root-to-leaf path.
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Bytes held by the tree (nodes and triangle blocks).
    pub fn bytes(&self) -> usize {
        self.wide.len() * std::mem::size_of::<Wide>()
            + self.blocks.len() * std::mem::size_of::<(Tri4, [u32; 4])>()
    }

    #[inline(always)]
    fn prefetch(&self, r: u32) {
        if r & LEAF != 0 {
            if let Some(b) = self.blocks.get((r & !LEAF) as usize) {
                prefetch(b);
            }
        } else if let Some(w) = self.wide.get(r as usize) {
            prefetch(w);
        }
    }
}

/// Marks an unused child slot of a [`Wide`] node.
const EMPTY: u32 = u32::MAX;
/// Top bit of a child reference: the rest indexes `blocks`, not `wide`.
const LEAF: u32 = 1 << 31;
/// The id of a padding lane of a [`Tri4`].
const PAD: u32 = u32::MAX;
/// Traversal stack entries for the usual tree (a wide depth up to 13; a
/// 100k-triangle SAH tree has 6), kept small so that a query's stack
/// frame stays in a few cache lines; `DEEP` serves the rest.
const SHALLOW: usize = 96;
/// Entries for any tree: a wide level descends at least one binary level,
/// and the binary depth is at most `MAX_DEPTH + 31` (the SAH cap, then
/// halving by index).
const DEEP: usize = 7 * (MAX_DEPTH + 31) + 1;

/// Whether a stack of `n` entries serves a tree of wide depth `depth`: a
/// query visits one node per level, popping one entry and pushing at most
/// eight, so it holds at most `7 depth + 1` entries.
const fn stack_fits(n: usize, depth: usize) -> bool {
    7 * depth < n
}

/// A node of the eight-wide tree: the bounds of its eight children
/// (`bounds[0]` the minima, `bounds[1]` the maxima), axis by axis, in
/// structure-of-arrays form so that one AVX operation (or two SSE ones)
/// tests all eight slabs of an axis; then the children and, per octant
/// of ray directions, the order to visit them in. 256 bytes, four whole
/// cache lines.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Wide {
    bounds: [[[f32; 8]; 3]; 2],
    /// A node index, `LEAF | block index`, or [`EMPTY`].
    child: [u32; 8],
    /// Indexed by the octant `s0 | s1 << 1 | s2 << 2` (`sa` set where the
    /// direction's component `a` is negative): eight 4-bit slot numbers,
    /// the first to visit in the low bits. The order is that of the
    /// collapsed binary subtree, each split visited lower child first when
    /// the ray goes up its axis (Embree's BVH8 does the same instead of
    /// sorting by distance); slots past the last child name an empty one.
    order: [u32; 8],
}

/// Up to four triangles of a leaf, lane by lane in the form
/// Möller–Trumbore wants (`v0`, `e1 = v1 - v0`, `e2 = v2 - v0`); padding
/// lanes have zero edges, so their determinant is zero and they never hit.
/// 144 bytes (three cache lines); the lanes' input indices live apart, in
/// `Bvh::ids`, since only a hit needs them.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(16))]
struct Tri4 {
    v0: [[f32; 4]; 3],
    e1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
}

/// Lane-wise results of [`Tri4::intersect`].
struct Hits4 {
    t: [f32; 4],
    u: [f32; 4],
    v: [f32; 4],
}

impl Hits4 {
    fn hit(&self, ids: &[u32; 4], l: usize) -> RayHit {
        RayHit {
            tri: ids[l],
            t: self.t[l],
            u: self.u[l],
            v: self.v[l],
        }
    }
}

impl Tri4 {
    /// The block of up to four triangles and their lanes' input indices
    /// ([`PAD`] for unused lanes).
    fn new(tris: &[[[f32; 3]; 3]], ids: &[u32]) -> (Tri4, [u32; 4]) {
        let mut b = Tri4 {
            v0: [[0.0; 4]; 3],
            e1: [[0.0; 4]; 3],
            e2: [[0.0; 4]; 3],
        };
        let mut lane_ids = [PAD; 4];
        for (l, (v, &id)) in tris.iter().zip(ids).take(4).enumerate() {
            for a in 0..3 {
                b.v0[a][l] = v[0][a];
                b.e1[a][l] = v[1][a] - v[0][a];
                b.e2[a][l] = v[2][a] - v[0][a];
            }
            lane_ids[l] = id;
        }
        (b, lane_ids)
    }

    /// Lane `l` as `v0, e1, e2`.
    fn lane(&self, l: usize) -> [[f32; 3]; 3] {
        [
            [0, 1, 2].map(|a| self.v0[a][l]),
            [0, 1, 2].map(|a| self.e1[a][l]),
            [0, 1, 2].map(|a| self.e2[a][l]),
        ]
    }

    /// Möller and Trumbore 1997, "Fast, minimum storage ray/triangle
    /// intersection", two-sided, on four triangles at once: the bit `l`
    /// of the mask is set when lane `l` is hit with `0 < t < tmax`. Every
    /// lane evaluates the same expressions in the same order, so a
    /// triangle's `t, u, v` do not depend on its lane or its neighbours
    /// (no fused multiply-add: Rust never contracts without being asked).
    #[inline(always)]
    fn intersect(&self, ray: &Ray, tmax: f32) -> (u32, Hits4) {
        let [dx, dy, dz] = ray.dir.map(F4::splat);
        let [ox, oy, oz] = ray.origin.map(F4::splat);
        let [e1x, e1y, e1z] = self.e1.each_ref().map(F4::load);
        let [e2x, e2y, e2z] = self.e2.each_ref().map(F4::load);
        let [v0x, v0y, v0z] = self.v0.each_ref().map(F4::load);
        let zero = F4::splat(0.0);
        let one = F4::splat(1.0);
        let mut h = Hits4 {
            t: [0.0; 4],
            u: [0.0; 4],
            v: [0.0; 4],
        };
        // p = d x e2, det = e1 . p
        let px = dy.mul(e2z).sub(dz.mul(e2y));
        let py = dz.mul(e2x).sub(dx.mul(e2z));
        let pz = dx.mul(e2y).sub(dy.mul(e2x));
        let det = e1x.mul(px).add(e1y.mul(py)).add(e1z.mul(pz));
        let inv = one.div(det);
        // s = o - v0, u = (s . p) / det
        let sx = ox.sub(v0x);
        let sy = oy.sub(v0y);
        let sz = oz.sub(v0z);
        let u = sx.mul(px).add(sy.mul(py)).add(sz.mul(pz)).mul(inv);
        // The comparisons are false for NaN, so a zero determinant
        // (0 * inf) never passes. No early exit on u: whether a block
        // passes it is a coin toss that the branch predictor loses, and
        // the mispredictions cost more than finishing the test
        // (docs/bench/tree.md).
        let mut mask = F4::splat(1e-20).le(det.abs()) & zero.le(u) & u.le(one);
        // q = s x e1, v = (d . q) / det, t = (e2 . q) / det
        let qx = sy.mul(e1z).sub(sz.mul(e1y));
        let qy = sz.mul(e1x).sub(sx.mul(e1z));
        let qz = sx.mul(e1y).sub(sy.mul(e1x));
        let v = dx.mul(qx).add(dy.mul(qy)).add(dz.mul(qz)).mul(inv);
        let t = e2x.mul(qx).add(e2y.mul(qy)).add(e2z.mul(qz)).mul(inv);
        mask &= zero.le(v) & u.add(v).le(one) & zero.lt(t) & t.lt(F4::splat(tmax));
        t.store(&mut h.t);
        u.store(&mut h.u);
        v.store(&mut h.v);
        (mask, h)
    }
}
