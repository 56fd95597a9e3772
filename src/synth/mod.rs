//! Procedural scans with exact geometry, for tests and benchmarks.
//!
//! Input: [`Options`] (shape, seed, noise, sampling, colours) and a range of
//! sample indices. Output: [`Sample`]s (noisy position and normal as a
//! scanner would report them, plus the exact surface point and normal they
//! came from) or [`PointBatch`]es of them. Sample `i` is a pure function of
//! `(options, i)`: it draws from its own random stream seeded by
//! `splitmix64(seed) ^ splitmix64(i)`, so any range of samples can be
//! produced on any thread, in any order, and the file is the same whatever
//! the chunking and the number of threads. Memory: O(chunk), nothing grows
//! with the number of points; [`par_ordered`] holds at most
//! `2 x window + 1` chunks at once.
//!
//! Threads: [`par_ordered`] computes chunks on the rayon pool in waves of
//! `window` and hands them, in index order, to a sink on the calling thread.
//!
//! # Sampling
//!
//! Each sample draws a parameter from a proposal whose density is known in
//! closed form (for the [`Statue`], a direction with density proportional
//! to the body ellipsoid's area element, drawn exactly, see
//! `Shape::draw_param`; for the [`BasRelief`], a point uniform in the
//! rectangle), evaluates the surface there, and accepts it with probability
//! `min(1, (dA / q) / ratio_max) x density`, where `dA` is the surface's
//! area element, `q` the proposal density, `density` the scanner-like
//! modulation (see [`Sampling`]) and `ratio_max` the maximum of `dA / q`
//! over a 16384-point Fibonacci grid of parameters times a margin of 1.25.
//! The accepted density is `q x dA / q = dA`: uniform in *area* wherever
//! the bound holds (everywhere but possibly the steepest groove walls,
//! then slightly under-sampled), modulated by `density`. Proposing on the
//! ellipsoid rather than uniformly in direction keeps the elongated statue
//! cheap: `dA / q` varies by a factor of about 2 (the relief), where
//! `dA` alone varies by 5 (the body). A sample gives up after [`MAX_TRIES`]
//! proposals and keeps its last one (the acceptance per proposal is above
//! 0.3 for the default options, so giving up has probability below
//! `0.7^1024`, about 1e-158).
//!
//! # Noise and normals
//!
//! `position = exact + sigma_n g1 n + sigma_t (g2 t1 + g3 t2)`, with `g` i.i.d.
//! standard normal (Box-Muller), `n` the exact normal and `(t1, t2)` an
//! orthonormal tangent basis (Duff et al. 2017, "Building an Orthonormal
//! Basis, Revisited"). The normal *written to files* is the exact normal of
//! the noise-free surface point, tilted by `normal_angle (g4 t1 + g5 t2)`
//! and renormalised: with `normal_angle = 0` (the default) it is exactly
//! [`Sample::exact_normal`] rounded to f32, whatever the position noise.
//!
//! # Colour
//!
//! A procedural marble albedo of the exact position, see [`albedo`].

pub mod generate;
pub mod relief;
pub mod statue;
pub mod trig;

use std::ops::Range;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::scan::{NormalSource, PointBatch};

pub use relief::BasRelief;
pub use statue::{Exact, Statue};

/// Proposals a sample may draw before it keeps its last one.
pub const MAX_TRIES: u32 = 1024;

/// Parameters of the grid on which the rejection bounds are measured.
const BOUND_GRID: u32 = 16384;

/// Margin over the grid maximum of area element / envelope, for relief
/// peaks between grid points (see the module docs).
const AREA_MARGIN: f64 = 1.25;

/// Which surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    Statue,
    BasRelief,
}

/// Scanner-like noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation of the position along the normal, metres.
    pub sigma_normal: f64,
    /// Standard deviation of the position along each tangent, metres.
    pub sigma_tangent: f64,
    /// Standard deviation of the normal's tilt along each tangent, radians.
    pub normal_angle: f64,
}

