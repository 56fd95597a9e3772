//! The triangle tree: a bounding-volume hierarchy over the low-resolution
//! triangles, for nearest-triangle queries (baking normal maps from every
//! original point) and ray casting (lighting).
//!
//! Input: triangle vertex positions as `f32` relative to an origin (see
//! [`crate::scan::Origin`]). Output: a binary SAH tree, built and then
//! collapsed into a flattened four-wide tree (child bounds stored axis by
//! axis so that one node's four slab tests run side by side), with leaves
//! of at most [`MAX_LEAF`] triangles stored contiguously as `v0, e1, e2`
//! (the form Möller–Trumbore wants). Memory: 40 bytes per triangle plus
//! fewer wide nodes than leaves, 128 bytes each (about 15 bytes per
//! triangle in practice, `128 n` at worst); the binary tree (32 bytes a
//! node) exists only during the build. Built by one thread; queries take
//! `&self` and run on any number of threads. Traversal is iterative with a
//! fixed 96-entry stack; the builder caps the binary depth at 60, so the
//! wide depth is at most 30 and the stack (three siblings per level)
//! cannot overflow.
//!
//! Why binned SAH (Wald 2007, "On fast construction of SAH-based bounding
//! volume hierarchies") rather than a Morton-ordered build (LBVH, Karras
//! 2012): the lighting stage casts many incoherent rays per triangle, and
//! the SAH places splits by the probability that a random ray visits a
//! child, while a Morton order splits at spatial-median bits whatever the
//! triangles' sizes; LBVH buys build speed that this pipeline does not
//! need (a 100k-triangle build takes ~70 ms, see `benches/bvh.rs`, against
//! seconds of ray casting).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};

/// Largest number of triangles in a leaf.
pub const MAX_LEAF: usize = 8;
/// Nodes of at most this many triangles are always leaves.
const MIN_SPLIT: usize = 5;
const BINS: usize = 16;
/// Cost of a traversal step relative to a triangle test, for the SAH.
const TRAVERSAL_COST: f32 = 2.0;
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
    /// The binary SAH tree collapsed to four children per node.
    wide: Vec<Wide>,
    /// Per stored triangle: v0, e1 = v1 - v0, e2 = v2 - v0.
    tris: Vec<[[f32; 3]; 3]>,
    ids: Vec<u32>,
}

