//! The triangle tree's lane-parallel kernels. Four `f32` lanes ([`F4`])
//! for the triangle tests and the portable node test: SSE registers on
//! x86_64 (SSE2 is part of that architecture's baseline, so no CPU check
//! is needed and no `-C target-cpu` either), plain arrays elsewhere. Eight
//! AVX2 lanes for the node visit ([`visit8_avx2`], and
//! [`visit8_all_avx2`] for batches) and the whole ray traversal compiled
//! with AVX2 ([`traverse_avx2`], [`many_avx2`] for batches), used only where
//! [`crate::cpu::avx2_fma`] found AVX2 and FMA at run time (the tree asks once,
//! when built). All forms give bit-identical results: every operation is
//! one IEEE-754 single-precision operation per lane, in the same order in
//! each form (no fused multiply-add, although FMA is enabled: Rust never
//! contracts without being asked), and `min`/`max` follow the SSE rule
//! (the second operand when either is NaN), which the fallback spells
//! out and AVX shares. Also cache prefetch hints, and the traversal
//! stack ([`Stack`]).
//!
//! Input and output: values only, no memory beyond the registers and the
//! caller's stack (`8 N + 8` bytes for a [`Stack`] of `N` entries); any
//! thread.
//!
//! # Safety
//!
//! The only unsafe code of the tree lives here. Loads and stores go
//! through `&[f32; 4]`, `&[f32; 8]` and the like, so the bytes they touch
//! are valid, and the unaligned forms (`loadu`/`storeu`) need no
//! alignment. A prefetch is a hint that never faults, and its addresses
//! lie inside a live `&T` anyway.
//! The four-lane intrinsics need only SSE and SSE2, which every x86_64
//! CPU has (`target_feature = "sse2"` is on for every x86_64 target); the
//! `cfg` below selects this path only there. Rust 1.87 made those
//! arithmetic intrinsics safe to call; the crate's minimum (1.80) still
//! needs the `unsafe` blocks, hence `allow(unused_unsafe)`. The AVX2
//! functions are `unsafe fn`s with `#[target_feature(enable =
//! "avx2,fma")]`: their callers must have checked the CPU, which the tree
//! does through the flag it sets from [`crate::cpu::avx2_fma`]. [`Stack`] keeps
//! its entries uninitialised and reads only those below its length, all
//! of which were written.