impl Noise {
    /// No noise at all: positions and normals are exact.
    pub const NONE: Noise = Noise {
        sigma_normal: 0.0,
        sigma_tangent: 0.0,
        normal_angle: 0.0,
    };
}

/// Scanner-like variations of the sampling density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Contrast `c` of density stripes, in `[0, 1)`: the density is
    /// multiplied by `1 - c (1 + sin(2 pi z / period)) / 2` (`z` the height;
    /// for the bas-relief, `x`): the overlap pattern of successive scanner
    /// sweeps.
    pub stripes: f64,
    /// Period of the stripes, metres.
    pub stripe_period: f64,
    /// Number of holes (zero density): caps of 0.12 rad around directions
    /// (statue) or discs of 3 cm radius (bas-relief) placed from the seed,
    /// like occluded or unscannable areas.
    pub holes: u32,
}

impl Sampling {
    pub const UNIFORM: Sampling = Sampling {
        stripes: 0.0,
        stripe_period: 0.1,
        holes: 0,
    };
}

/// Everything a generated scan depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    pub shape: ShapeKind,
    pub seed: u64,
    pub noise: Noise,
    pub sampling: Sampling,
}

/// One generated sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The noisy position, as a scanner would report it.
    pub position: [f64; 3],
    /// The normal written to files (see the module docs).
    pub normal: [f32; 3],
    /// The noise-free surface point the sample was taken at.
    pub exact_position: [f64; 3],
    /// The exact outward unit normal there.
    pub exact_normal: [f64; 3],
    /// The albedo at the exact position.
    pub color: [u8; 4],
}

/// The SplitMix64 generator (Steele, Lea, Flood 2014), as in Vigna's
/// reference code: one 64-bit state, passes BigCrush, and its output
/// function is also a good 64-bit hash, used to derive per-sample seeds.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The output function alone: a bijective 64-bit mix.
    pub fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        Self::mix(self.0)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal pair (Box-Muller).
    pub fn gaussian_pair(&mut self) -> (f64, f64) {
        // 1 - u lies in (0, 1], so the logarithm is finite.
        let r = (-2.0 * (1.0 - self.uniform()).ln()).sqrt();
        let (s, c) = trig::sin_cos(std::f64::consts::TAU * self.uniform());
        (r * c, r * s)
    }
}

/// The surface of a generated scan.
#[derive(Debug, Clone, Copy)]
pub enum Shape {
    Statue(Statue),
    BasRelief(BasRelief),
}

impl Shape {
    pub fn new(kind: ShapeKind) -> Self {
        match kind {
            ShapeKind::Statue => Shape::Statue(Statue),
            ShapeKind::BasRelief => Shape::BasRelief(BasRelief),
        }
    }

    /// Draws a parameter: for the statue, a direction whose solid-angle
    /// density is proportional to the body ellipsoid's area element (a
    /// point uniform in area on the ellipsoid, seen from the centre); for
    /// the bas-relief, a point uniform in the rectangle (`(x, y, 0)`).
    ///
    /// The ellipsoid point: `u` uniform on the unit sphere (Archimedes: `z`
    /// uniform in `[-1, 1]`, azimuth uniform) is mapped by
    /// `A = diag(a, b, c)`, which scales area by
    /// `g(u) = |det A| |A^-T u| = sqrt((b c u_x)^2 + (a c u_y)^2 + (a b u_z)^2)`;
    /// accepting with probability `g / g_max`, `g_max = max(bc, ac, ab)`,
    /// makes `A u` uniform in area (Williamson 1987, "Random selection of
    /// points distributed on curved surfaces"). Acceptance is at least
    /// `min / max` of the products, 0.3 for [`statue::SEMI_AXES`].
    fn draw_param(&self, rng: &mut SplitMix64) -> [f64; 3] {
        match self {
            Shape::Statue(_) => {
                let [a, b, c] = statue::SEMI_AXES;
                let (bc, ac, ab) = (b * c, a * c, a * b);
                let g_max = bc.max(ac).max(ab);
                let mut u = [0.0, 0.0, 1.0];
                for _ in 0..MAX_TRIES {
                    let z = 1.0 - 2.0 * rng.uniform();
                    let rho = (1.0 - z * z).max(0.0).sqrt();
                    let (sp, cp) = trig::sin_cos(std::f64::consts::TAU * rng.uniform());
                    u = [rho * cp, rho * sp, z];
                    let g =
                        ((bc * u[0]).powi(2) + (ac * u[1]).powi(2) + (ab * u[2]).powi(2)).sqrt();
                    if rng.uniform() * g_max < g {
                        break;
                    }
                }
                let x = [a * u[0], b * u[1], c * u[2]];
                let len = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
                [x[0] / len, x[1] / len, x[2] / len]
            }
            Shape::BasRelief(_) => {
                let [w, h] = relief::SIZE;
                [(rng.uniform() - 0.5) * w, (rng.uniform() - 0.5) * h, 0.0]
            }
        }
    }

