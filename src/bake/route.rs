//! Spatial routing of points into buckets before they are located, so that
//! the triangles, grid cells and tiles one bucket touches stay in cache.
//!
//! Why: a scan delivered in an incoherent order (a shuffled or merged cloud;
//! the generated statues are one) sends consecutive points to unrelated
//! triangles, and every query then misses the caches on the locator's
//! triangle records and cell lists and on the tiles (measured: about 3 µs a
//! point against 0.3 µs for coherent points). The triangles are in Morton
//! order ([`super::build::tile_order`]), so a run of consecutive triangles
//! is one region of space: bucket `b` is the triangles
//! `b per .. (b + 1) per` ([`Routes::triangles`]), and its tiles are one
//! stretch of the accumulators, which the task that locates the bucket's
//! points splats into. A point goes to the bucket whose range of triangle
//! Morton keys holds its own key; one whose key falls near a range
//! boundary may belong to a triangle of the next bucket, which costs only
//! a splat handed over to that bucket's owner.
//!
//! Two halves, so that the per-point work runs where the points are parsed:
//! [`Routes`] (read-only, shared) gives each point its bucket and groups one
//! span's points by bucket ([`Routes::route`], on the parsing thread);
//! [`Buckets`] (the caller's thread) appends each group to its bucket's
//! buffer and hands a buffer over once it holds `capacity` points, so that
//! its queries revisit the same few hundred triangles.
//!
//! Input: points relative to the mesh origin (f32) with optional normals.
//! Output: full buckets, then the remainders. Memory: `buckets x capacity x
//! 16` bytes at most in the buffers; a span being routed takes `36` bytes a
//! point while it is sorted, `16` once routed.

use glam::Vec3;

use crate::cpu;

use crate::scan::fixed::{FixedPoints, COLUMN_ROWS};
use crate::scan::{NormalSource, PointBatch, Rejects};

/// A point waiting in a bucket: 16 bytes, so that a bucket holds twice the
/// points of a plain `[f32; 3]` normal and a flag in the same memory (more
/// points a triangle each time a bucket's tiles are fetched; measured on
/// the 20M-point statue: 12 to 15% less CPU time a point than 8192-point
/// buckets). The normal is OCT16 ([`crate::format::oct`], within 0.003 deg,
/// far below what a scan measures); the code `[0, 0]`, which the encoder
/// never gives (it writes `-z` as `[65535, 65535]`, and a normal that
/// would round to `[0, 0]` is that same `-z`), means no normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pending {
    pub p: [f32; 3],
    n: [u16; 2],
}

/// [`Pending`]'s code for "no normal".
const NO_NORMAL: [u16; 2] = [0, 0];

impl Pending {
    pub fn new(p: [f32; 3], normal: Option<[f32; 3]>) -> Pending {
        Pending::with_code(p, normal.map(crate::format::oct::encode))
    }

    /// A point whose normal is OCT16-encoded already (`None`: no normal).
    pub fn with_code(p: [f32; 3], code: Option<[u16; 2]>) -> Pending {
        let n = match code {
            // Decodes to -z, as [65535, 65535] does.
            Some(NO_NORMAL) => [u16::MAX; 2],
            Some(code) => code,
            None => NO_NORMAL,
        };
        Pending { p, n }
    }

    pub fn has_normal(&self) -> bool {
        self.n != NO_NORMAL
    }

    /// The normal's OCT16 code, `None` without one.
    pub fn code(&self) -> Option<[u16; 2]> {
        self.has_normal().then_some(self.n)
    }

    pub fn normal(&self) -> Option<[f32; 3]> {
        self.code().map(crate::format::oct::decode)
    }
}

/// Which bucket a point goes to (see the module documentation).
pub struct Routes {
    lo: Vec3,
    scale: f32,
    /// Morton key of the first triangle of each bucket but the first.
    bounds: Vec<u64>,
    /// `prefix[P]`: the first bound whose top [`PREFIX_BITS`] bits are at
    /// least `P`, so that a key's bucket is searched for only among the
    /// bounds that share its prefix (usually none or one).
    prefix: Vec<u32>,
    per_bucket: usize,
    triangles: usize,
    /// [`Routes::route_fixed`] takes its AVX2 copy (the CPU has AVX2, FMA
    /// and BMI2: the copy is compiled for all three).
    avx2: bool,
    /// That copy makes its keys by `pdep` ([`cpu::fast_pdep`]).
    pdep: bool,
}

