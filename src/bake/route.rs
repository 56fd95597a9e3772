//! Spatial routing of points into buckets before they are located, so that
//! the triangles, grid cells and tiles one bucket touches stay in cache.
//!
//! Why: a scan delivered in an incoherent order (a shuffled or merged cloud;
//! the generated statues are one) sends consecutive points to unrelated
//! triangles, and every query then misses the caches on the locator's
//! triangle records and cell lists and on the tiles (measured: about 3 µs a
//! point against 0.3 µs for coherent points). The triangles are in Morton
//! order ([`super::build::tile_order`]), so a run of consecutive triangles
//! is one region of space. The router gives each point the bucket whose
//! range of triangle Morton keys holds the point's own key, appends the
//! point to that bucket's buffer, and hands a bucket over once it holds
//! `capacity` points: its queries then revisit the same few thousand
//! triangles. A point whose key falls near a range boundary may belong to
//! a triangle of the next bucket; that only costs a cache miss.
//!
//! Input: points relative to the mesh origin (f32) with optional normals.
//! Output: full buckets, then the remainders. Memory: `buckets x capacity x
//! 28` bytes at most. Single-threaded (the caller's thread); the buckets it
//! hands over are processed on the pool.

use glam::Vec3;

/// A point waiting in a bucket.
#[derive(Debug, Clone, Copy)]
pub struct Pending {
    pub p: [f32; 3],
    /// Zero when the point has no normal.
    pub n: [f32; 3],
    pub has_normal: bool,
}

/// See the module documentation.
pub struct Router {
    lo: Vec3,
    scale: f32,
    /// Morton key of the first triangle of each bucket but the first.
    bounds: Vec<u64>,
    /// `prefix[P]`: the first bound whose top [`PREFIX_BITS`] bits are at
    /// least `P`, so that a key's bucket is searched for only among the
    /// bounds that share its prefix (usually none or one).
    prefix: Vec<u32>,
    buffers: Vec<Vec<Pending>>,
    capacity: usize,
}

impl Router {
    /// Buckets over triangles whose sorted centroid keys are `keys` (as
    /// [`morton_key`] with the same `lo` and `scale`), about
    /// `per_bucket` triangles each.
    pub fn new(lo: Vec3, scale: f32, keys: &[u64], per_bucket: usize, capacity: usize) -> Router {
        let per = per_bucket.max(1);
        let bounds: Vec<u64> = keys.iter().step_by(per).skip(1).copied().collect();
        let n = bounds.len() + 1;
        let prefix = (0..=1u64 << PREFIX_BITS)
            .map(|p| bounds.partition_point(|&k| k >> PREFIX_SHIFT < p) as u32)
            .collect();
        Router {
            lo,
            scale,
            bounds,
            prefix,
            buffers: (0..n).map(|_| Vec::new()).collect(),
            capacity: capacity.max(1),
        }
    }

    pub fn buckets(&self) -> usize {
        self.buffers.len()
    }

    /// Adds a point; returns the bucket's points when it is full.
    #[inline]
    pub fn push(&mut self, pt: Pending) -> Option<Vec<Pending>> {
        let key = morton_key(Vec3::from(pt.p), self.lo, self.scale);
        let p = (key >> PREFIX_SHIFT) as usize;
        let (from, to) = (
            *self.prefix.get(p)? as usize,
            *self.prefix.get(p + 1)? as usize,
        );
        let b = from + self.bounds.get(from..to)?.partition_point(|&k| k <= key);
        let buf = self.buffers.get_mut(b)?;
        if buf.capacity() == 0 {
            buf.reserve_exact(self.capacity);
        }
        buf.push(pt);
        if buf.len() >= self.capacity {
            return Some(std::mem::replace(buf, Vec::with_capacity(self.capacity)));
        }
        None
    }

    /// Every bucket's remaining points (the buffers are released).
    pub fn drain(&mut self) -> Vec<Vec<Pending>> {
        self.buffers
            .iter_mut()
            .map(std::mem::take)
            .filter(|b| !b.is_empty())
            .collect()
    }
}

/// Bits of a key's prefix table (256 KiB of `u32`).
const PREFIX_BITS: u32 = 16;
/// Morton keys have 63 bits.
const PREFIX_SHIFT: u32 = 63 - PREFIX_BITS;

/// The Morton key of `p` on a grid of `2^21` steps per axis from `lo`,
/// `scale` steps per unit (positions outside clamp to the grid).
#[inline]
pub fn morton_key(p: Vec3, lo: Vec3, scale: f32) -> u64 {
    let q = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(((1u32 << 21) - 1) as f32));
    let q = if q.is_finite() { q } else { Vec3::ZERO };
    morton3(q.x as u32, q.y as u32, q.z as u32)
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
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves() {
        assert_eq!(morton3(1, 0, 0), 4);
        assert_eq!(morton3(0, 1, 0), 2);
        assert_eq!(morton3(0, 0, 1), 1);
        assert_eq!(morton3(3, 0, 0), 0b100100);
        assert_eq!(morton3(0x1f_ffff, 0x1f_ffff, 0x1f_ffff), (1u64 << 63) - 1);
    }

    /// Points go to the bucket whose key range holds their key; a full
    /// bucket is handed over whole; drain returns every remainder once.
    #[test]
    fn buckets_by_key_range() {
        let keys: Vec<u64> = (0..8).map(|i| morton3(i * 100, 0, 0)).collect();
        let mut r = Router::new(Vec3::ZERO, 1.0, &keys, 2, 3);
        assert_eq!(r.buckets(), 4);
        let pt = |x: f32| Pending {
            p: [x, 0.0, 0.0],
            n: [0.0; 3],
            has_normal: false,
        };
        assert!(r.push(pt(0.0)).is_none());
        assert!(r.push(pt(150.0)).is_none());
        let full = r
            .push(pt(199.0))
            .expect("bucket 0 holds keys below x = 200");
        assert_eq!(full.len(), 3);
        assert!(r.push(pt(700.0)).is_none());
        assert!(r.push(f32::NAN.into_pt()).is_none());
        let rest = r.drain();
        assert_eq!(rest.iter().map(Vec::len).sum::<usize>(), 2);
        assert!(r.drain().is_empty());
    }

    trait IntoPt {
        fn into_pt(self) -> Pending;
    }
    impl IntoPt for f32 {
        fn into_pt(self) -> Pending {
            Pending {
                p: [self; 3],
                n: [0.0; 3],
                has_normal: false,
            }
        }
    }
}