    /// The density (up to a constant) of [`Shape::draw_param`]'s parameters
    /// in the parameter measure: the body ellipsoid's area element for the
    /// statue, 1 for the bas-relief.
    fn proposal_density(&self, p: &[f64; 3]) -> f64 {
        match self {
            Shape::Statue(s) => s.body_area_element(*p),
            Shape::BasRelief(_) => 1.0,
        }
    }

    /// The `k`-th of `n` parameters of a Fibonacci grid, uniform in the
    /// parameter measure (for bounds and placing holes).
    fn grid_param(&self, k: u32, n: u32) -> [f64; 3] {
        let a = (k as f64 + 0.5) / n as f64;
        let b = (k as f64 * 0.5 * (5f64.sqrt() - 1.0)).fract();
        match self {
            Shape::Statue(_) => {
                let z = 1.0 - 2.0 * a;
                let rho = (1.0 - z * z).max(0.0).sqrt();
                let (sp, cp) = trig::sin_cos(std::f64::consts::TAU * b);
                [rho * cp, rho * sp, z]
            }
            Shape::BasRelief(_) => {
                let [w, h] = relief::SIZE;
                [(a - 0.5) * w, (b - 0.5) * h, 0.0]
            }
        }
    }

    /// The surface at a parameter.
    fn eval(&self, p: &[f64; 3]) -> Exact {
        match self {
            Shape::Statue(s) => s.at_direction(*p),
            Shape::BasRelief(r) => r.at(p[0], p[1]),
        }
    }

    /// The exact surface point "under" `p`: the radial projection (statue)
    /// or the vertical projection (bas-relief). Not the closest point, but
    /// within `O(d^2 kappa)` of it for `p` at distance `d`; see
    /// [`Shape::signed_distance_estimate`].
    pub fn exact_under(&self, p: [f64; 3]) -> Option<Exact> {
        match self {
            Shape::Statue(s) => {
                let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                (len > 0.0).then(|| s.at_direction(p))
            }
            Shape::BasRelief(r) => Some(r.at(p[0], p[1])),
        }
    }

    /// First-order signed distance to the surface, positive outside / in
    /// front (see each shape's docs for the error bound).
    pub fn signed_distance_estimate(&self, p: [f64; 3]) -> Option<f64> {
        match self {
            Shape::Statue(s) => s.signed_distance_estimate(p),
            Shape::BasRelief(r) => Some(r.signed_distance_estimate(p)),
        }
    }
}

/// A cap or disc of zero density.
#[derive(Debug, Clone, Copy)]
struct Hole {
    centre: [f64; 3],
    /// Statue: cosine of the cap's angular radius; bas-relief: squared
    /// radius of the disc.
    size: f64,
}

/// Angular radius of a statue hole, radians.
const HOLE_ANGLE: f64 = 0.12;
/// Radius of a bas-relief hole, metres.
const HOLE_RADIUS: f64 = 0.03;