/// One span's points grouped by bucket: `points[runs[k - 1].1..runs[k].1]`
/// go to bucket `runs[k].0`.
#[derive(Debug, Default)]
pub struct Routed {
    pub points: Vec<Pending>,
    pub runs: Vec<(u32, u32)>,
    /// Points of the span, with or without a normal.
    pub seen: u64,
    /// Points left out for want of a normal (when normals are splatted).
    pub without_normal: u64,
    /// Rows of the span the reader dropped (a NaN or infinite coordinate,
    /// a damaged text row), and where the first of them is in its file.
    pub rejects: Rejects,
    pub first_reject: Option<String>,
}

impl crate::pipeline::Parsed for Routed {
    fn points(&self) -> u64 {
        self.seen
    }
    fn triangles(&self) -> u64 {
        0
    }
}

impl Routes {
    /// Buckets over triangles whose sorted centroid keys are `keys` (as
    /// [`morton_key`] with the same `lo` and `scale`), `per_bucket`
    /// triangles each.
    pub fn new(lo: Vec3, scale: f32, keys: &[u64], per_bucket: usize) -> Routes {
        let per = per_bucket.max(1);
        let bounds: Vec<u64> = keys.iter().step_by(per).skip(1).copied().collect();
        let prefix = (0..=1u64 << PREFIX_BITS)
            .map(|p| bounds.partition_point(|&k| k >> PREFIX_SHIFT < p) as u32)
            .collect();
        Routes {
            lo,
            scale,
            bounds,
            prefix,
            per_bucket: per,
            triangles: keys.len(),
            avx2: cpu::avx2_fma() && cpu::bmi2(),
            pdep: cpu::fast_pdep(),
        }
    }

    pub fn buckets(&self) -> usize {
        self.bounds.len() + 1
    }

    /// The triangles of bucket `b`, `first..end`.
    pub fn triangles(&self, b: u32) -> (u32, u32) {
        let first = (b as usize)
            .saturating_mul(self.per_bucket)
            .min(self.triangles);
        let end = first.saturating_add(self.per_bucket).min(self.triangles);
        (first as u32, end as u32)
    }

    /// The bucket of a point at `p`.
    #[inline]
    pub fn bucket_of(&self, p: [f32; 3]) -> u32 {
        self.bucket_of_key(self.key_of::<false>(p))
    }

    /// The Morton key of a point at `p` ([`morton_key`]); `BMI2`: by
    /// `pdep`, only where the CPU has BMI2 (the same bits).
    #[inline(always)]
    fn key_of<const BMI2: bool>(&self, p: [f32; 3]) -> u64 {
        let [x, y, z] = grid_steps(Vec3::from(p), self.lo, self.scale);
        #[cfg(target_arch = "x86_64")]
        if BMI2 {
            // SAFETY: `BMI2` is set only where the CPU has it.
            return unsafe { morton3_bmi2(x, y, z) };
        }
        morton3(x, y, z)
    }

    /// The bucket of Morton key `key`: the number of bounds at or below
    /// it. Its top [`PREFIX_BITS`] first: where no bound shares them, they
    /// decide the bucket; otherwise the few bounds that share them are
    /// counted without branches (at 20M points, the binary search over
    /// them took a tenth of the routing's samples), or searched where
    /// there are many.
    #[inline(always)]
    fn bucket_of_key(&self, key: u64) -> u32 {
        let at = (key >> PREFIX_SHIFT) as usize;
        let (Some(&from), Some(&to)) = (self.prefix.get(at), self.prefix.get(at + 1)) else {
            return 0;
        };
        if from == to {
            return from;
        }
        // The prefix table holds ascending indices into `bounds` (its
        // construction): the range is in bounds.
        let within = &self.bounds[from as usize..to as usize];
        let below = if within.len() <= SHORT_RUN {
            within.iter().map(|&k| u32::from(k <= key)).sum::<u32>()
        } else {
            within.partition_point(|&k| k <= key) as u32
        };
        from + below
    }

