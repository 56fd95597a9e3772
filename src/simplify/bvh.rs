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
//! `bvh_simd.rs`). The AVX2 kernels are chosen at run time
//! (`is_x86_feature_detected!`, once per tree); the build targets the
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
//! behind hard-to-predict branches, and it leaves most of the core idle
//! (3.2 M incoherent rays per CPU second on the 100k-triangle torus, 6.4
//! M when the tree fits in cache). [`Bvh::intersect_many`] and
//! [`Bvh::occluded_many`] trace six rays in turn, one step each, each
//! step prefetching what that ray reads next (AMAC, see `Bvh::many`):
//! 6.0 and 7.2 M rays per CPU second on the same rays, with the same
//! answers bit for bit. Callers with many rays at hand (a lighting pass)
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
//! need (a 100k-triangle build takes ~90 ms of CPU, see `benches/bvh.rs`,
//! against seconds of ray casting).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};

#[path = "bvh_simd.rs"]
mod simd;
/// Whether this CPU has AVX2 and FMA, for every kernel compiled twice.
pub(crate) use simd::avx2_available;
use simd::{prefetch, F4};

/// Largest number of triangles in a leaf: one block of four.
pub const MAX_LEAF: usize = 4;
/// Bins per axis: 32 built 7% slower and traced no faster on the torus
/// benchmark (docs/bench/tree.md).
const BINS: usize = 16;
const MAX_DEPTH: usize = 60;

#[derive(Debug, Clone, Copy)]
struct Node {
    min: [f32; 3],
    /// Interior: index of the left child (the right one follows it).
    /// Leaf: index of the first triangle.
    first: u32,
    max: [f32; 3],
    /// Number of triangles; zero for interior nodes.
    count: u32,
}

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
    /// queries take the eight-lane node test of `bvh_simd.rs`, else two
    /// four-lane SSE halves. Both give the same answers, bit for bit.
    avx2: bool,
}