/// Generates the samples of one [`Options`].
#[derive(Debug, Clone)]
pub struct Generator {
    opts: Options,
    shape: Shape,
    /// `AREA_MARGIN x` the grid maximum of area element / proposal density.
    ratio_bound: f64,
    holes: Vec<Hole>,
    seed_mix: u64,
}

impl Generator {
    /// Checks the options and precomputes the area bound and the holes.
    pub fn new(opts: Options) -> Result<Self> {
        let n = opts.noise;
        let s = opts.sampling;
        let bad = |what: &str, v: f64| {
            Error::Invalid(format!("{what} must be finite and >= 0, found {v}"))
        };
        for (what, v) in [
            ("the normal noise sigma", n.sigma_normal),
            ("the tangential noise sigma", n.sigma_tangent),
            ("the normal tilt sigma", n.normal_angle),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(what, v));
            }
        }
        if !(0.0..1.0).contains(&s.stripes) {
            return Err(Error::Invalid(format!(
                "the stripe contrast must be in [0, 1), found {}",
                s.stripes
            )));
        }
        if !(s.stripe_period.is_finite() && s.stripe_period > 0.0) {
            return Err(Error::Invalid(format!(
                "the stripe period must be > 0, found {}",
                s.stripe_period
            )));
        }
        if s.holes > 64 {
            return Err(Error::Invalid(format!(
                "at most 64 holes, found {}",
                s.holes
            )));
        }
        let shape = Shape::new(opts.shape);
        let max_ratio = (0..BOUND_GRID)
            .map(|k| {
                let p = shape.grid_param(k, BOUND_GRID);
                shape.eval(&p).area_element / shape.proposal_density(&p)
            })
            .fold(0f64, f64::max);
        let mut rng = SplitMix64::new(SplitMix64::mix(opts.seed ^ 0x686f_6c65_7321));
        let holes = (0..s.holes)
            .map(|_| {
                let p = shape.draw_param(&mut rng);
                match shape {
                    Shape::Statue(_) => Hole {
                        centre: p,
                        size: trig::sin_cos(HOLE_ANGLE).1,
                    },
                    Shape::BasRelief(_) => Hole {
                        centre: p,
                        size: HOLE_RADIUS * HOLE_RADIUS,
                    },
                }
            })
            .collect();
        Ok(Generator {
            opts,
            shape,
            ratio_bound: AREA_MARGIN * max_ratio,
            holes,
            seed_mix: SplitMix64::mix(opts.seed),
        })
    }

    pub fn options(&self) -> &Options {
        &self.opts
    }

    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The scanner-like density at an exact surface point, in `[0, 1]`.
    pub fn density(&self, p: [f64; 3]) -> f64 {
        let s = &self.opts.sampling;
        let along = match self.shape {
            Shape::Statue(_) => p[2],
            Shape::BasRelief(_) => p[0],
        };
        for h in &self.holes {
            let inside = match self.shape {
                Shape::Statue(_) => {
                    let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    let c = (p[0] * h.centre[0] + p[1] * h.centre[1] + p[2] * h.centre[2]) / len;
                    c > h.size
                }
                Shape::BasRelief(_) => {
                    let (dx, dy) = (p[0] - h.centre[0], p[1] - h.centre[1]);
                    dx * dx + dy * dy < h.size
                }
            };
            if inside {
                return 0.0;
            }
        }
        let wave = trig::sin_cos(std::f64::consts::TAU * along / s.stripe_period).0;
        1.0 - s.stripes * 0.5 * (1.0 + wave)
    }

    /// Sample `i`.
    pub fn sample(&self, i: u64) -> Sample {
        let mut rng = SplitMix64::new(self.seed_mix ^ SplitMix64::mix(i.wrapping_add(0x5eed)));
        let mut e = None;
        for _ in 0..MAX_TRIES {
            let p = self.shape.draw_param(&mut rng);
            let exact = self.shape.eval(&p);
            let ratio = exact.area_element / self.shape.proposal_density(&p);
            let accept = (ratio / self.ratio_bound).min(1.0) * self.density(exact.position);
            let keep = rng.uniform() < accept;
            e = Some(exact);
            if keep {
                break;
            }
        }
        // `e` is the last proposal when none was accepted in MAX_TRIES
        // (see the module docs); MAX_TRIES > 0, so it is always set.
        let e = e.unwrap_or_else(|| self.shape.eval(&[0.0, 0.0, 1.0]));
        let n = e.normal;
        let (t1, t2) = tangent_basis(n);
        let noise = &self.opts.noise;
        let mut position = e.position;
        if noise.sigma_normal > 0.0 || noise.sigma_tangent > 0.0 {
            let (g1, g2) = rng.gaussian_pair();
            let (g3, _) = rng.gaussian_pair();
            for k in 0..3 {
                position[k] += noise.sigma_normal * g1 * n[k]
                    + noise.sigma_tangent * (g2 * t1[k] + g3 * t2[k]);
            }
        }
        let mut normal = n;
        if noise.normal_angle > 0.0 {
            let (g4, g5) = rng.gaussian_pair();
            let mut m = [0.0; 3];
            for k in 0..3 {
                m[k] = n[k] + noise.normal_angle * (g4 * t1[k] + g5 * t2[k]);
            }
            let len = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
            normal = [m[0] / len, m[1] / len, m[2] / len];
        }
        Sample {
            position,
            normal: [normal[0] as f32, normal[1] as f32, normal[2] as f32],
            exact_position: e.position,
            exact_normal: n,
            color: albedo(e.position),
        }
    }

    /// Samples `range`, in order.
    pub fn samples(&self, range: Range<u64>) -> impl Iterator<Item = Sample> + '_ {
        range.map(move |i| self.sample(i))
    }

    /// Samples `range` as a batch (`first_row = range.start`), with normals
    /// (flagged [`NormalSource::Measured`], as a scanner's) and colours if
    /// asked.
    pub fn batch(&self, range: Range<u64>, normals: bool, colors: bool) -> PointBatch {
        let n = (range.end.saturating_sub(range.start)) as usize;
        let mut b = PointBatch {
            first_row: range.start,
            positions: Vec::with_capacity(n),
            ..PointBatch::default()
        };
        if normals {
            b.normals.reserve(n);
            b.normal_source.reserve(n);
        }
        if colors {
            b.colors.reserve(n);
        }
        for s in self.samples(range) {
            b.positions.push(s.position);
            if normals {
                b.normals.push(s.normal);
                b.normal_source.push(NormalSource::Measured);
            }
            if colors {
                b.colors.push(s.color);
            }
        }
        b
    }
}