    /// The points of `batch`, relative to `origin`, grouped by bucket (a
    /// counting sort, stable within a bucket). With `need_normal`, points
    /// without one are left out and counted.
    pub fn route(&self, batch: &PointBatch, origin: [f64; 3], need_normal: bool) -> Routed {
        let o = origin;
        let has_n = batch.has_normals()
            && batch.normal_source.len() == batch.len()
            && batch.normals.len() == batch.len();
        let mut points = Vec::with_capacity(batch.len());
        let mut without_normal = 0;
        for (i, q) in batch.positions.iter().enumerate() {
            let has_normal = has_n && batch.normal_source[i] != NormalSource::None;
            if need_normal && !has_normal {
                without_normal += 1;
                continue;
            }
            let p = [
                (q[0] - o[0]) as f32,
                (q[1] - o[1]) as f32,
                (q[2] - o[2]) as f32,
            ];
            points.push(Pending::new(p, has_normal.then(|| batch.normals[i])));
        }
        Routed {
            rejects: batch.rejects,
            first_reject: batch.first_reject.map(|at| at.to_string()),
            ..self.group::<false>(points, batch.len() as u64, without_normal)
        }
    }

    /// [`Routes::route`] of a span of fixed-size binary records, decoded
    /// straight from its bytes by columns ([`FixedPoints::decode_columns`]:
    /// the same rows with the same bits as the parsed batch, without
    /// building it); `None` for a layout the column decoder does not take.
    pub fn route_fixed(
        &self,
        span: &FixedPoints,
        origin: [f64; 3],
        need_normal: bool,
    ) -> Option<Routed> {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2, FMA and
            // BMI2.
            return unsafe {
                if self.pdep {
                    self.route_fixed_avx2::<true>(span, origin, need_normal)
                } else {
                    self.route_fixed_avx2::<false>(span, origin, need_normal)
                }
            };
        }
        self.route_fixed_body::<false>(span, origin, need_normal)
    }

    /// [`Routes::route_fixed`] compiled for AVX2: the decoder's column
    /// loops run four rows an instruction (cachegrind, a 1M-point bake:
    /// decoding and routing 214 M instructions against 157 M). Rust makes
    /// no fused multiply-adds of its own, so the points are the same bits
    /// (test `columns_route_as_the_parsed_batch` runs both copies).
    /// `PDEP`: the keys by `pdep` rather than by shifts.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi2")]
    unsafe fn route_fixed_avx2<const PDEP: bool>(
        &self,
        span: &FixedPoints,
        origin: [f64; 3],
        need_normal: bool,
    ) -> Option<Routed> {
        self.route_fixed_body::<PDEP>(span, origin, need_normal)
    }

    #[inline(always)]
    fn route_fixed_body<const BMI2: bool>(
        &self,
        span: &FixedPoints,
        origin: [f64; 3],
        need_normal: bool,
    ) -> Option<Routed> {
        let o = origin;
        let mut points = Vec::with_capacity(span.records());
        let (mut seen, mut without_normal) = (0u64, 0u64);
        let (mut rejects, mut first) = (Rejects::default(), None);
        let decoded = span.decode_columns::<std::convert::Infallible>(
            &mut rejects,
            &mut first,
            #[inline(always)]
            |c| {
                let n = c.len.min(COLUMN_ROWS);
                seen += n as u64;
                let codes =
                    crate::format::oct::encode_lanes(&c.normal[0], &c.normal[1], &c.normal[2]);
                for (k, &code) in codes.iter().enumerate().take(n) {
                    // A zero normal is the decoder's "none" (a unit
                    // normal never is).
                    let has_normal = (0..3).any(|a| c.normal[a][k] != 0.0);
                    if need_normal && !has_normal {
                        without_normal += 1;
                        continue;
                    }
                    let p = [
                        (c.position[0][k] - o[0]) as f32,
                        (c.position[1][k] - o[1]) as f32,
                        (c.position[2][k] - o[2]) as f32,
                    ];
                    points.push(Pending::with_code(p, has_normal.then_some(code)));
                }
                Ok(())
            },
        );
        match decoded {
            Ok(true) => Some(Routed {
                rejects,
                first_reject: first.map(|at| at.to_string()),
                ..self.group::<BMI2>(points, seen, without_normal)
            }),
            Ok(false) => None,
            Err(never) => match never {},
        }
    }

    /// `points` grouped by bucket: a counting sort, stable within a bucket.
    /// `BMI2`: the keys by `pdep` (only where the CPU has BMI2).
    #[inline(always)]
    fn group<const BMI2: bool>(
        &self,
        points: Vec<Pending>,
        seen: u64,
        without_normal: u64,
    ) -> Routed {
        // A loop, not an iterator's closure: closures are not inlined into
        // the AVX2 copy reliably, and `pdep` is inlined only there.
        let mut of: Vec<u32> = Vec::with_capacity(points.len());
        for pt in &points {
            of.push(self.bucket_of_key(self.key_of::<BMI2>(pt.p)));
        }
        let mut count = vec![0u32; self.buckets()];
        for &b in &of {
            if let Some(c) = count.get_mut(b as usize) {
                *c += 1;
            }
        }
        let mut runs = Vec::new();
        let mut start = vec![0u32; count.len()];
        let mut at = 0u32;
        for (b, &c) in count.iter().enumerate() {
            start[b] = at;
            if c > 0 {
                at += c;
                runs.push((b as u32, at));
            }
        }
        let mut sorted = points.clone();
        for (pt, &b) in points.iter().zip(&of) {
            if let Some(s) = start.get_mut(b as usize) {
                if let Some(slot) = sorted.get_mut(*s as usize) {
                    *slot = *pt;
                }
                *s += 1;
            }
        }
        Routed {
            points: sorted,
            runs,
            seen,
            without_normal,
            ..Routed::default()
        }
    }
}