#![allow(unused_unsafe)]

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod imp {
    use std::arch::x86_64::*;

    /// Asks for every cache line of `*r` to be fetched into all levels.
    #[inline(always)]
    pub fn prefetch<T>(r: &T) {
        let p = (r as *const T).cast::<i8>();
        let n = std::mem::size_of::<T>();
        let mut off = 0;
        while off < n {
            // SAFETY: `p + off` lies inside `*r`; prefetching cannot fault.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
        // The last line, when `*r` does not start on a line boundary.
        // SAFETY: as above, `n - 1 < size_of::<T>()`.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(n.saturating_sub(1))) };
    }

    /// Asks for the four cache lines from `p` on (a whole node; a block
    /// needs three, and the fourth is its neighbour's); `p` need not
    /// point into anything (a prefetch never faults).
    #[inline(always)]
    pub fn prefetch_lines(p: *const u8) {
        for k in 0..4 {
            // SAFETY: prefetching cannot fault, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64 * k).cast()) };
        }
    }

    #[derive(Clone, Copy)]
    pub struct F4(__m128);

    impl F4 {
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> F4 {
            // SAFETY: `a` is 16 readable bytes; loadu has no alignment need.
            F4(unsafe { _mm_loadu_ps(a.as_ptr()) })
        }
        /// Lanes `4 h .. 4 h + 4` of `a` (`h` taken modulo 2).
        #[inline(always)]
        pub fn load_half(a: &[f32; 8], h: usize) -> F4 {
            // SAFETY: `4 (h & 1) + 4 <= 8`, so the 16 bytes lie in `a`.
            F4(unsafe { _mm_loadu_ps(a.as_ptr().add(4 * (h & 1))) })
        }
        /// Writes lanes `4 h .. 4 h + 4` of `out` (`h` taken modulo 2).
        #[inline(always)]
        pub fn store_half(self, out: &mut [f32; 8], h: usize) {
            // SAFETY: as in `load_half`, the 16 bytes lie in `out`.
            unsafe { _mm_storeu_ps(out.as_mut_ptr().add(4 * (h & 1)), self.0) }
        }
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_set1_ps(x) })
        }
        #[inline(always)]
        pub fn store(self, out: &mut [f32; 4]) {
            // SAFETY: `out` is 16 writable bytes; storeu has no alignment need.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_sub_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_div_ps(self.0, b.0) })
        }
        /// `if self < b { self } else { b }` per lane.
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_min_ps(self.0, b.0) })
        }
        /// `if self > b { self } else { b }` per lane.
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_max_ps(self.0, b.0) })
        }
        /// Clears the sign bits.
        #[inline(always)]
        pub fn abs(self) -> F4 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            F4(unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), self.0) })
        }
        /// Bit `l` set where `self <= b` (false for NaN).
        #[inline(always)]
        pub fn le(self, b: F4) -> u32 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            unsafe { _mm_movemask_ps(_mm_cmple_ps(self.0, b.0)) as u32 }
        }
        /// Bit `l` set where `self < b` (false for NaN).
        #[inline(always)]
        pub fn lt(self, b: F4) -> u32 {
            // SAFETY: SSE and SSE2 are baseline on x86_64 (this module's `cfg`); register operands only.
            unsafe { _mm_movemask_ps(_mm_cmplt_ps(self.0, b.0)) as u32 }
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
mod imp {
    /// A hint only; without SSE there is nothing to ask.
    #[inline(always)]
    pub fn prefetch<T>(_r: &T) {}

    /// A hint only.
    #[inline(always)]
    pub fn prefetch_lines(_p: *const u8) {}

    #[derive(Clone, Copy)]
    pub struct F4([f32; 4]);

    impl F4 {
        #[inline(always)]
        fn zip(self, b: F4, f: impl Fn(f32, f32) -> f32) -> F4 {
            F4([0, 1, 2, 3].map(|l| f(self.0[l], b.0[l])))
        }
        #[inline(always)]
        fn bits(self, b: F4, f: impl Fn(f32, f32) -> bool) -> u32 {
            (0..4).fold(0, |m, l| m | (u32::from(f(self.0[l], b.0[l])) << l))
        }
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> F4 {
            F4(*a)
        }
        #[inline(always)]
        pub fn load_half(a: &[f32; 8], h: usize) -> F4 {
            let o = 4 * (h & 1);
            F4([a[o], a[o + 1], a[o + 2], a[o + 3]])
        }
        #[inline(always)]
        pub fn store_half(self, out: &mut [f32; 8], h: usize) {
            let o = 4 * (h & 1);
            out[o..o + 4].copy_from_slice(&self.0);
        }
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4([x; 4])
        }
        #[inline(always)]
        pub fn store(self, out: &mut [f32; 4]) {
            *out = self.0;
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            self.zip(b, |x, y| x + y)
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            self.zip(b, |x, y| x - y)
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            self.zip(b, |x, y| x * y)
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            self.zip(b, |x, y| x / y)
        }
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            self.zip(b, |x, y| if x < y { x } else { y })
        }
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            self.zip(b, |x, y| if x > y { x } else { y })
        }
        #[inline(always)]
        pub fn abs(self) -> F4 {
            F4(self.0.map(f32::abs))
        }
        #[inline(always)]
        pub fn le(self, b: F4) -> u32 {
            self.bits(b, |x, y| x <= y)
        }
        #[inline(always)]
        pub fn lt(self, b: F4) -> u32 {
            self.bits(b, |x, y| x < y)
        }
    }
}

pub use imp::{prefetch, prefetch_lines, F4};

use std::mem::MaybeUninit;

use super::{Bvh, Ray, RayHit, Tri4, Wide};

/// What the slab test needs of a ray: its origin, the inverse of its
/// direction, and per axis the index (0 min, 1 max) of the plane it
/// enters a slab through.
pub struct Slab {
    pub org: [f32; 3],
    pub rcp: [f32; 3],
    pub near: [usize; 3],
}

