//! The group kernel: the points of one [`PointGroup`] (all in one grid
//! cell) against that cell's candidates, one point a vector lane, giving
//! each point its nearest facing triangle and its seam targets. Compiled
//! three times over [`Lanes`] (plain arrays, AVX2, AVX-512; [`Kernel`]
//! picks one at run time), with the same single-precision operations in
//! the same order, so all three agree bit for bit. No allocation: it
//! writes into the caller's [`Scratch`] and answers; runs on the querier's
//! thread.

use glam::Vec3;

use super::seam::{Scratch, MAX_ROWS, SEAM_SLACK};
use super::tri::Tri;
use super::{Location, Locator, Miss, PointGroup, Targets, MAX_SEAMS};
use crate::bake::lanes::{self, Lanes, MAX_LANES};

/// Which compilation of the group kernel ([`locate_group_body`]) runs: all
/// three give the same answers, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) enum Kernel {
    /// Plain arrays, eight lanes, for every CPU.
    Plain,
    /// AVX2 registers, eight lanes.
    Avx2,
    /// AVX-512 registers, sixteen lanes ([`lanes::Avx16`]), compiled with
    /// AVX-512F and VL enabled (32 vector registers, mask registers for
    /// the comparisons). A group of sixteen reads about as many
    /// candidates as a group of eight, so it makes far fewer candidate
    /// tests a point; the counts and timings (`examples/locate_throughput`)
    /// are in `docs/bench/bake.md`.
    Avx512,
}

impl Kernel {
    pub(super) fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if !crate::cpu::avx2() {
                Kernel::Plain
            } else if crate::cpu::avx512_vl() {
                Kernel::Avx512
            } else {
                Kernel::Avx2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Kernel::Plain
        }
    }
}

/// The cell a group is in: its candidates (triangle ids and lower bounds
/// of their distances to the centre, nearest first) and its centre.
pub(super) struct Cell<'a> {
    pub(super) ids: &'a [u32],
    pub(super) near: &'a [u8],
    pub(super) centre: Vec3,
}

/// An x86-64 entry to [`locate_group_body`] over the lanes given,
/// compiled with the target features given.
macro_rules! avx_kernel {
    ($(#[$doc:meta])* $name:ident, $lanes:ty, $features:literal) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        pub(super) unsafe fn $name(
            loc: &Locator,
            cell: &Cell,
            g: &PointGroup,
            s: &mut Scratch,
            out: &mut [Targets; MAX_LANES],
            answers: &mut [Result<(), Miss>; MAX_LANES],
        ) {
            locate_group_body::<$lanes>(loc, cell, g, s, out, answers)
        }
    };
}

avx_kernel!(
    /// [`locate_group_body`] over eight AVX2 lanes.
    locate_group_avx2,
    lanes::Avx8,
    "avx2"
);
avx_kernel!(
    /// [`locate_group_body`] over sixteen AVX-512 lanes (see
    /// [`Kernel::Avx512`]).
    locate_group_avx512,
    lanes::Avx16,
    "avx2,avx512f,avx512vl"
);

/// See [`Querier::locate_group`]. Each candidate is tested against all the
/// group's points at once, one point a lane: the plane distance `h`, the
/// tile coordinates `(u, v)`, the facing test, a lower bound of the
/// distance (exact inside the triangle: `h^2`; outside, `h^2` plus the
/// square of the distance to the farthest separating edge line), whether
/// the projection lies in the tile square grown by the seam margin. Only
/// when some lane's projection lies outside the triangle and its bound can
/// still matter is the exact distance computed (for all lanes at once,
/// see [`exact_d2`]). A candidate that some lane may take as a seam
/// target is stored whole, all lanes at once (a [`SeamRow`]); once the
/// list is read, the rows within the seam slack of each lane's nearest,
/// other than the nearest itself, are that lane's seam targets. (Keeping
/// them lane by lane as they came, in a loop over the lanes, took a
/// quarter more of the kernel's instructions, by cachegrind: docs/bake.md, "Figures behind the constants".)
///
/// A group holds up to [`PointGroup::CAPACITY`] points; a kernel of fewer
/// lanes takes them `V::N` at a time (the same answers: a point's does not
/// depend on the others of its group, see below).
#[inline(always)]
pub(super) fn locate_group_body<V: Lanes>(
    loc: &Locator,
    cell: &Cell,
    g: &PointGroup,
    s: &mut Scratch,
    out: &mut [Targets; MAX_LANES],
    answers: &mut [Result<(), Miss>; MAX_LANES],
) {
    for at in (0..g.len.min(MAX_LANES)).step_by(V::N) {
        locate_lanes::<V>(loc, cell, g, at, s, out, answers);
    }
}

