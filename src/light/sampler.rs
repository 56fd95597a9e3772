//! Sample streams for the path tracer: Owen-scrambled Sobol points, or
//! plain pseudo-random numbers for comparison.
//!
//! Input: a stream key (which point or pixel, which seed) and a sample
//! index; output: a fresh 4D point in `[0, 1)^4` for every call of
//! [`Sampler::next4`], each call a new *dimension group*. Memory: a few
//! words; no threads, no shared state, so a sample depends only on (key,
//! index, group) and never on which thread draws it or in what order:
//! renders are bit-identical whatever the thread count.
//!
//! The low-discrepancy sequence is Burley's "shuffled scrambled Sobol"
//! (B. Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4), 2020):
//! the first four Sobol dimensions, each Owen-scrambled by a hash-based
//! nested uniform scramble, and the sample index itself scrambled the same
//! way per dimension group, so that groups (one per bounce, one per light
//! sample) are decorrelated from each other while each group keeps the
//! stratification of a 4D Owen-scrambled Sobol set. Owen scrambling makes
//! every point uniformly distributed (the estimator stays unbiased) and
//! gives a variance that falls faster than `1/N` on smooth integrands;
//! `benches`-style figures of the gain are in docs/light.md.

/// Which numbers a [`Sampler`] draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Owen-scrambled Sobol (the default).
    #[default]
    Sobol,
    /// Independent uniform numbers from a hash of (key, index, group).
    Random,
}

impl std::str::FromStr for SamplerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sobol" => Ok(SamplerKind::Sobol),
            "random" => Ok(SamplerKind::Random),
            _ => Err(format!("expected sobol or random, found {s:?}")),
        }
    }
}

/// The 4D point stream of one sample of one estimate.
#[derive(Debug, Clone)]
pub struct Sampler {
    kind: SamplerKind,
    index: u32,
    key: u32,
    group: u32,
}

impl Sampler {
    /// Sample `index` of the estimate identified by `key` (a hash of the
    /// point or pixel and the user's seed: see [`hash2`]).
    pub fn new(kind: SamplerKind, key: u32, index: u32) -> Self {
        Sampler {
            kind,
            index,
            key,
            group: 0,
        }
    }

    /// The next dimension group's 4D point, each coordinate in `[0, 1)`.
    pub fn next4(&mut self) -> [f32; 4] {
        let seed = hash2(self.key, self.group);
        self.group = self.group.wrapping_add(1);
        let bits = match self.kind {
            SamplerKind::Sobol => {
                let index = nested_uniform_scramble(self.index, seed);
                let mut x = sobol4(index);
                for (d, xd) in x.iter_mut().enumerate() {
                    *xd = nested_uniform_scramble(*xd, hash2(seed, d as u32));
                }
                x
            }
            SamplerKind::Random => {
                let s = hash2(seed, self.index);
                [
                    hash2(s, 0x9e37_79b9),
                    hash2(s, 0x7f4a_7c15),
                    hash2(s, 0x94d0_49bb),
                    hash2(s, 0xbf58_476d),
                ]
            }
        };
        bits.map(to_unit)
    }
}

/// The top 24 bits as a float in `[0, 1)`: exactly representable, so the
/// result never rounds up to 1.
fn to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// Sobol's direction numbers for the first four dimensions, 32 bits:
/// dimension 0 is van der Corput's; the others come from the primitive
/// polynomials and initial numbers of Joe and Kuo's `new-joe-kuo-6.21201`
/// table (degrees 1, 2, 3; `a` = 0, 1, 1; `m` = {1}, {1, 3}, {1, 3, 1}).
const DIRECTIONS: [[u32; 32]; 4] = directions();

const fn directions() -> [[u32; 32]; 4] {
    let mut v = [[0u32; 32]; 4];
    let mut k = 0;
    while k < 32 {
        v[0][k] = 1u32 << (31 - k);
        k += 1;
    }
    // (degree s, coefficients a, initial m_1..m_s) per dimension 1..3.
    let polys: [(usize, u32, [u32; 3]); 3] =
        [(1, 0, [1, 0, 0]), (2, 1, [1, 3, 0]), (3, 1, [1, 3, 1])];
    let mut d = 0;
    while d < 3 {
        let (s, a, m) = polys[d];
        let dim = &mut v[d + 1];
        let mut k = 0;
        while k < 32 {
            if k < s {
                dim[k] = m[k] << (31 - k);
            } else {
                let mut x = dim[k - s] ^ (dim[k - s] >> s);
                let mut j = 1;
                while j < s {
                    if (a >> (s - 1 - j)) & 1 == 1 {
                        x ^= dim[k - j];
                    }
                    j += 1;
                }
                dim[k] = x;
            }
            k += 1;
        }
        d += 1;
    }
    v
}