impl Bvh {
    /// Builds the tree over `triangles` (indices into `positions`). Fails
    /// when an index is out of range or a coordinate is not finite.
    pub fn build(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Result<Bvh> {
        // Child references spend their top bit on the leaf flag, and a
        // leaf holds at least one triangle, so this also bounds the blocks.
        if triangles.len() >= LEAF as usize {
            return Err(Error::Invalid(format!(
                "{} triangles exceed the tree's limit of {}",
                triangles.len(),
                LEAF - 1
            )));
        }
        if let Some(p) = positions.iter().find(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(Error::Invalid(format!("non-finite vertex position {p:?}")));
        }
        let mut tri_pos = Vec::with_capacity(triangles.len());
        for (i, t) in triangles.iter().enumerate() {
            let mut v = [[0.0f32; 3]; 3];
            for j in 0..3 {
                v[j] = *positions.get(t[j] as usize).ok_or_else(|| {
                    Error::Invalid(format!(
                        "triangle {i} refers to vertex {} but there are {} vertices",
                        t[j],
                        positions.len()
                    ))
                })?;
            }
            tri_pos.push(v);
        }
        let n = tri_pos.len();
        let centroids: Vec<[f32; 3]> = tri_pos
            .iter()
            .map(|v| [0, 1, 2].map(|a| (v[0][a] + v[1][a] + v[2][a]) * (1.0 / 3.0)))
            .collect();
        let bounds: Vec<Aabb> = tri_pos.iter().map(Aabb::of).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut nodes = Vec::with_capacity(2 * n.max(1));
        // Per node, the axis its split orders its children along (left
        // child lower): the wide nodes' visiting orders are read off it.
        let mut axes: Vec<u8> = Vec::with_capacity(2 * n.max(1));
        let blank = Node {
            min: [0.0; 3],
            first: 0,
            max: [0.0; 3],
            count: 0,
        };
        nodes.push(blank);
        axes.push(0);
        // Work items: (node, start, end, depth).
        let mut work = vec![(0usize, 0usize, n, 0usize)];
        while let Some((node, start, end, depth)) = work.pop() {
            let mut bb = Aabb::empty();
            let mut cb = Aabb::empty();
            for &t in &order[start..end] {
                bb.grow_box(&bounds[t as usize]);
                cb.grow(centroids[t as usize]);
            }
            let count = end - start;
            // A block tests up to four triangles for the price of one, so
            // a node that fits one is always a leaf and a larger one is
            // always split. Past the depth cap (adversarial input only),
            // halving by index adds at most 31 levels.
            // Halving by index keeps the order along the centroids'
            // widest axis only roughly; the axis then only steers the
            // visiting order, never the answers.
            let halve = || (count / 2, cb.widest_axis());
            let split = if count <= MAX_LEAF {
                None
            } else if depth >= MAX_DEPTH {
                Some(halve())
            } else {
                // All centroids equal (duplicated triangles): halve by
                // index so that leaves stay small.
                sah_split(&mut order[start..end], &centroids, &bounds, &cb)
                    .or_else(|| Some(halve()))
            };
            match split {
                Some((mid, axis)) => {
                    let left = nodes.len();
                    nodes.push(blank);
                    nodes.push(blank);
                    axes.push(0);
                    axes.push(0);
                    axes[node] = axis as u8;
                    nodes[node] = Node {
                        min: bb.min,
                        first: left as u32,
                        max: bb.max,
                        count: 0,
                    };
                    work.push((left + 1, start + mid, end, depth + 1));
                    work.push((left, start, start + mid, depth + 1));
                }
                None => {
                    nodes[node] = Node {
                        min: bb.min,
                        first: start as u32,
                        max: bb.max,
                        count: count as u32,
                    };
                }
            }
        }
        let (wide, blocks, ids, depth) = if n == 0 {
            (Vec::new(), Vec::new(), Vec::new(), 0)
        } else {
            collapse(&nodes, &axes, &order, &tri_pos)
        };
        Ok(Bvh {
            wide,
            blocks,
            ids,
            triangles: n,
            depth,
            scale: positions
                .iter()
                .flatten()
                .fold(0.0f32, |m, c| m.max(c.abs())),
            avx2: simd::avx2_available(),
        })
    }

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

    /// The nearest point of the mesh to `p` within `max_dist`.
    pub fn nearest(&self, p: [f32; 3], max_dist: f32) -> Option<Hit> {
        if stack_fits(SHALLOW, self.depth) {
            self.nearest_with::<SHALLOW>(p, max_dist)
        } else {
            self.nearest_with::<DEEP>(p, max_dist)
        }
    }

    /// [`Bvh::nearest`] with a stack of `N` entries, which must hold
    /// `7 depth + 1` (see [`stack_fits`]).
    fn nearest_with<const N: usize>(&self, p: [f32; 3], max_dist: f32) -> Option<Hit> {
        if self.wide.is_empty() {
            return None;
        }
        let mut best_d2 = max_dist * max_dist;
        let mut best: Option<Hit> = None;
        // A triangle is skipped, before its exact (scalar, branchy)
        // closest point, when the distance to its bounding box exceeds the
        // best distance by more than `tol`: both that distance and the
        // exact one are computed within a few ulps of the coordinates
        // (`2^-20 scale` is eight of them), so a skipped triangle could
        // not have been nearer, and the answer is unchanged.
        let tol = self.scale.max(p.iter().fold(0.0f32, |m, c| m.max(c.abs()))) * (1.0 / 1048576.0);
        let skip_above = |best_d2: f32| {
            let r = best_d2.sqrt() + tol;
            r * r
        };
        let mut skip = skip_above(best_d2);
        let mut stack = simd::Stack::<N>::new();
        stack.put(0, 0.0, true);
        while let Some((r, d2)) = stack.pop() {
            if d2 > best_d2 {
                continue;
            }
            if r & LEAF != 0 {
                let bi = (r & !LEAF) as usize;
                let (Some(b), Some(ids)) = (self.blocks.get(bi), self.ids.get(bi)) else {
                    continue;
                };
                let mut lower = [0.0f32; 4];
                simd::tri_box_dist2(b, p, &mut lower);
                for l in 0..4 {
                    if ids[l] == PAD || lower[l] > skip {
                        continue;
                    }
                    let t = b.lane(l);
                    let (q, bary) = closest_on_triangle(p, &t);
                    let d = sub3(q, p);
                    let d2 = dot3(d, d);
                    if d2 <= best_d2 {
                        best_d2 = d2;
                        skip = skip_above(d2);
                        best = Some(Hit {
                            tri: ids[l],
                            point: q,
                            dist2: d2,
                            bary,
                        });
                    }
                }
                continue;
            }
            let Some(w) = self.wide.get(r as usize) else {
                continue;
            };
            let mut dist = [0.0f32; 8];
            simd::box_dist2(w, p, &mut dist);
            let mut kids = [(0u32, 0.0f32); 8];
            let mut nk = 0;
            for l in 0..8 {
                if w.child[l] != EMPTY && dist[l] <= best_d2 {
                    kids[nk] = (w.child[l], dist[l]);
                    nk += 1;
                    self.prefetch(w.child[l]);
                }
            }
            push_far_to_near(&mut stack, &mut kids[..nk]);
        }
        best
    }

    /// The first hit along `ray` with `0 < t < tmax`.
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<RayHit> {
        let mut best = None;
        let mut tmax = tmax;
        self.traverse(ray, &mut tmax, true, |hit| {
            best = Some(hit);
            false
        });
        best
    }

    /// Whether anything is hit along `ray` with `0 < t < tmax`.
    pub fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        let mut tmax = tmax;
        let mut any = false;
        self.traverse(ray, &mut tmax, true, |_| {
            any = true;
            true
        });
        any
    }

    /// [`Bvh::intersect`] of each of `rays`, into `hits[i]` for `rays[i]`
    /// (as far as the shorter of the two slices goes): the same answers,
    /// bit for bit, but faster, since several rays are traced at once
    /// (see [`Bvh::many`]).
    pub fn intersect_many(&self, rays: &[Ray], tmax: f32, hits: &mut [Option<RayHit>]) {
        self.many::<false>(rays, tmax, |i, hit| {
            if let Some(h) = hits.get_mut(i) {
                *h = hit;
            }
        });
    }

    /// [`Bvh::occluded`] of each of `rays`, into `out[i]` for `rays[i]`
    /// (as far as the shorter of the two slices goes), traced several at
    /// once as [`Bvh::intersect_many`] does.
    pub fn occluded_many(&self, rays: &[Ray], tmax: f32, out: &mut [bool]) {
        self.many::<true>(rays, tmax, |i, hit| {
            if let Some(o) = out.get_mut(i) {
                *o = hit.is_some();
            }
        });
    }