impl Slab {
    /// The ray's slab form and its octant (`s0 | s1 << 1 | s2 << 2`, `sa`
    /// set where direction component `a` is negative).
    ///
    /// A zero direction component gives an infinite inverse: the slab
    /// distances are then infinite (culling only when the origin lies
    /// outside that slab, as it should) or NaN where the origin lies on a
    /// slab plane, which the node test never lets cull. Per axis, `near`
    /// says which of `bounds[0]` (min) and `bounds[1]` (max) the ray
    /// enters a slab through: the planes are picked once per ray instead
    /// of ordering each pair of slab distances per node, and the same
    /// signs pick the node's visiting order.
    #[inline(always)]
    pub fn of(ray: &Ray) -> (Slab, usize) {
        let rcp = ray.dir.map(|c| 1.0 / c);
        let near = rcp.map(|c| usize::from(c.is_sign_negative()));
        let octant = near[0] | near[1] << 1 | near[2] << 2;
        (
            Slab {
                org: ray.origin,
                rcp,
                near,
            },
            octant,
        )
    }
}

/// The slab test of a node's eight children (Kay and Kajiya 1986) as two
/// four-lane halves: bit `l` is set when the ray's segment `[0, tmax]`
/// meets child `l`'s box, and `tn[l]` is where it enters. `max` and `min`
/// return their second operand for a NaN (a ray lying in a slab plane,
/// `0 * inf`), so NaN never culls; empty slots have inverted bounds and
/// never pass.
#[inline(always)]
pub fn slab8_sse(w: &Wide, r: &Slab, tmax: f32, tn_out: &mut [f32; 8]) -> u32 {
    let mut mask = 0;
    for h in 0..2 {
        let mut tn = F4::splat(0.0);
        let mut tf = F4::splat(tmax);
        for a in 0..3 {
            let o = F4::splat(r.org[a]);
            let i = F4::splat(r.rcp[a]);
            let lo = F4::load_half(&w.bounds[r.near[a] & 1][a], h);
            let hi = F4::load_half(&w.bounds[(r.near[a] & 1) ^ 1][a], h);
            tn = lo.sub(o).mul(i).max(tn);
            tf = hi.sub(o).mul(i).min(tf);
        }
        mask |= tn.le(tf) << (4 * h);
        tn.store_half(tn_out, h);
    }
    mask
}

/// Squared distances from `p` to the eight child boxes of `w` (zero
/// inside; infinite for empty slots).
#[inline(always)]
pub fn box_dist2(w: &Wide, p: [f32; 3], out: &mut [f32; 8]) {
    for h in 0..2 {
        let mut d2 = F4::splat(0.0);
        for a in 0..3 {
            let pa = F4::splat(p[a]);
            let below = F4::load_half(&w.bounds[0][a], h).sub(pa);
            let above = pa.sub(F4::load_half(&w.bounds[1][a], h));
            let d = below.max(above).max(F4::splat(0.0));
            d2 = d2.add(d.mul(d));
        }
        d2.store_half(out, h);
    }
}

/// A traversal stack of up to `N` (child reference, entry distance)
/// pairs, kept as two arrays so that eight can be stored at once, and left
/// uninitialised: zeroing the usual 96 entries was measurable in a ray's
/// cost (docs/bench/tree.md).
pub struct Stack<const N: usize> {
    refs: [MaybeUninit<u32>; N],
    ts: [MaybeUninit<f32>; N],
    /// Entries below `len` have all been written (the invariant the reads
    /// rely on); `len <= N`.
    len: usize,
}

impl<const N: usize> Stack<N> {
    #[inline(always)]
    pub fn new() -> Self {
        Stack {
            refs: [MaybeUninit::uninit(); N],
            ts: [MaybeUninit::uninit(); N],
            len: 0,
        }
    }

    /// Writes a pair above the top and keeps it when `keep` (so that a
    /// caller can write every candidate and keep the right ones without a
    /// branch). A full stack drops it; callers size `N` from the tree's
    /// depth so that this never happens.
    #[inline(always)]
    pub fn put(&mut self, r: u32, t: f32, keep: bool) {
        if let (Some(a), Some(b)) = (self.refs.get_mut(self.len), self.ts.get_mut(self.len)) {
            a.write(r);
            b.write(t);
            self.len += usize::from(keep);
        }
    }