/// [`locate_group_body`] for the points `at .. at + V::N` of `g`.
#[inline(always)]
fn locate_lanes<V: Lanes>(
    loc: &Locator,
    cell: &Cell,
    g: &PointGroup,
    at: usize,
    s: &mut Scratch,
    out: &mut [Targets; MAX_LANES],
    answers: &mut [Result<(), Miss>; MAX_LANES],
) {
    let max_d2 = loc.max_dist2;
    let slack = max_d2 * SEAM_SLACK * SEAM_SLACK;
    let (px, py, pz) = (
        V::load(&g.p[0], at),
        V::load(&g.p[1], at),
        V::load(&g.p[2], at),
    );
    let (mx, my, mz) = (
        V::load(&g.m[0], at),
        V::load(&g.m[1], at),
        V::load(&g.m[2], at),
    );
    let c = cell.centre;
    let (dx, dy, dz) = (
        px.sub(V::splat(c.x)),
        py.sub(V::splat(c.y)),
        pz.sub(V::splat(c.z)),
    );
    let offset = dx.mul(dx).add(dy.mul(dy)).add(dz.mul(dz)).sqrt();
    // The lanes this call takes, and those among them without a normal.
    let n = g.len.saturating_sub(at).min(V::N);
    let (used_bits, check) = ((1u32 << n) - 1, g.check >> at);
    let used = V::mask(used_bits);
    let unchecked = V::mask(!check & used_bits);
    let (zero, one) = (V::splat(0.0), V::splat(1.0));
    let (max_d2v, slack_v) = (V::splat(max_d2), V::splat(slack));
    // The nearest so far, per lane: squared distance (the reach until one
    // is found), triangle (its bits), tile coordinates and height.
    let mut best = max_d2v;
    let mut found = V::mask(0);
    let (mut best_id, mut best_u, mut best_v, mut best_h) = (zero, zero, zero, zero);
    let mut near_any = V::mask(0);
    s.n_rows = 0;
    for (&id, &lower) in cell.ids.iter().zip(cell.near) {
        // Everything from here on is at least `lower - offset` from the
        // point: stop when no lane can take anything nearer than its best
        // (plus the seam slack).
        let lo = V::splat(f32::from(lower) * loc.near_unit).sub(offset);
        let go = V::and(used, V::or(lo.le(zero), lo.mul(lo).le(best.add(slack_v))));
        if V::bits(go) == 0 {
            break;
        }
        let Some(t) = loc.tris.get(id as usize) else {
            continue;
        };
        let (dx, dy, dz) = (
            px.sub(V::splat(t.v0.x)),
            py.sub(V::splat(t.v0.y)),
            pz.sub(V::splat(t.v0.z)),
        );
        let h = dot3(t.n, dx, dy, dz);
        let f = dot3(t.n, mx, my, mz);
        let u = dot3(t.a1, dx, dy, dz);
        let v = dot3(t.a2, dx, dy, dz);
        let w = one.sub(u).sub(v);
        // `-w alt` as `w (-alt)`: the same bits.
        let o = w
            .mul(V::splat(t.neg_alt[0]))
            .max(u.mul(V::splat(t.neg_alt[1])))
            .max(v.mul(V::splat(t.neg_alt[2])));
        let oc = o.max(zero);
        let bound = h.mul(h).add(oc.mul(oc));
        let [lo_m, hi_m, hi_sum] = t.square;
        let (lo_m, hi_m) = (V::splat(lo_m), V::splat(hi_m));
        let in_square = V::and(
            V::and(
                V::and(u.ge(lo_m), v.ge(lo_m)),
                V::and(u.le(hi_m), v.le(hi_m)),
            ),
            u.add(v).le(V::splat(hi_sum)),
        );
        // Within the reach by the lower bound (exact inside). A NaN normal
        // faces nothing (the comparison is false).
        let in_reach = V::and(used, bound.le(max_d2v));
        let live = V::and(in_reach, V::or(unchecked, f.gt(zero)));
        // Counted only while the lane would still read the list alone (a
        // lower bound of the distance is no upper bound of `lo`), so that
        // a point's answer does not depend on its group.
        near_any = V::or(near_any, V::and(in_reach, go));
        if V::bits(live) == 0 {
            continue;
        }
        let inside = o.le(zero);
        let seam = V::and(V::and(live, in_square), bound.le(best.add(slack_v)));
        // Outside its triangle the bound is a lower bound: the exact
        // distance is wanted where it can beat the best, or decide a seam.
        let need = V::and_not(V::and(live, V::or(bound.le(best), seam)), inside);
        let d2 = if V::bits(need) != 0 {
            V::select(need, exact_d2(t, [dx, dy, dz], h, u, v, w), bound)
        } else {
            bound
        };
        // Candidates: inside lanes (the bound is exact), and the outside
        // lanes whose exact distance was taken; the others are farther
        // than the best. Ties go to the first in the list.
        let cand = V::and(live, V::or(inside, need));
        let nearer = V::or(V::and(found, d2.lt(best)), V::and_not(d2.le(best), found));
        let better = V::and(cand, nearer);
        // Unconditionally: whether any lane improves is as good as random.
        best = V::select(better, d2, best);
        best_id = V::select(better, V::splat(f32::from_bits(id)), best_id);
        best_u = V::select(better, u, best_u);
        best_v = V::select(better, v, best_v);
        best_h = V::select(better, h, best_h);
        found = V::or(found, better);
        // Every candidate is written as a row, kept (counted) only where
        // it is a seam target: which candidates are is as good as random
        // (38% of those read on the 20M-point statue), and the stores cost
        // less than a branch's misses.
        let seam = V::bits(seam);
        let k = s.n_rows.min(MAX_ROWS);
        if let Some(row) = s.rows.get_mut(k) {
            row.id = id;
            row.lanes = seam;
            d2.store(&mut row.d2);
            u.store(&mut row.u);
            v.store(&mut row.v);
            h.store(&mut row.h);
        }
        s.n_rows = k + usize::from((seam != 0) & (k < MAX_ROWS));
    }
    let mut lane = [[0.0f32; MAX_LANES]; 5];
    best.store(&mut lane[0]);
    best_id.store(&mut lane[1]);
    best_u.store(&mut lane[2]);
    best_v.store(&mut lane[3]);
    best_h.store(&mut lane[4]);
    let (found, near_any) = (V::bits(found), V::bits(near_any));
    // The seam targets: lanes whose nearest was found, on another triangle
    // within the seam slack of it; the first `MAX_SEAMS` in list order. A
    // seam target lies on the same surface as the point's own triangle:
    // about as near. A layer stacked within the reach (a fold facing the
    // same way) is farther by its separation.
    let reach = best.add(slack_v);
    let mut seam_count = [0usize; MAX_LANES];
    // `n_rows` counts the rows written, within the scratch's capacity.
    for row in &s.rows[..s.n_rows] {
        // Not the lane's own triangle: the ids compared as the bits of
        // floats (an id is far below the NaNs' bits, and `+0` is id 0).
        let id = V::splat(f32::from_bits(row.id));
        let own = V::and(id.le(best_id), id.ge(best_id));
        let near = V::and_not(V::load(&row.d2, 0).le(reach), own);
        let mut take = row.lanes & found & V::bits(near);
        while take != 0 {
            let i = take.trailing_zeros() as usize;
            take &= take - 1;
            let (Some(t), Some(n)) = (out.get_mut(at + i), seam_count.get_mut(i)) else {
                continue;
            };
            if *n < MAX_SEAMS {
                t.seams[*n] = Location {
                    tri: row.id,
                    dist2: row.d2[i],
                    u: row.u[i],
                    v: row.v[i],
                    height: row.h[i],
                };
                *n += 1;
            }
        }
    }
    for i in 0..n {
        let Some(answer) = answers.get_mut(at + i) else {
            continue;
        };
        if (found >> i) & 1 == 0 {
            *answer = Err(if (near_any >> i) & 1 != 0 && check & (1 << i) != 0 {
                Miss::Facing
            } else {
                Miss::Far
            });
            continue;
        }
        let own = Location {
            tri: lane[1][i].to_bits(),
            dist2: lane[0][i],
            u: lane[2][i],
            v: lane[3][i],
            height: lane[4][i],
        };
        if let Some(t) = out.get_mut(at + i) {
            t.own = own;
            t.seam_count = seam_count[i];
        }
        *answer = Ok(());
    }
}

