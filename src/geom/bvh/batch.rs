//! The tree's batch queries: [`Bvh::intersect_many`] and
//! [`Bvh::occluded_many`] trace `IN_FLIGHT` rays in turn, one step each,
//! with the same answers as the single queries bit for bit.
//!
//! Input: a slice of rays. Output: one answer per ray, into the caller's
//! slice. Memory: `IN_FLIGHT` traversal stacks and ray states on the
//! calling thread's stack (about 5 KB); nothing is allocated. Any number
//! of threads at once (`&self`).

use super::{simd, stack_fits, Bvh, Ray, RayHit, Tri4, Wide, LEAF, PAD, SHALLOW};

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
/// stacks (`8 SHALLOW + 8` bytes each) stay in L1. Six is the smallest
/// count as fast as eight on a tree larger than the caches, and close to
/// the best on one that fits (`benches/bvh.rs`; figures in
/// docs/bench/tree.md, "Figures behind the constants").
pub(super) const IN_FLIGHT: usize = 6;

impl Bvh {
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
    pub(super) fn many_with<const AVX: bool, const ANY: bool>(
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