    #[inline(always)]
    pub fn pop(&mut self) -> Option<(u32, f32)> {
        self.len = self.len.checked_sub(1)?;
        // SAFETY: the new `len` is below the old one, which is at most
        // `N`, so the index is in bounds, and every entry below the old
        // `len` was written (the invariant).
        unsafe {
            Some((
                self.refs.get_unchecked(self.len).assume_init_read(),
                self.ts.get_unchecked(self.len).assume_init_read(),
            ))
        }
    }

    /// Empties the stack (its storage is kept, as it is, unread).
    #[inline(always)]
    pub fn clear(&mut self) {
        self.len = 0;
    }

    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// The reference `k` entries below the top.
    #[inline(always)]
    pub fn peek(&self, k: usize) -> Option<u32> {
        let i = self.len.checked_sub(k + 1)?;
        // SAFETY: `i < len`, so the entry was written (the invariant).
        self.refs.get(i).map(|r| unsafe { r.assume_init_read() })
    }

    /// Stores all eight lanes above the top and keeps the first `n`.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2 ([`avx2_available`]); `n <= 8`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn put8_avx2(
        &mut self,
        refs: std::arch::x86_64::__m256i,
        ts: std::arch::x86_64::__m256,
        n: usize,
    ) {
        use std::arch::x86_64::*;
        if self.len + 8 <= N {
            // SAFETY: `len + 8 <= N`, so the 32 bytes written lie in each
            // array (`MaybeUninit<u32>` and `<f32>` have the layout of
            // `u32` and `f32`; the stores are unaligned); the entries up
            // to `len + n <= len + 8` are then written, as the invariant
            // asks.
            _mm256_storeu_si256(self.refs.as_mut_ptr().add(self.len).cast(), refs);
            _mm256_storeu_ps(self.ts.as_mut_ptr().add(self.len).cast(), ts);
            self.len += n.min(8);
        } else {
            let mut r = [0u32; 8];
            let mut t = [0.0f32; 8];
            _mm256_storeu_si256(r.as_mut_ptr().cast(), refs);
            _mm256_storeu_ps(t.as_mut_ptr(), ts);
            for k in 0..n.min(8) {
                self.put(r[k], t[k], true);
            }
        }
    }
}

/// Visits a node: returns the nearest child that the ray's segment
/// `[0, tmax]` meets, in the node's visiting order for `octant` (see
/// `Wide::order`), to go on with at once, and pushes the other children
/// met with their entry distances, far to near, so that the nearest of
/// them is popped first. Going on without a round trip through the stack
/// keeps the stack's store and load off the path from one node to the
/// next, which bounds a ray's speed even when the tree is in cache.
#[inline(always)]
pub fn visit8_sse<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) -> Option<u32> {
    let mut tn = [0.0f32; 8];
    let mask = slab8_sse(w, r, tmax, &mut tn);
    if mask == 0 {
        return None;
    }
    let ord = w.order[octant & 7];
    let slot = |k: usize| (ord >> (4 * k)) as usize & 7;
    let first = (0..8).find(|&k| (mask >> slot(k)) & 1 != 0)?;
    for k in (first + 1..8).rev() {
        let s = slot(k);
        stack.put(w.child[s], tn[s], (mask >> s) & 1 != 0);
    }
    Some(w.child[slot(first)])
}

/// Per 8-bit mask, the positions of its set bits in decreasing order,
/// three bits each: the shuffle that packs the kept lanes of a vector to
/// its low end, last first (AVX2 has no compress instruction; AVX-512's
/// `vpcompressd` would do this).
const PACK_DOWN: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut m = 0;
    while m < 256 {
        let (mut k, mut pos, mut v) = (0, 8, 0u32);
        while pos > 0 {
            pos -= 1;
            if (m >> pos) & 1 != 0 {
                v |= (pos as u32) << (3 * k);
                k += 1;
            }
        }
        table[m] = v;
        m += 1;
    }
    table
};