/// Point `index` of Sobol dimension `dim` (< 4), as 32 fraction bits.
#[cfg(test)]
fn sobol(index: u32, dim: usize) -> u32 {
    let mut x = 0u32;
    let mut i = index;
    let mut bit = 0;
    while i != 0 {
        if i & 1 == 1 {
            x ^= DIRECTIONS[dim][bit];
        }
        i >>= 1;
        bit += 1;
    }
    x
}

/// Point `index` of the first four Sobol dimensions at once: one pass
/// over the index's set bits (the scrambled index is a full 32-bit word,
/// so this is the sampler's main cost).
fn sobol4(index: u32) -> [u32; 4] {
    let mut x = [0u32; 4];
    let mut i = index;
    while i != 0 {
        let bit = i.trailing_zeros() as usize;
        for (d, xd) in x.iter_mut().enumerate() {
            *xd ^= DIRECTIONS[d][bit];
        }
        i &= i - 1;
    }
    x
}

/// Laine and Karras's hash-based permutation, as improved by Burley
/// (2020, listing 3): a bijection of `u32` in which each bit depends only
/// on the bits below it, which is what a nested uniform (Owen) scramble of
/// the bit-reversed value needs.
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// An Owen scramble of the fraction bits `x` keyed by `seed`.
fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// A well-mixed hash of two words (the finaliser of MurmurHash3 over a
/// combination), for seeds and stream keys.
pub fn hash2(a: u32, b: u32) -> u32 {
    let mut h = a ^ b.wrapping_mul(0x9e37_79b9).rotate_left(15) ^ 0x85eb_ca6b;
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_first_points_are_the_known_ones() {
        // Dimension 1's first points in index order (not Gray-code order):
        // v0 = 1/2, v1 = 3/4, v2 = v1 ^ v1 / 2 = 5/8, and point i is the
        // xor of the v_k of i's set bits.
        let want = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
        for (i, w) in want.iter().enumerate() {
            let x = sobol(i as u32, 1) as f64 / 4294967296.0;
            assert_eq!(x, *w, "point {i}");
        }
    }

    #[test]
    fn every_dimension_is_stratified_in_every_power_of_two() {
        // A (0, m, 1)-sequence per dimension: the first 2^m points put one
        // point in each interval of length 2^-m, scrambled or not.
        for d in 0..4 {
            for m in 1..=10u32 {
                let n = 1u32 << m;
                let mut seen = vec![false; n as usize];
                for i in 0..n {
                    let x = nested_uniform_scramble(sobol(i, d), 1234 + d as u32);
                    let cell = (x >> (32 - m)) as usize;
                    assert!(!seen[cell], "dim {d}, 2^{m}: cell {cell} twice");
                    seen[cell] = true;
                }
            }
        }
    }

    #[test]
    fn pairs_are_stratified_in_elementary_intervals() {
        // Dimensions 0 and 1 form a (0, 2)-sequence: 2^m points fill every
        // 2^a x 2^(m-a) grid with one point a cell (here m = 8).
        let m = 8u32;
        let n = 1u32 << m;
        for a in 0..=m {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let x = nested_uniform_scramble(sobol(i, 0), 7);
                let y = nested_uniform_scramble(sobol(i, 1), 11);
                let cx = if a == 0 { 0 } else { x >> (32 - a) };
                let cy = if m - a == 0 { 0 } else { y >> (32 - (m - a)) };
                let cell = (cx << (m - a) | cy) as usize;
                assert!(!seen[cell], "a = {a}: cell {cell} twice");
                seen[cell] = true;
            }
        }
    }

    #[test]
    fn the_four_dimensions_at_once_match_one_at_a_time() {
        for i in [0u32, 1, 2, 3, 1000, 0xdead_beef, u32::MAX] {
            let x = sobol4(i);
            for (d, xd) in x.iter().enumerate() {
                assert_eq!(*xd, sobol(i, d), "index {i}, dimension {d}");
            }
        }
    }

    #[test]
    fn samples_depend_only_on_key_index_and_group() {
        let mut a = Sampler::new(SamplerKind::Sobol, 5, 17);
        let first = a.next4();
        let second = a.next4();
        let mut b = Sampler::new(SamplerKind::Sobol, 5, 17);
        assert_eq!(b.next4(), first);
        assert_eq!(b.next4(), second);
        assert_ne!(first, second);
        for kind in [SamplerKind::Sobol, SamplerKind::Random] {
            let mut s = Sampler::new(kind, 3, 9);
            for _ in 0..100 {
                for x in s.next4() {
                    assert!((0.0..1.0).contains(&x));
                }
            }
        }
    }
}