impl Bvh {
    /// Builds the tree over `triangles` (indices into `positions`). Fails
    /// when an index is out of range or a coordinate is not finite.
    pub fn build(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Result<Bvh> {
        if triangles.len() >= u32::MAX as usize / 2 {
            return Err(Error::Invalid(format!(
                "{} triangles exceed the tree's limit of {}",
                triangles.len(),
                u32::MAX / 2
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
        nodes.push(Node {
            min: [0.0; 3],
            first: 0,
            max: [0.0; 3],
            count: 0,
        });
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
            let split = if count < MIN_SPLIT || depth >= MAX_DEPTH {
                None
            } else {
                sah_split(&mut order[start..end], &centroids, &bounds, &cb).or(
                    // All centroids equal (duplicated triangles): halve by
                    // index so that leaves stay small.
                    if count > MAX_LEAF {
                        Some(count / 2)
                    } else {
                        None
                    },
                )
            };
            match split {
                Some(mid) => {
                    let left = nodes.len();
                    nodes.push(Node {
                        min: [0.0; 3],
                        first: 0,
                        max: [0.0; 3],
                        count: 0,
                    });
                    nodes.push(Node {
                        min: [0.0; 3],
                        first: 0,
                        max: [0.0; 3],
                        count: 0,
                    });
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
        let tris = order
            .iter()
            .map(|&t| {
                let v = tri_pos[t as usize];
                [v[0], sub3(v[1], v[0]), sub3(v[2], v[0])]
            })
            .collect();
        let wide = if n == 0 { Vec::new() } else { collapse(&nodes) };
        Ok(Bvh {
            wide,
            tris,
            ids: order,
        })
    }

    pub fn triangles(&self) -> usize {
        self.tris.len()
    }

    /// Nodes of the four-wide tree.
    pub fn nodes(&self) -> usize {
        self.wide.len()
    }

    /// The nearest point of the mesh to `p` within `max_dist`.
    pub fn nearest(&self, p: [f32; 3], max_dist: f32) -> Option<Hit> {
        if self.tris.is_empty() || self.wide.is_empty() {
            return None;
        }
        let mut best_d2 = max_dist * max_dist;
        let mut best: Option<Hit> = None;
        let mut stack = [(0u32, 0.0f32); WIDE_STACK];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (ni, d2) = stack[sp];
            if d2 > best_d2 {
                continue;
            }
            let Some(w) = self.wide.get(ni as usize) else {
                continue;
            };
            let mut dist = [0.0f32; 4];
            for a in 0..3 {
                for l in 0..4 {
                    let below = w.min[a][l] - p[a];
                    let above = p[a] - w.max[a][l];
                    let d = if below > above { below } else { above };
                    let d = if d > 0.0 { d } else { 0.0 };
                    dist[l] += d * d;
                }
            }
            let mut inner = [(0u32, 0.0f32); 4];
            let mut ninner = 0;
            for l in 0..4 {
                if w.count[l] == EMPTY || dist[l] > best_d2 {
                    continue;
                }
                if w.count[l] == 0 {
                    inner[ninner] = (w.child[l], dist[l]);
                    ninner += 1;
                    continue;
                }
                let first = w.child[l] as usize;
                let last = first + w.count[l] as usize;
                for (k, t) in self.tris.get(first..last).unwrap_or(&[]).iter().enumerate() {
                    let (q, bary) = closest_on_triangle(p, t);
                    let d = sub3(q, p);
                    let d2 = dot3(d, d);
                    if d2 <= best_d2 {
                        best_d2 = d2;
                        best = Some(Hit {
                            tri: self.ids[first + k],
                            point: q,
                            dist2: d2,
                            bary,
                        });
                    }
                }
            }
            let inner = &mut inner[..ninner];
            inner.sort_unstable_by(|a, b| b.1.total_cmp(&a.1));
            for &(c, d) in inner.iter() {
                if sp < WIDE_STACK {
                    stack[sp] = (c, d);
                    sp += 1;
                }
            }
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

    /// Every hit along `ray` with `0 < t < tmax`, in no particular order.
    pub fn all_hits(&self, ray: &Ray, tmax: f32, out: &mut Vec<RayHit>) {
        out.clear();
        let mut tmax = tmax;
        self.traverse(ray, &mut tmax, false, |hit| {
            out.push(hit);
            false
        });
    }

    /// Front-to-back traversal of the four-wide tree; `on_hit` is called
    /// with each hit closer than the current `tmax` (which then shrinks to
    /// it) and stops the traversal by returning true.
    #[inline]
    /// With `shrink` false, `tmax` stays put and every hit is reported.
    fn traverse(
        &self,
        ray: &Ray,
        tmax: &mut f32,
        shrink: bool,
        mut on_hit: impl FnMut(RayHit) -> bool,
    ) {
        if self.tris.is_empty() || self.wide.is_empty() {
            return;
        }
        let inv = inv_dir(ray.dir);
        let o = ray.origin;
        let mut stack = [(0u32, 0.0f32); WIDE_STACK];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (ni, tn) = stack[sp];
            if tn > *tmax {
                continue;
            }
            let Some(w) = self.wide.get(ni as usize) else {
                continue;
            };
            // Four slab tests side by side; written lane-wise so that the
            // compiler keeps them in one vector register per quantity.
            let mut t0 = [0.0f32; 4];
            let mut t1 = [*tmax; 4];
            for a in 0..3 {
                for l in 0..4 {
                    let ta = (w.min[a][l] - o[a]) * inv[a];
                    let tb = (w.max[a][l] - o[a]) * inv[a];
                    let (lo, hi) = if ta < tb { (ta, tb) } else { (tb, ta) };
                    t0[l] = if lo > t0[l] { lo } else { t0[l] };
                    t1[l] = if hi < t1[l] { hi } else { t1[l] };
                }
            }
            // Leaves are intersected at once; interior children are pushed
            // far to near so that the nearest is popped first.
            let mut inner = [(0u32, 0.0f32); 4];
            let mut ninner = 0;
            for l in 0..4 {
                // `t0 > t1` is a miss; t0/t1 are never NaN here (see the
                // comparisons above), so this is `!(t0 <= t1)`.
                if t0[l] > t1[l] || w.count[l] == EMPTY {
                    continue;
                }
                if w.count[l] == 0 {
                    inner[ninner] = (w.child[l], t0[l]);
                    ninner += 1;
                    continue;
                }
                let first = w.child[l] as usize;
                let last = first + w.count[l] as usize;
                for (k, t) in self.tris.get(first..last).unwrap_or(&[]).iter().enumerate() {
                    if let Some((tt, u, v)) = moller_trumbore(ray, t, *tmax) {
                        if shrink {
                            *tmax = tt;
                        }
                        if on_hit(RayHit {
                            tri: self.ids[first + k],
                            t: tt,
                            u,
                            v,
                        }) {
                            return;
                        }
                    }
                }
            }
            let inner = &mut inner[..ninner];
            inner.sort_unstable_by(|a, b| b.1.total_cmp(&a.1));
            for &(c, t) in inner.iter() {
                if sp < WIDE_STACK {
                    stack[sp] = (c, t);
                    sp += 1;
                }
            }
        }
    }
}

/// Marks an unused child slot of a [`Wide`] node.
const EMPTY: u32 = u32::MAX;
/// A four-wide tree over at most 60 binary levels has at most 30 levels,
/// each leaving at most three siblings on the stack.
const WIDE_STACK: usize = 96;

/// A node of the four-wide tree: the bounds of its four children, axis by
/// axis, in structure-of-arrays form (two cache lines).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Wide {
    min: [[f32; 4]; 3],
    max: [[f32; 4]; 3],
    /// Interior child: its node index; leaf child: its first triangle.
    child: [u32; 4],
    /// 0 for an interior child, the triangle count for a leaf, [`EMPTY`].
    count: [u32; 4],
}

/// Collapses the binary tree into a four-wide one (Wald et al. 2008,
/// "Getting rid of packets"): each wide node takes a binary node's
/// children and keeps opening the largest interior one until it holds four.
/// Halving the depth halves the dependent node fetches of a ray, which
/// dominate its cost once the tree outgrows the caches.
fn collapse(nodes: &[Node]) -> Vec<Wide> {
    let mut wide = Vec::with_capacity(nodes.len() / 2 + 1);
    let empty = Wide {
        min: [[0.0; 4]; 3],
        max: [[0.0; 4]; 3],
        child: [0; 4],
        count: [EMPTY; 4],
    };
    let Some(root) = nodes.first() else {
        return wide;
    };
    wide.push(empty);
    let area = |n: &Node| {
        let d = sub3(n.max, n.min);
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    };
    let mut work = vec![(0usize, 0usize)];
    if root.count > 0 {
        // A single-leaf tree: one wide node with one leaf slot.
        work.clear();
        let w = &mut wide[0];
        for a in 0..3 {
            w.min[a][0] = root.min[a];
            w.max[a][0] = root.max[a];
        }
        w.child[0] = root.first;
        w.count[0] = root.count;
    }
    while let Some((bin, wi)) = work.pop() {
        let l = nodes[bin].first as usize;
        let mut kids: Vec<usize> = vec![l, l + 1];
        while kids.len() < 4 {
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
        for (slot, &k) in kids.iter().enumerate() {
            let n = nodes[k];
            for a in 0..3 {
                w.min[a][slot] = n.min[a];
                w.max[a][slot] = n.max[a];
            }
            if n.count > 0 {
                w.child[slot] = n.first;
                w.count[slot] = n.count;
            } else {
                let id = wide.len();
                wide.push(empty);
                w.child[slot] = id as u32;
                w.count[slot] = 0;
                work.push((k, id));
            }
        }
        wide[wi] = w;
    }
    wide
}

#[inline]
fn inv_dir(d: [f32; 3]) -> [f32; 3] {
    d.map(|c| 1.0 / c)
}

/// Möller and Trumbore 1997, "Fast, minimum storage ray/triangle
/// intersection"; two-sided. Returns `(t, u, v)` for `0 < t < tmax`.
#[inline(always)]
fn moller_trumbore(ray: &Ray, t: &[[f32; 3]; 3], tmax: f32) -> Option<(f32, f32, f32)> {
    let [v0, e1, e2] = *t;
    let p = cross3(ray.dir, e2);
    let det = dot3(e1, p);
    if det.abs() < 1e-20 {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub3(ray.origin, v0);
    let u = dot3(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross3(s, e1);
    let v = dot3(ray.dir, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let tt = dot3(e2, q) * inv;
    (tt > 0.0 && tt < tmax).then_some((tt, u, v))
}

/// The closest point of a triangle (`v0, e1, e2`) to `p` and its
/// barycentric coordinates (Ericson, "Real-Time Collision Detection",
/// section 5.1.5, by Voronoi regions).
#[inline]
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
/// returns the size of the left part, or `None` when no split beats a leaf
/// or the centroids do not spread.
fn sah_split(
    order: &mut [u32],
    centroids: &[[f32; 3]],
    bounds: &[Aabb],
    cb: &Aabb,
) -> Option<usize> {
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
            let cost = acc.area() * cnt as f32 + right_area[i + 1] * right_count[i + 1] as f32;
            match best {
                Some(b) if b.0 <= cost => {}
                _ => best = Some((cost, axis, lo + (i + 1) as f32 / scale)),
            }
        }
    }
    let (cost, axis, pos) = best?;
    // A leaf costs n intersections; a split costs a traversal step (taken
    // as one intersection) plus the area-weighted children.
    let mut whole = Aabb::empty();
    for &t in order.iter() {
        whole.grow_box(&bounds[t as usize]);
    }
    let leaf_cost = n as f32;
    let split_cost = TRAVERSAL_COST + cost / whole.area().max(f32::MIN_POSITIVE);
    if n <= MAX_LEAF && split_cost >= leaf_cost {
        return None;
    }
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
    (i > 0 && i < n).then_some(i)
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