/// An orthonormal tangent basis `(t1, t2)` of the unit vector `n`
/// (Duff et al. 2017, listing 3: branchless, continuous except at the sign
/// flip of `n_z`).
pub fn tangent_basis(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let sign = 1f64.copysign(n[2]);
    let a = -1.0 / (sign + n[2]);
    let b = n[0] * n[1] * a;
    (
        [1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]],
        [b, sign + n[1] * n[1] * a, -n[1]],
    )
}

/// A procedural marble albedo at `p`: veins
/// `v = (1/2 + 1/2 sin(12 x + 5 z + 4 sin(7 y + 3 z)))^8` blend the stone
/// colour (0.82, 0.78, 0.70) towards the vein colour (0.45, 0.40, 0.36);
/// alpha is opaque.
pub fn albedo(p: [f64; 3]) -> [u8; 4] {
    let [x, y, z] = p;
    let sin = |t: f64| trig::sin_cos(t).0;
    let v = (0.5 + 0.5 * sin(12.0 * x + 5.0 * z + 4.0 * sin(7.0 * y + 3.0 * z))).powi(8);
    let mix = |stone: f64, vein: f64| {
        (255.0 * (stone + (vein - stone) * v))
            .round()
            .clamp(0.0, 255.0) as u8
    };
    [mix(0.82, 0.45), mix(0.78, 0.40), mix(0.70, 0.36), 255]
}