/// The buckets' buffers (see the module documentation).
pub struct Buckets {
    buffers: Vec<Vec<Pending>>,
    /// Emptied buffers of located buckets ([`Buckets::recycle`]), taken
    /// before a new one is allocated.
    free: Vec<Vec<Pending>>,
    capacity: usize,
}

impl Buckets {
    /// Empty buffers for `buckets` buckets, handed over at `capacity`.
    pub fn new(buckets: usize, capacity: usize) -> Buckets {
        Buckets {
            buffers: (0..buckets).map(|_| Vec::new()).collect(),
            free: Vec::new(),
            capacity: capacity.max(1),
        }
    }

    /// As [`Buckets::new`], each buffer allocated whole, on the calling
    /// thread: their memory then comes from (and goes back to) the caller's
    /// heap or its own mappings, not a pool thread's malloc arena, which
    /// would keep it resident after the pass (buffers allocated on the
    /// pool: 20M-point bakes peaked at 2251-2304 MiB, against 2256-2259
    /// allocated here). Nothing is touched until [`Buckets::touch`].
    pub fn reserved(buckets: usize, capacity: usize) -> Buckets {
        let capacity = capacity.max(1);
        Buckets {
            buffers: (0..buckets).map(|_| Vec::with_capacity(capacity)).collect(),
            free: Vec::new(),
            capacity,
        }
    }

    /// Writes the first `expect` slots (at most the capacity) of every
    /// buffer once, on the rayon pool. Why: a buffer's pages are otherwise
    /// first touched while the points are appended, on the consumer's
    /// thread, and fresh pages are costly on a VM (on the 20M-point statue,
    /// whose points all wait in buckets until the stream ends, the kernel's
    /// page clearing took 18.6% of pass 2's `perf` samples in one slow
    /// run). Run beside the locator's build, which leaves a core free.
    /// `expect`: the points a bucket is expected to hold (the caller's
    /// estimate).
    pub fn touch(&mut self, expect: usize) {
        use rayon::prelude::*;
        let touch = expect.min(self.capacity);
        self.buffers.par_iter_mut().for_each(|b| {
            if b.is_empty() && b.capacity() >= touch {
                b.resize(
                    touch,
                    Pending {
                        p: [0.0; 3],
                        n: NO_NORMAL,
                    },
                );
                b.clear();
            }
        });
    }