    /// Every hit along `ray` with `0 < t < tmax`, in no particular order.
    pub fn all_hits(&self, ray: &Ray, tmax: f32, out: &mut Vec<RayHit>) {
        out.clear();
        let mut tmax = tmax;
        self.traverse(ray, &mut tmax, false, |hit| {
            out.push(hit);
            false
        });
    }

    /// Front-to-back traversal of the eight-wide tree; `on_hit` is called
    /// with each hit closer than the current `tmax` (which then shrinks to
    /// it, unless `shrink` is false: then every hit is reported) and stops
    /// the traversal by returning true.
    #[inline]
    fn traverse(
        &self,
        ray: &Ray,
        tmax: &mut f32,
        shrink: bool,
        on_hit: impl FnMut(RayHit) -> bool,
    ) {
        let shallow = stack_fits(SHALLOW, self.depth);
        if self.avx2 {
            // SAFETY: `avx2` is set only where `simd::avx2_available`
            // found AVX2 and FMA on this CPU.
            unsafe {
                if shallow {
                    simd::traverse_avx2::<SHALLOW>(self, ray, tmax, shrink, on_hit);
                } else {
                    simd::traverse_avx2::<DEEP>(self, ray, tmax, shrink, on_hit);
                }
            }
        } else if shallow {
            self.traverse_with::<false, SHALLOW>(ray, tmax, shrink, on_hit);
        } else {
            self.traverse_with::<false, DEEP>(ray, tmax, shrink, on_hit);
        }
    }

    /// [`Bvh::traverse`] with a stack of `N` entries, which must hold
    /// `7 depth + 1` (see [`stack_fits`]); `AVX` picks the node test, and
    /// is true only inside `simd::traverse_avx2`, which enables the
    /// instructions it needs.
    #[inline(always)]
    fn traverse_with<const AVX: bool, const N: usize>(
        &self,
        ray: &Ray,
        tmax: &mut f32,
        shrink: bool,
        mut on_hit: impl FnMut(RayHit) -> bool,
    ) {
        if self.wide.is_empty() {
            return;
        }
        let (slab, octant) = simd::Slab::of(ray);
        let mut stack = simd::Stack::<N>::new();
        let mut cur = 0u32;
        loop {
            if cur & LEAF != 0 {
                let bi = (cur & !LEAF) as usize;
                if let Some(b) = self.blocks.get(bi) {
                    let (mask, h) = b.intersect(ray, *tmax);
                    if mask != 0 {
                        // Only a hit reads the ids, which live apart.
                        let ids = self.ids.get(bi).unwrap_or(&[PAD; 4]);
                        if shrink {
                            // Report only the nearest lane: the others
                            // are beyond it, and so beyond the new tmax.
                            let mut k = mask.trailing_zeros() as usize;
                            for l in k + 1..4 {
                                if mask & (1 << l) != 0 && h.t[l] < h.t[k] {
                                    k = l;
                                }
                            }
                            *tmax = h.t[k];
                            if on_hit(h.hit(ids, k)) {
                                return;
                            }
                        } else {
                            for l in 0..4 {
                                if mask & (1 << l) != 0 && on_hit(h.hit(ids, l)) {
                                    return;
                                }
                            }
                        }
                    }
                }
            } else if let Some(w) = self.wide.get(cur as usize) {
                let before = stack.len();
                let next = if AVX {
                    // SAFETY: `AVX` is true only when called from
                    // `simd::traverse_avx2`, whose caller checked the CPU.
                    unsafe { simd::visit8_avx2(w, &slab, *tmax, octant, &mut stack) }
                } else {
                    simd::visit8_sse(w, &slab, *tmax, octant, &mut stack)
                };
                // Incoherent rays are bound by cache misses (the tree
                // outgrows L2 at ~70k triangles): start every line of
                // every child pushed now rather than one by one when each
                // is reached.
                for k in 0..stack.len() - before {
                    if let Some(r) = stack.peek(k) {
                        self.prefetch(r);
                    }
                }
                if let Some(next) = next {
                    cur = next;
                    continue;
                }
            }
            // Pop the nearest pending child still in front of tmax.
            loop {
                let Some((r, t)) = stack.pop() else {
                    return;
                };
                if t <= *tmax {
                    cur = r;
                    break;
                }
            }
        }
    }
}

/// One ray in flight in [`Bvh::many_with`]: where its traversal stands.
struct InFlight {
    /// Index of the ray in the caller's slice.
    ray: usize,
    slab: simd::Slab,
    octant: usize,
    tmax: f32,
    /// The node or block to visit next.
    cur: u32,
    best: Option<RayHit>,
    stack: simd::Stack<SHALLOW>,
}

impl InFlight {
    /// Starts ray `i` from the root, reusing the stack's storage.
    #[inline(always)]
    fn start(&mut self, i: usize, ray: &Ray, tmax: f32) {
        let (slab, octant) = simd::Slab::of(ray);
        self.ray = i;
        self.slab = slab;
        self.octant = octant;
        self.tmax = tmax;
        self.cur = 0;
        self.best = None;
        self.stack.clear();
    }
}

/// Rays traced at once by [`Bvh::many`]: enough independent chains to
/// keep the core busy while some wait for memory, few enough that their
/// stacks (`8 SHALLOW + 8` bytes each) stay in L1. On the 100k torus of
/// `benches/bvh.rs` 6 and 8 gave the same speed and 4 was 10 % slower;
/// in cache (10k triangles) 4 was 5 % faster than 6.
const IN_FLIGHT: usize = 6;