/// The exact squared distance from the points `v0 + d` to triangle `t`,
/// from what the first stage found (height `h`, barycentric `u`, `v`,
/// `w = 1 - u - v`): `h^2` plus the squared distance, within the plane,
/// from the projection to the nearest edge whose line separates it from
/// the triangle (one opposite a negative coordinate: `w` for the edge
/// `v1 v2`, `u` for `v0 v2`, `v` for `v0 v1`; Ericson's closest point
/// restricted to those); `h^2` alone when none does (inside, or a NaN).
#[inline(always)]
fn exact_d2<V: Lanes>(t: &Tri, d: [V; 3], h: V, u: V, v: V, w: V) -> V {
    // The projection, relative to `v0`.
    let q = [
        d[0].sub(V::splat(t.n.x).mul(h)),
        d[1].sub(V::splat(t.n.y).mul(h)),
        d[2].sub(V::splat(t.n.z).mul(h)),
    ];
    let q1 = [
        q[0].sub(V::splat(t.e1.x)),
        q[1].sub(V::splat(t.e1.y)),
        q[2].sub(V::splat(t.e1.z)),
    ];
    let (zero, inf) = (V::splat(0.0), V::splat(f32::INFINITY));
    let d_w = V::select(w.lt(zero), seg_d2(q1, t.e12, t.inv[0]), inf);
    let d_u = V::select(u.lt(zero), seg_d2(q, t.e2, t.inv[1]), inf);
    let d_v = V::select(v.lt(zero), seg_d2(q, t.e1, t.inv[2]), inf);
    let e = d_w.min(d_u).min(d_v);
    // Not outside after all (a NaN, or rounding at an edge): the plane
    // distance alone.
    let e = V::select(e.le(V::splat(f32::MAX)), e, zero);
    h.mul(h).add(e)
}

/// Squared distance from `x` to the segment from the origin to `b` (`inv`
/// is `1 / |b|^2`, or 0 for a point-like edge). A function, not a
/// closure: closures are not inlined into the AVX2 kernel reliably.
#[inline(always)]
fn seg_d2<V: Lanes>(x: [V; 3], b: Vec3, inv: f32) -> V {
    let along = dot3(b, x[0], x[1], x[2]);
    let t = along
        .mul(V::splat(inv))
        .max(V::splat(0.0))
        .min(V::splat(1.0));
    let r = [
        x[0].sub(V::splat(b.x).mul(t)),
        x[1].sub(V::splat(b.y).mul(t)),
        x[2].sub(V::splat(b.z).mul(t)),
    ];
    r[0].mul(r[0]).add(r[1].mul(r[1])).add(r[2].mul(r[2]))
}

/// `a . (x, y, z)` per lane, in the order `(ax x + ay y) + az z`.
#[inline(always)]
fn dot3<V: Lanes>(a: Vec3, x: V, y: V, z: V) -> V {
    V::splat(a.x)
        .mul(x)
        .add(V::splat(a.y).mul(y))
        .add(V::splat(a.z).mul(z))
}