/// Computes `make(range)` for the chunks `[0, c), [c, 2c), ...` of
/// `0..total` on the rayon pool, `window` chunks at a time, and hands the
/// results to `sink` in order on the calling thread; the next wave is
/// computed while the sink consumes the previous one.
///
/// At most `2 x window + 1` results exist at once (a wave being computed,
/// a wave queued, one in the sink). The first error from `sink` stops the
/// run (the wave in progress is finished and dropped).
pub fn par_ordered<T, M, S>(
    total: u64,
    chunk: u64,
    window: usize,
    make: M,
    mut sink: S,
) -> Result<()>
where
    T: Send,
    M: Fn(Range<u64>) -> T + Sync,
    S: FnMut(Range<u64>, T) -> Result<()>,
{
    let chunk = chunk.max(1);
    let window = window.max(1);
    let chunks = total.div_ceil(chunk);
    let (tx, rx) = crossbeam_channel::bounded::<(Range<u64>, T)>(window);
    std::thread::scope(|scope| {
        let make = &make;
        scope.spawn(move || {
            let mut first = 0u64;
            while first < chunks {
                let last = (first + window as u64).min(chunks);
                let wave: Vec<(Range<u64>, T)> = (first..last)
                    .into_par_iter()
                    .map(|c| {
                        let r = c * chunk..((c + 1) * chunk).min(total);
                        (r.clone(), make(r))
                    })
                    .collect();
                for item in wave {
                    if tx.send(item).is_err() {
                        return;
                    }
                }
                first = last;
            }
        });
        let outcome = rx.iter().try_for_each(|(r, t)| sink(r, t));
        // Dropping the receiver makes the producer's next send fail.
        drop(rx);
        outcome
    })
}

/// What [`write_scan`] wrote.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriteStats {
    pub points: u64,
    /// Bytes of vertex data (headers excluded).
    pub data_bytes: u64,
}

/// What [`write_scan`] writes and how it cuts the work.
#[derive(Debug, Clone, Copy)]
pub struct WritePlan {
    /// Samples `0..points` are written.
    pub points: u64,
    pub normals: bool,
    pub colors: bool,
    /// Samples per chunk.
    pub chunk_points: u64,
    /// Chunks per parallel wave.
    pub window: usize,
}

/// Streams the samples of `plan` into `writer` and finishes it: chunks of
/// `chunk_points` samples are generated *and encoded* on the rayon pool
/// ([`par_ordered`], `window` chunks per wave) and written in order.
/// `progress(points, data_bytes)` is called after each chunk.
///
/// Memory: at most `(2 x window + 1) x chunk_points x (record bytes +
/// 45)` bytes (each chunk's encoded bytes and, while it is encoded, its
/// batch) plus the writer's buffer.
pub fn write_scan(
    generator: &Generator,
    plan: &WritePlan,
    writer: crate::scan::write::ScanWriter,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<WriteStats> {
    let WritePlan {
        points,
        normals,
        colors,
        chunk_points,
        window,
    } = *plan;
    let encoder = writer.encoder();
    let mut writer = writer;
    let mut stats = WriteStats::default();
    par_ordered(
        points,
        chunk_points,
        window,
        |r| {
            let batch = generator.batch(r, normals, colors);
            let mut bytes = Vec::new();
            encoder.encode(&batch, &mut bytes);
            bytes
        },
        |r, bytes| {
            writer.write_encoded(&bytes, r.end - r.start)?;
            stats.points += r.end - r.start;
            stats.data_bytes += bytes.len() as u64;
            progress(stats.points, stats.data_bytes);
            Ok(())
        },
    )?;
    writer.finish()?;
    Ok(stats)
}

#[cfg(test)]
mod tests;