impl Bvh {
    /// Traces `rays` [`IN_FLIGHT`] at a time, calling `emit(i, hit)` once
    /// per ray with what [`Bvh::intersect`] (`ANY` false) or
    /// [`Bvh::occluded`] (`ANY` true: some hit, not the nearest) finds.
    ///
    /// Why. A single ray's traversal is one chain of dependent steps
    /// (load a node, test it, pick the next), each waiting for the one
    /// before and behind branches that the predictor often loses; on
    /// incoherent rays the tree's bottom levels also miss the caches
    /// (docs/bench/tree.md). Here each ray advances by one step
    /// (one node or one block) in turn, and at the end of its step
    /// prefetches what its next step reads, which has the other rays'
    /// steps to arrive: the software pipelining of pointer chases of
    /// Kocberber, Falsafi and Grot 2015, "Asynchronous memory access
    /// chaining" (AMAC). A node visit pushes every child met (far to
    /// near, the nearest on top) and the step then pops, instead of going
    /// on with the first child at once: no branch on how many children
    /// were met. The order of the visits is the same as in
    /// [`Bvh::traverse_with`] (the first child met is the one popped
    /// first), so each ray takes the same steps and the answers are the
    /// same bit for bit.
    fn many<const ANY: bool>(
        &self,
        rays: &[Ray],
        tmax: f32,
        mut emit: impl FnMut(usize, Option<RayHit>),
    ) {
        if !stack_fits(SHALLOW, self.depth) {
            // Degenerate trees (see `DEEP`): one at a time.
            for (i, ray) in rays.iter().enumerate() {
                let mut best = None;
                let mut t = tmax;
                self.traverse(ray, &mut t, true, |hit| {
                    best = Some(hit);
                    ANY
                });
                emit(i, best);
            }
        } else if self.avx2 {
            // SAFETY: `avx2` is set only where `simd::avx2_available`
            // found AVX2 and FMA on this CPU.
            unsafe { simd::many_avx2::<ANY>(self, rays, tmax, emit) }
        } else {
            self.many_with::<false, ANY>(rays, tmax, emit);
        }
    }

    /// [`Bvh::many`] on a tree that [`SHALLOW`] serves, with the node
    /// test `AVX` picks (see [`Bvh::traverse_with`]).
    #[inline(always)]
    fn many_with<const AVX: bool, const ANY: bool>(
        &self,
        rays: &[Ray],
        tmax: f32,
        mut emit: impl FnMut(usize, Option<RayHit>),
    ) {
        if self.wide.is_empty() {
            for i in 0..rays.len() {
                emit(i, None);
            }
            return;
        }
        let mut lanes: [(bool, InFlight); IN_FLIGHT] = std::array::from_fn(|_| {
            let (slab, octant) = simd::Slab::of(&Ray {
                origin: [0.0; 3],
                dir: [1.0; 3],
            });
            let f = InFlight {
                ray: 0,
                slab,
                octant,
                tmax,
                cur: 0,
                best: None,
                stack: simd::Stack::new(),
            };
            (false, f)
        });
        let mut next = 0;
        for (live, f) in lanes.iter_mut() {
            if let Some(ray) = rays.get(next) {
                f.start(next, ray, tmax);
                *live = true;
                next += 1;
            }
        }
        let mut live_count = lanes.iter().filter(|l| l.0).count();
        while live_count > 0 {
            for (live, f) in lanes.iter_mut() {
                if !*live {
                    continue;
                }
                let Some(ray) = rays.get(f.ray) else {
                    *live = false;
                    live_count -= 1;
                    continue;
                };
                if self.step::<AVX, ANY>(f, ray) {
                    emit(f.ray, f.best);
                    match rays.get(next) {
                        Some(r) => {
                            f.start(next, r, tmax);
                            next += 1;
                        }
                        None => {
                            *live = false;
                            live_count -= 1;
                        }
                    }
                }
            }
        }
    }

    /// One step of `f`'s traversal, as one turn of the loop of
    /// [`Bvh::traverse_with`] (visit the current node or test the current
    /// leaf, then pick the next): true when the ray is done.
    #[inline(always)]
    fn step<const AVX: bool, const ANY: bool>(&self, f: &mut InFlight, ray: &Ray) -> bool {
        let cur = f.cur;
        if cur & LEAF != 0 {
            let bi = (cur & !LEAF) as usize;
            if let Some(b) = self.blocks.get(bi) {
                let (mask, h) = b.intersect(ray, f.tmax);
                if mask != 0 {
                    let ids = self.ids.get(bi).unwrap_or(&[PAD; 4]);
                    let mut k = mask.trailing_zeros() as usize;
                    for l in k + 1..4 {
                        if mask & (1 << l) != 0 && h.t[l] < h.t[k] {
                            k = l;
                        }
                    }
                    f.tmax = h.t[k];
                    f.best = Some(h.hit(ids, k));
                    if ANY {
                        return true;
                    }
                }
            }
        } else if let Some(w) = self.wide.get(cur as usize) {
            if AVX {
                // SAFETY: `AVX` is true only when called from
                // `simd::many_avx2`, whose caller checked the CPU.
                unsafe { simd::visit8_all_avx2(w, &f.slab, f.tmax, f.octant, &mut f.stack) }
            } else {
                simd::visit8_all_sse(w, &f.slab, f.tmax, f.octant, &mut f.stack)
            }
        }
        loop {
            let Some((r, t)) = f.stack.pop() else {
                return true;
            };
            if t <= f.tmax {
                f.cur = r;
                // This ray's next step comes after the other rays' ones:
                // time for its node or block to arrive. The address is
                // picked without a branch; a prefetch never faults.
                let leaf = r & LEAF != 0;
                let i = (r & !LEAF) as usize;
                let (base, size) = if leaf {
                    (
                        self.blocks.as_ptr().cast::<u8>(),
                        std::mem::size_of::<Tri4>(),
                    )
                } else {
                    (self.wide.as_ptr().cast::<u8>(), std::mem::size_of::<Wide>())
                };
                simd::prefetch_lines(base.wrapping_add(i.wrapping_mul(size)));
                return false;
            }
        }
    }
}

