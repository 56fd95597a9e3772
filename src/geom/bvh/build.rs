//! Building the triangle tree: triangle positions and indices -> a
//! binary SAH tree (Wald 2007) -> the eight-wide tree and its leaf blocks
//! that [`Bvh`] queries.
//!
//! Input: `n` triangles over `f32` positions. Output: a [`Bvh`]. Memory:
//! the binary tree (33 bytes a node, at most `2 n` nodes), the centroids
//! and bounds (36 bytes a triangle) while building, then the tree itself
//! (see the module documentation of [`super`]). One thread, the caller's.

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use super::{Bvh, Tri4, Wide, EMPTY, LEAF, MAX_DEPTH, MAX_LEAF};
use crate::error::{Error, Result};
use crate::geom::triangle::sub3;

/// Bins per axis: 32 built slower and traced no faster on the torus
/// benchmark (docs/bench/tree.md, "Figures behind the constants").
const BINS: usize = 16;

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
            avx2: crate::cpu::avx2_fma(),
        })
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