/// [`visit8_sse`] in eight AVX lanes and without a loop: the slab test
/// (the same IEEE operations in the same order as [`slab8_sse`], so the
/// same bits), one permutation into the octant's order to find the first
/// child met, and for the others one that packs them down far to near
/// ([`PACK_DOWN`]) and one store of eight references and eight distances.
///
/// # Safety
///
/// The CPU must support AVX2 and FMA ([`avx2_available`]). The loads go
/// through `&[f32; 8]` / `&[u32; 8]`, 32 valid bytes each, with the
/// unaligned forms.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub unsafe fn visit8_avx2<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) -> Option<u32> {
    use std::arch::x86_64::*;
    let mut tn = _mm256_setzero_ps();
    let mut tf = _mm256_set1_ps(tmax);
    for a in 0..3 {
        let o = _mm256_set1_ps(r.org[a]);
        let i = _mm256_set1_ps(r.rcp[a]);
        let lo = _mm256_loadu_ps(w.bounds[r.near[a] & 1][a].as_ptr());
        let hi = _mm256_loadu_ps(w.bounds[(r.near[a] & 1) ^ 1][a].as_ptr());
        tn = _mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(lo, o), i), tn);
        tf = _mm256_min_ps(_mm256_mul_ps(_mm256_sub_ps(hi, o), i), tf);
    }
    let hit = _mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf);
    if _mm256_movemask_ps(hit) == 0 {
        return None;
    }
    let seven = _mm256_set1_epi32(7);
    let ord = w.order[octant & 7];
    // Lane k: the slot visited k-th.
    let by_order = _mm256_and_si256(
        _mm256_srlv_epi32(
            _mm256_set1_epi32(ord as i32),
            _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28),
        ),
        seven,
    );
    // Bit k: the slot visited k-th is met (not zero: some slot is).
    let m = _mm256_movemask_ps(_mm256_permutevar8x32_ps(hit, by_order)) as u32 & 255;
    let first = (ord >> (4 * m.trailing_zeros())) as usize & 7;
    let rest = m & m.wrapping_sub(1);
    if rest != 0 {
        let pack = _mm256_and_si256(
            _mm256_srlv_epi32(
                _mm256_set1_epi32(PACK_DOWN[rest as usize & 255] as i32),
                _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21),
            ),
            seven,
        );
        let idx = _mm256_permutevar8x32_epi32(by_order, pack);
        let child = _mm256_loadu_si256(w.child.as_ptr().cast());
        stack.put8_avx2(
            _mm256_permutevar8x32_epi32(child, idx),
            _mm256_permutevar8x32_ps(tn, idx),
            rest.count_ones() as usize,
        );
    }
    Some(w.child[first])
}

/// Visits a node and pushes every child that the ray's segment
/// `[0, tmax]` meets, far to near in the node's visiting order for
/// `octant`, so that the nearest is on top; no branch on how many (the
/// form for rays traced several at once, `Bvh::many_with`, where a
/// mispredicted branch costs more than the stack's round trip).
#[inline(always)]
pub fn visit8_all_sse<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) {
    let mut tn = [0.0f32; 8];
    let mask = slab8_sse(w, r, tmax, &mut tn);
    let ord = w.order[octant & 7];
    for k in (0..8).rev() {
        let s = (ord >> (4 * k)) as usize & 7;
        stack.put(w.child[s], tn[s], (mask >> s) & 1 != 0);
    }
}

/// [`visit8_all_sse`] in eight AVX lanes: the slab test of
/// [`visit8_avx2`], then every child met packed down far to near
/// ([`PACK_DOWN`]) and stored at once.
///
/// # Safety
///
/// As [`visit8_avx2`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn visit8_all_avx2<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) {
    use std::arch::x86_64::*;
    let mut tn = _mm256_setzero_ps();
    let mut tf = _mm256_set1_ps(tmax);
    for a in 0..3 {
        let o = _mm256_set1_ps(r.org[a]);
        let i = _mm256_set1_ps(r.rcp[a]);
        let lo = _mm256_loadu_ps(w.bounds[r.near[a] & 1][a].as_ptr());
        let hi = _mm256_loadu_ps(w.bounds[(r.near[a] & 1) ^ 1][a].as_ptr());
        tn = _mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(lo, o), i), tn);
        tf = _mm256_min_ps(_mm256_mul_ps(_mm256_sub_ps(hi, o), i), tf);
    }
    let hit = _mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf);
    let seven = _mm256_set1_epi32(7);
    let ord = w.order[octant & 7];
    let by_order = _mm256_and_si256(
        _mm256_srlv_epi32(
            _mm256_set1_epi32(ord as i32),
            _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28),
        ),
        seven,
    );
    let m = _mm256_movemask_ps(_mm256_permutevar8x32_ps(hit, by_order)) as u32 & 255;
    let pack = _mm256_and_si256(
        _mm256_srlv_epi32(
            _mm256_set1_epi32(PACK_DOWN[m as usize & 255] as i32),
            _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21),
        ),
        seven,
    );
    let idx = _mm256_permutevar8x32_epi32(by_order, pack);
    let child = _mm256_loadu_si256(w.child.as_ptr().cast());
    stack.put8_avx2(
        _mm256_permutevar8x32_epi32(child, idx),
        _mm256_permutevar8x32_ps(tn, idx),
        m.count_ones() as usize,
    );
}