impl Bvh {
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

/// Sorts `kids` by distance (insertion sort: at most eight) and pushes
/// them far to near, so that the nearest is popped first.
#[inline(always)]
fn push_far_to_near<const N: usize>(stack: &mut simd::Stack<N>, kids: &mut [(u32, f32)]) {
    for i in 1..kids.len() {
        let mut j = i;
        while j > 0 && kids[j - 1].1 < kids[j].1 {
            kids.swap(j - 1, j);
            j -= 1;
        }
    }
    for &(r, d) in kids.iter() {
        stack.put(r, d, true);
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
        // the mispredictions cost more than finishing the test (10 % of
        // a ray on the 10k-triangle torus).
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

/// Collapses the binary tree into an eight-wide one (Wald et al. 2008,
/// "Getting rid of packets"; eight wide as in Embree's BVH8, Wald et al.
/// 2014): each wide node takes a binary node's children and keeps opening
/// the largest interior one until it holds eight. Cutting the depth cuts
/// the dependent node fetches of a ray, which dominate its cost once the
/// tree outgrows the caches. Each leaf becomes one [`Tri4`] block (a leaf
/// larger than a block, only possible past the depth cap, is cut into a
/// small binary tree of blocks first).
fn collapse(
    nodes: &[Node],
    axes: &[u8],
    order: &[u32],
    tri_pos: &[[[f32; 3]; 3]],
) -> (Vec<Wide>, Vec<Tri4>, Vec<[u32; 4]>, usize) {
    let mut wide = Vec::with_capacity(nodes.len() / 4 + 1);
    let mut blocks = Vec::with_capacity(nodes.len() / 2 + 1);
    let mut ids = Vec::with_capacity(nodes.len() / 2 + 1);
    let empty = Wide {
        bounds: [[[f32::INFINITY; 8]; 3], [[f32::NEG_INFINITY; 8]; 3]],
        child: [EMPTY; 8],
        order: [visit_order(&[0]); 8],
    };
    let Some(root) = nodes.first() else {
        return (wide, blocks, ids, 0);
    };
    let leaf = |n: &Node, blocks: &mut Vec<Tri4>, block_ids: &mut Vec<[u32; 4]>| {
        let first = n.first as usize;
        let last = first + n.count as usize;
        let ids = order.get(first..last).unwrap_or(&[]);
        let tris: Vec<[[f32; 3]; 3]> = ids.iter().map(|&i| tri_pos[i as usize]).collect();
        let (b, lane_ids) = Tri4::new(&tris, ids);
        blocks.push(b);
        block_ids.push(lane_ids);
        LEAF | (blocks.len() - 1) as u32
    };
    wide.push(empty);
    let area = |n: &Node| {
        let d = sub3(n.max, n.min);
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    };
    // Work items: (binary node, wide node, its wide depth).
    let mut work = vec![(0usize, 0usize, 1usize)];
    let mut depth = 1;
    if root.count > 0 {
        // A single-leaf tree: one wide node with one leaf slot.
        work.clear();
        let w = &mut wide[0];
        for a in 0..3 {
            w.bounds[0][a][0] = root.min[a];
            w.bounds[1][a][0] = root.max[a];
        }
        w.child[0] = leaf(root, &mut blocks, &mut ids);
    }
    while let Some((bin, wi, d)) = work.pop() {
        depth = depth.max(d);
        let l = nodes[bin].first as usize;
        let mut kids: Vec<usize> = vec![l, l + 1];
        while kids.len() < 8 {
            let best = kids
                .iter()
                .enumerate()
                .filter(|(_, &k)| nodes[k].count == 0)
                .max_by(|a, b| area(&nodes[*a.1]).total_cmp(&area(&nodes[*b.1])))
                .map(|(i, _)| i);
            let Some(i) = best else {
                break;
            };
            let k = kids.swap_remove(i);
            let f = nodes[k].first as usize;
            kids.push(f);
            kids.push(f + 1);
        }
        let mut w = empty;
        for (octant, o) in w.order.iter_mut().enumerate() {
            *o = subtree_order(nodes, axes, bin, &kids, octant);
        }
        for (slot, &k) in kids.iter().enumerate() {
            let n = nodes[k];
            for a in 0..3 {
                w.bounds[0][a][slot] = n.min[a];
                w.bounds[1][a][slot] = n.max[a];
            }
            if n.count > 0 {
                w.child[slot] = leaf(&n, &mut blocks, &mut ids);
            } else {
                let id = wide.len();
                wide.push(empty);
                w.child[slot] = id as u32;
                work.push((k, id, d + 1));
            }
        }
        wide[wi] = w;
    }
    (wide, blocks, ids, depth)
}

/// The slots of `kids` (binary nodes under `bin`, covering it) in the
/// order a ray of direction `octant` (see [`Wide::order`]) meets them
/// when each split's lower child comes first along its axis when the ray
/// goes up that axis, packed as [`Wide::order`] wants.
fn subtree_order(nodes: &[Node], axes: &[u8], bin: usize, kids: &[usize], octant: usize) -> u32 {
    let mut seq = [7usize; 8];
    let mut len = 0;
    // A binary subtree with at most eight leaves holds at most 15 nodes,
    // and this depth-first walk keeps at most one pending sibling per
    // level.
    let mut todo = [0usize; 16];
    todo[0] = bin;
    let mut sp = 1;
    while sp > 0 {
        sp -= 1;
        let b = todo[sp];
        if let Some(slot) = kids.iter().position(|&k| k == b) {
            if let Some(s) = seq.get_mut(len) {
                *s = slot;
                len += 1;
            }
            continue;
        }
        let f = nodes[b].first as usize;
        let down = (octant >> axes.get(b).copied().unwrap_or(0)) & 1 != 0;
        // Last pushed, first visited.
        let pair = if down { [f, f + 1] } else { [f + 1, f] };
        for c in pair {
            if let Some(t) = todo.get_mut(sp) {
                *t = c;
                sp += 1;
            }
        }
    }
    visit_order(&seq[..len])
}

/// Packs slot numbers, first to visit in the low bits (see
/// [`Wide::order`]); positions past `seq` name slot 7, which is empty
/// whenever `seq` holds fewer than eight.
fn visit_order(seq: &[usize]) -> u32 {
    (0..8).fold(0, |o, k| {
        o | (seq.get(k).copied().unwrap_or(7) as u32 & 7) << (4 * k)
    })
}

/// The closest point of a triangle (`v0, e1, e2`) to `p` and its
/// barycentric coordinates (Ericson, "Real-Time Collision Detection",
/// section 5.1.5, by Voronoi regions). Always inlined: `Locator::new`
/// calls it for every (cell, triangle) pair it considers, and when the
/// compiler chose a call there instead (as it did in some builds), the
/// locator's build took 2.4-2.7 s instead of 1.3-1.8 s at 20M points.
#[inline(always)]
pub fn closest_on_triangle(p: [f32; 3], t: &[[f32; 3]; 3]) -> ([f32; 3], [f32; 3]) {
    let [a, ab, ac] = *t;
    let ap = sub3(p, a);
    let d1 = dot3(ab, ap);
    let d2 = dot3(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let b = add3(a, ab);
    let bp = sub3(p, b);
    let d3 = dot3(ab, bp);
    let d4 = dot3(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add3(a, scale3(ab, v)), [1.0 - v, v, 0.0]);
    }
    let c = add3(a, ac);
    let cp = sub3(p, c);
    let d5 = dot3(ab, cp);
    let d6 = dot3(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add3(a, scale3(ac, w)), [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        let bc = sub3(c, b);
        return (add3(b, scale3(bc, w)), [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if denom.abs() < f32::MIN_POSITIVE {
        // Degenerate (zero-area) triangle that no region above claimed.
        return (a, [1.0, 0.0, 0.0]);
    }
    let inv = 1.0 / denom;
    let v = vb * inv;
    let w = vc * inv;
    (
        add3(a, add3(scale3(ab, v), scale3(ac, w))),
        [1.0 - v - w, v, w],
    )
}

/// Binned SAH split of `order` (Wald 2007): partitions it in place and
/// returns the size of the left part and the split axis, or `None` when
/// the centroids do not spread. A child costs its area times its number of [`Tri4`] blocks
/// rather than of triangles, since a block is tested as one (as Embree's
/// builders weigh multi-triangle leaves, Wald et al. 2014), which
/// favours children that fill their blocks.
fn sah_split(
    order: &mut [u32],
    centroids: &[[f32; 3]],
    bounds: &[Aabb],
    cb: &Aabb,
) -> Option<(usize, usize)> {
    let n = order.len();
    let mut best: Option<(f32, usize, f32)> = None; // (cost, axis, split position)
    for axis in 0..3 {
        let lo = cb.min[axis];
        let ext = cb.max[axis] - lo;
        // Also skips a NaN extent (never produced: inputs are checked finite).
        if ext.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let scale = BINS as f32 / ext;
        let mut bins = [(Aabb::empty(), 0u32); BINS];
        for &t in order.iter() {
            let b = (((centroids[t as usize][axis] - lo) * scale) as usize).min(BINS - 1);
            bins[b].0.grow_box(&bounds[t as usize]);
            bins[b].1 += 1;
        }
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0u32; BINS];
        let mut acc = Aabb::empty();
        let mut cnt = 0;
        for i in (1..BINS).rev() {
            acc.grow_box(&bins[i].0);
            cnt += bins[i].1;
            right_area[i] = acc.area();
            right_count[i] = cnt;
        }
        let mut acc = Aabb::empty();
        let mut cnt = 0;
        for i in 0..BINS - 1 {
            acc.grow_box(&bins[i].0);
            cnt += bins[i].1;
            if cnt == 0 || right_count[i + 1] == 0 {
                continue;
            }
            let cost = acc.area() * blocks(cnt) + right_area[i + 1] * blocks(right_count[i + 1]);
            match best {
                Some(b) if b.0 <= cost => {}
                _ => best = Some((cost, axis, lo + (i + 1) as f32 / scale)),
            }
        }
    }
    // Only nodes too big for one leaf get here, so the split is taken
    // whatever its cost; the cost only chooses among splits.
    let (_, axis, pos) = best?;
    let found = axis;
    let lo = cb.min[axis];
    let scale = BINS as f32 / (cb.max[axis] - lo);
    let bin_of = |t: u32| (((centroids[t as usize][axis] - lo) * scale) as usize).min(BINS - 1);
    let split_bin = (((pos - lo) * scale).round() as usize).min(BINS);
    let mut i = 0;
    let mut j = n;
    while i < j {
        if bin_of(order[i]) < split_bin {
            i += 1;
        } else {
            j -= 1;
            order.swap(i, j);
        }
    }
    (i > 0 && i < n).then_some((i, found))
}

/// Blocks of [`MAX_LEAF`] that `n` triangles fill, as the SAH weight.
fn blocks(n: u32) -> f32 {
    n.div_ceil(MAX_LEAF as u32) as f32
}

#[derive(Debug, Clone, Copy)]
struct Aabb {
    min: [f32; 3],
    max: [f32; 3],
}

impl Aabb {
    fn empty() -> Self {
        Aabb {
            min: [f32::INFINITY; 3],
            max: [f32::NEG_INFINITY; 3],
        }
    }
    fn of(v: &[[f32; 3]; 3]) -> Self {
        let mut b = Aabb::empty();
        for p in v {
            b.grow(*p);
        }
        b
    }
    fn grow(&mut self, p: [f32; 3]) {
        for a in 0..3 {
            self.min[a] = self.min[a].min(p[a]);
            self.max[a] = self.max[a].max(p[a]);
        }
    }
    fn grow_box(&mut self, b: &Aabb) {
        for a in 0..3 {
            self.min[a] = self.min[a].min(b.min[a]);
            self.max[a] = self.max[a].max(b.max[a]);
        }
    }
    /// The axis of the largest extent (0 for an empty box).
    fn widest_axis(&self) -> usize {
        let d = sub3(self.max, self.min);
        if d[1] > d[0] && d[1] >= d[2] {
            1
        } else if d[2] > d[0] && d[2] > d[1] {
            2
        } else {
            0
        }
    }
    fn area(&self) -> f32 {
        let d = sub3(self.max, self.min);
        if d[0] < 0.0 {
            return 0.0;
        }
        2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
    }
}

#[inline]
pub(crate) fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub(crate) fn scale3(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub(crate) fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn cross3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// splitmix64, uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn f32(&mut self) -> f32 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// Small random triangles in a 10-unit cube, overlapping and
    /// intersecting; every vertex coordinate is a multiple of 1/64 so that
    /// rays can start exactly on box planes.
    fn soup(n: usize, seed: u64) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut rng = Rng(seed);
        let snap = |x: f32| (x * 64.0).round() / 64.0;
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for i in 0..n {
            let c = [0, 1, 2].map(|_| rng.f32() * 10.0);
            for _ in 0..3 {
                pos.push([0, 1, 2].map(|a| snap(c[a] + rng.f32() - 0.5)));
            }
            let b = 3 * i as u32;
            tris.push([b, b + 1, b + 2]);
        }
        (pos, tris)
    }

    /// Copies of `bvh` forced onto the four-lane SSE (or portable) path.
    fn portable(bvh: &Bvh) -> Bvh {
        let mut b = bvh.clone();
        b.avx2 = false;
        b
    }

    /// Rays of every kind the traversal special-cases: general ones,
    /// directions with one or two zero components (infinite inverses),
    /// negative zeros, and origins lying exactly on vertex coordinates
    /// (hence on box planes, where a zero component gives `0 * inf`).
    fn rays(pos: &[[f32; 3]], count: usize, seed: u64) -> Vec<Ray> {
        let mut rng = Rng(seed);
        (0..count)
            .map(|i| {
                let mut o = [0, 1, 2].map(|_| rng.f32() * 10.0);
                let mut d = [0, 1, 2].map(|_| rng.f32() - 0.5);
                match i % 5 {
                    1 => d[i % 3] = 0.0,
                    2 => {
                        d[i % 3] = -0.0;
                        d[(i + 1) % 3] = 0.0;
                    }
                    3 => o = pos[(i * 7) % pos.len()],
                    4 => {
                        o[i % 3] = pos[(i * 11) % pos.len()][i % 3];
                        d[i % 3] = 0.0;
                    }
                    _ => {}
                }
                Ray { origin: o, dir: d }
            })
            .collect()
    }

    fn sorted(hits: &[RayHit]) -> Vec<(u32, u32, u32, u32)> {
        let mut v: Vec<_> = hits
            .iter()
            .map(|h| (h.tri, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()))
            .collect();
        v.sort_unstable();
        v
    }

    /// The portable path on its own against brute force (one
    /// single-triangle tree per triangle, also portable), and, where this
    /// CPU has AVX2, the AVX2 path against the portable one bit for bit:
    /// the AVX2 kernels must be the same arithmetic in wider registers.
    #[test]
    fn portable_and_avx2_paths_agree_with_brute_force() {
        let (pos, tris) = soup(1500, 3);
        let bvh = Bvh::build(&pos, &tris).unwrap();
        // Which kernels this run compares (issue 22, item 24): shown with
        // `--nocapture`, and by the test's failure message otherwise.
        eprintln!(
            "kernels compared: ray traversal portable (SSE) against brute force{}",
            if bvh.avx2 {
                ", AVX2 against portable"
            } else {
                "; no AVX2+FMA on this CPU, AVX2 path not run"
            }
        );
        let sse = portable(&bvh);
        let singles: Vec<Bvh> = tris
            .iter()
            .map(|t| portable(&Bvh::build(&pos, std::slice::from_ref(t)).unwrap()))
            .collect();
        let (mut all_sse, mut all_avx) = (Vec::new(), Vec::new());
        let mut hit_rays = 0;
        for ray in rays(&pos, 400, 4) {
            let tmax = 20.0;
            let brute: Vec<RayHit> = singles
                .iter()
                .filter_map(|one| one.intersect(&ray, tmax))
                .collect();
            let bmin = brute.iter().map(|h| h.t).fold(f32::INFINITY, f32::min);
            sse.all_hits(&ray, tmax, &mut all_sse);
            assert_eq!(all_sse.len(), brute.len(), "all_hits {ray:?}");
            match sse.intersect(&ray, tmax) {
                Some(h) => {
                    hit_rays += 1;
                    assert_eq!(h.t.to_bits(), bmin.to_bits(), "{ray:?}");
                    assert!(sse.occluded(&ray, tmax));
                }
                None => {
                    assert!(brute.is_empty(), "{ray:?}");
                    assert!(!sse.occluded(&ray, tmax));
                }
            }
            if bvh.avx2 {
                assert_eq!(bvh.intersect(&ray, tmax), sse.intersect(&ray, tmax));
                assert_eq!(bvh.occluded(&ray, tmax), sse.occluded(&ray, tmax));
                bvh.all_hits(&ray, tmax, &mut all_avx);
                assert_eq!(sorted(&all_avx), sorted(&all_sse));
            }
        }
        assert!(hit_rays > 50, "test rays should hit: {hit_rays}");
    }

    /// The batch entry points trace several rays at once but take each
    /// ray's steps in the same order as the one-ray ones, so they must
    /// give the same answers bit for bit, on both paths; the rays are more
    /// than [`IN_FLIGHT`] and not a multiple of it, so that lanes are
    /// refilled and some run dry first.
    #[test]
    fn batch_queries_equal_single_ray_queries() {
        let (pos, tris) = soup(1500, 5);
        let bvh = Bvh::build(&pos, &tris).unwrap();
        let rays = rays(&pos, 4 * IN_FLIGHT * 25 + 3, 6);
        let tmax = 20.0;
        for tree in [portable(&bvh), bvh.clone()] {
            let mut hits = vec![None; rays.len()];
            tree.intersect_many(&rays, tmax, &mut hits);
            let mut occ = vec![false; rays.len()];
            tree.occluded_many(&rays, tmax, &mut occ);
            for (i, ray) in rays.iter().enumerate() {
                assert_eq!(hits[i], tree.intersect(ray, tmax), "{ray:?}");
                assert_eq!(occ[i], tree.occluded(ray, tmax), "{ray:?}");
            }
            assert!(hits.iter().filter(|h| h.is_some()).count() > 50);
            // A shorter output slice takes the first answers only.
            let mut few = vec![None; 7];
            tree.intersect_many(&rays, tmax, &mut few);
            assert_eq!(few[..], hits[..7]);
        }
        let empty = Bvh::build(&[], &[]).unwrap();
        let mut hits = vec![
            Some(RayHit {
                tri: 0,
                t: 1.0,
                u: 0.0,
                v: 0.0
            });
            3
        ];
        empty.intersect_many(&rays[..3], tmax, &mut hits);
        assert_eq!(hits, vec![None; 3]);
    }

    /// The deep-tree stack (see [`stack_fits`]) on the portable path:
    /// triangles in the planes `x = 1.08^i` give a tree past the depth
    /// cap; from between planes `k` and `k + 1` along +x the first hit is
    /// plane `k + 1` and every plane beyond is hit.
    #[test]
    fn portable_path_deep_tree() {
        let n = 1000;
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for i in 0..n {
            let x = 1.08f32.powi(i);
            let b = pos.len() as u32;
            pos.extend([[x, -1.0, -1.0], [x, 2.0, -1.0], [x, -1.0, 2.0]]);
            tris.push([b, b + 1, b + 2]);
        }
        let bvh = Bvh::build(&pos, &tris).unwrap();
        assert!(!stack_fits(SHALLOW, bvh.depth()), "depth {}", bvh.depth());
        let sse = portable(&bvh);
        let mut all = Vec::new();
        for k in (0..n - 1).step_by(7) {
            let ray = Ray {
                origin: [1.08f32.powi(k) * 1.04, 0.1, 0.2],
                dir: [1.0, 0.0, 0.0],
            };
            let hit = sse.intersect(&ray, f32::INFINITY).unwrap();
            assert_eq!(hit.tri, k as u32 + 1);
            // The batch entry points fall back to one ray at a time here.
            let mut many = [None];
            sse.intersect_many(&[ray], f32::INFINITY, &mut many);
            assert_eq!(many[0], Some(hit));
            let mut occ = [false];
            bvh.occluded_many(&[ray], f32::INFINITY, &mut occ);
            assert!(occ[0]);
            sse.all_hits(&ray, f32::INFINITY, &mut all);
            assert_eq!(all.len(), (n - 1 - k) as usize);
            if bvh.avx2 {
                assert_eq!(bvh.intersect(&ray, f32::INFINITY), Some(hit));
            }
        }
    }
}
