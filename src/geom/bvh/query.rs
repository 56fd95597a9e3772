//! The tree's single queries: the nearest point of the mesh to a point
//! ([`Bvh::nearest`]), a ray's first hit ([`Bvh::intersect`]), any hit
//! ([`Bvh::occluded`]) and every hit ([`Bvh::all_hits`]).
//!
//! Input: a point or a ray relative to the tree's origin. Output: a hit
//! or none. Memory: one traversal stack on the calling thread's stack
//! (`8 N + 8` bytes, `N` = `SHALLOW` or `DEEP` entries); nothing is
//! allocated except by [`Bvh::all_hits`], into the caller's vector. Any
//! number of threads at once (`&self`).

// Three-component vector arithmetic reads clearest indexed by axis.
#![allow(clippy::needless_range_loop)]

use super::{simd, stack_fits, Bvh, Hit, Ray, RayHit, DEEP, EMPTY, LEAF, PAD, SHALLOW};
use crate::geom::triangle::{closest_on_triangle, dot3, sub3};

impl Bvh {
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
    pub(super) fn traverse(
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
    pub(super) fn traverse_with<const AVX: bool, const N: usize>(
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