/// See the `x86_64` form; never called elsewhere.
///
/// # Safety
///
/// None needed: it is [`visit8_all_sse`].
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
pub unsafe fn visit8_all_avx2<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) {
    visit8_all_sse(w, r, tmax, octant, stack)
}

/// Elsewhere the flag that selects it is never set; this keeps the
/// caller's code the same on every target.
///
/// # Safety
///
/// None needed: it is [`visit8_sse`].
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
pub unsafe fn visit8_avx2<const N: usize>(
    w: &Wide,
    r: &Slab,
    tmax: f32,
    octant: usize,
    stack: &mut Stack<N>,
) -> Option<u32> {
    visit8_sse(w, r, tmax, octant, stack)
}

/// The whole ray traversal compiled with AVX2 and FMA enabled, so that
/// [`visit8_avx2`] and every four-lane operation inline into it (the
/// latter as VEX-encoded SSE).
///
/// # Safety
///
/// The CPU must support AVX2 and FMA ([`avx2_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn traverse_avx2<const N: usize>(
    bvh: &Bvh,
    ray: &Ray,
    tmax: &mut f32,
    shrink: bool,
    on_hit: impl FnMut(RayHit) -> bool,
) {
    bvh.traverse_with::<true, N>(ray, tmax, shrink, on_hit)
}

/// [`Bvh::many_with`] compiled with AVX2 and FMA enabled, as
/// [`traverse_avx2`] is.
///
/// # Safety
///
/// The CPU must support AVX2 and FMA ([`avx2_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn many_avx2<const ANY: bool>(
    bvh: &Bvh,
    rays: &[Ray],
    tmax: f32,
    emit: impl FnMut(usize, Option<RayHit>),
) {
    bvh.many_with::<true, ANY>(rays, tmax, emit)
}

/// See the `x86_64` form; never called elsewhere.
///
/// # Safety
///
/// None needed.
#[cfg(not(target_arch = "x86_64"))]
pub unsafe fn many_avx2<const ANY: bool>(
    bvh: &Bvh,
    rays: &[Ray],
    tmax: f32,
    emit: impl FnMut(usize, Option<RayHit>),
) {
    bvh.many_with::<false, ANY>(rays, tmax, emit)
}

/// See the `x86_64` form; never called elsewhere.
///
/// # Safety
///
/// None needed.
#[cfg(not(target_arch = "x86_64"))]
pub unsafe fn traverse_avx2<const N: usize>(
    bvh: &Bvh,
    ray: &Ray,
    tmax: &mut f32,
    shrink: bool,
    on_hit: impl FnMut(RayHit) -> bool,
) {
    bvh.traverse_with::<false, N>(ray, tmax, shrink, on_hit)
}

/// Squared distances from `p` to the bounding boxes of a block's four
/// triangles (`v0`, `v0 + e1`, `v0 + e2`): lower bounds of the squared
/// distances to the triangles, up to rounding (see `Bvh::nearest`).
/// Padding lanes give the distance to `v0` (zero edges).
#[inline(always)]
pub fn tri_box_dist2(b: &Tri4, p: [f32; 3], out: &mut [f32; 4]) {
    let zero = F4::splat(0.0);
    let mut d2 = zero;
    for a in 0..3 {
        let pa = F4::splat(p[a]);
        let v0 = F4::load(&b.v0[a]);
        let v1 = v0.add(F4::load(&b.e1[a]));
        let v2 = v0.add(F4::load(&b.e2[a]));
        let lo = v0.min(v1).min(v2);
        let hi = v0.max(v1).max(v2);
        let d = lo.sub(pa).max(pa.sub(hi)).max(zero);
        d2 = d2.add(d.mul(d));
    }
    d2.store(out);
}