    /// Keeps located buffers for the buckets that fill next (a scan larger
    /// than the buckets hold fills each many times over): their pages are
    /// resident already.
    pub fn recycle(&mut self, done: impl IntoIterator<Item = Vec<Pending>>) {
        for mut b in done {
            if b.capacity() == self.capacity {
                b.clear();
                self.free.push(b);
            }
        }
    }

    /// Appends a span's points (see [`Routes::route`]) to their buckets;
    /// every buffer that fills is pushed onto `full` with its bucket.
    pub fn append(&mut self, routed: &Routed, full: &mut Vec<(u32, Vec<Pending>)>) {
        let mut from = 0usize;
        for &(b, end) in &routed.runs {
            let end = end as usize;
            // The runs partition `points` in order (`Routes::group`).
            let mut run = &routed.points[from..end];
            from = end;
            let Some(buf) = self.buffers.get_mut(b as usize) else {
                continue;
            };
            while !run.is_empty() {
                if buf.capacity() == 0 {
                    buf.reserve_exact(self.capacity);
                }
                let take = (self.capacity - buf.len()).min(run.len());
                buf.extend_from_slice(&run[..take]);
                run = &run[take..];
                if buf.len() >= self.capacity {
                    let next = self
                        .free
                        .pop()
                        .unwrap_or_else(|| Vec::with_capacity(self.capacity));
                    full.push((b, std::mem::replace(buf, next)));
                }
            }
        }
    }

    /// Every bucket's remaining points (the buffers are released).
    pub fn drain(&mut self) -> Vec<(u32, Vec<Pending>)> {
        self.free = Vec::new();
        self.buffers
            .iter_mut()
            .map(std::mem::take)
            .enumerate()
            .filter(|(_, b)| !b.is_empty())
            .map(|(i, b)| (i as u32, b))
            .collect()
    }
}

/// Bounds sharing a prefix that [`Routes::bucket_of_key`] counts rather
/// than searches.
const SHORT_RUN: usize = 8;
/// Bits of a key's prefix table (256 KiB of `u32`).
const PREFIX_BITS: u32 = 16;
/// Morton keys have 63 bits.
const PREFIX_SHIFT: u32 = 63 - PREFIX_BITS;

/// The Morton key of `p` on a grid of `2^21` steps per axis from `lo`,
/// `scale` steps per unit (positions outside clamp to the grid).
#[inline]
pub fn morton_key(p: Vec3, lo: Vec3, scale: f32) -> u64 {
    let [x, y, z] = grid_steps(p, lo, scale);
    morton3(x, y, z)
}

/// The grid steps of `p` that [`morton_key`] interleaves.
#[inline(always)]
fn grid_steps(p: Vec3, lo: Vec3, scale: f32) -> [u32; 3] {
    let q = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(((1u32 << 21) - 1) as f32));
    let q = if q.is_finite() { q } else { Vec3::ZERO };
    [q.x as u32, q.y as u32, q.z as u32]
}

/// [`morton3`] by one `pdep` an axis (3 instructions against some 30).
///
/// # Safety
/// The CPU must have BMI2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "bmi2")]
#[inline]
unsafe fn morton3_bmi2(x: u32, y: u32, z: u32) -> u64 {
    use std::arch::x86_64::_pdep_u64;
    // Every third bit from bit 0: z's places; y's and x's one and two up.
    const Z: u64 = 0x1249_2492_4924_9249;
    _pdep_u64(u64::from(x), Z << 2) | _pdep_u64(u64::from(y), Z << 1) | _pdep_u64(u64::from(z), Z)
}

/// Interleaves the low 21 bits of three coordinates (x highest).
pub fn morton3(x: u32, y: u32, z: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut x = u64::from(v) & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    spread(x) << 2 | spread(y) << 1 | spread(z)
}

#[cfg(test)]
mod tests;
