//! Irradiance Vector Grids: where a grid's vertices are, what they hold,
//! and the one interpolation that `ivga query`, the CPU shading and the
//! GPU shader share.
//!
//! Input: a [`Grid`] (its frame, per-vertex validity and vectors) and a
//! surface point with its normal in scene coordinates. Output: the
//! irradiance there (W/m², RGB) and whether every corner of its cell was
//! valid. Memory: `216` bytes a vertex (six directions, three channels, a
//! 3-vector each, `f32`) plus one byte of validity; nothing is allocated
//! per query. No threads; a grid is `Sync`.
//!
//! What a vertex holds (Granier, Pacanowski and Schlick): for each of the
//! six directions `d` = ±a0, ±a1, ±a2 of the grid's frame and each colour
//! channel, `E_d(p) = ∫_{H(d)} L(p, ω) ω dω`, with `L` the radiance the
//! renderer does not compute itself (docs/light.md, the `grid` quantity).
//! A 3D grid's frame is its object's own axes (so a grid rotates with its
//! object and is stored axis-aligned in the object's asset, `GRD3`); a 2D
//! grid lies in the plane of a quasi-planar object with axes `u, v, n`
//! (`GRD2`), and is one layer thick.
//!
//! Interpolation, for a point `p` and unit normal `n` (components `n_i` in
//! the grid's axes): every direction's vectors trilinearly interpolated
//! over the cell of `p` (bilinearly in a 2D grid, `p` projected on the
//! plane), then a [`Reconstruction`]: the paper's
//! `E(p, n) = Σ_i n_i² E_{sign(n_i) a_i}(p)` and irradiance `max(0, n · E)`
//! per channel, or (the default, measured several times more accurate at
//! normals off the axes) a least-squares fit of the 18 moments with
//! band-0..2 spherical harmonics, whose irradiance is exact; reflected
//! radiance is `ρ/π` times that. Invalid vertices
//! (inside the object, or too far from its surface to be sampled) are left
//! out and the weights renormalised over the valid corners; when no corner
//! is valid, the corners' dilated values (filled from valid neighbours at
//! precompute time, see [`super::precompute`]) are used with their plain
//! weights, and the answer says so. Points outside the grid take its
//! nearest boundary cell's values (clamped coordinates).

use glam::{DVec3, Vec3};

/// Where a grid's vertices are, in scene coordinates: vertex `(i, j, k)`
/// at `origin + i s0 a0 + j s1 a1 + k s2 a2`, index `i + n0 (j + n1 k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub origin: DVec3,
    /// Orthonormal, right-handed: the object's axes (3D), or `u, v, n`
    /// (2D).
    pub axes: [DVec3; 3],
    pub spacing: [f64; 3],
    /// Vertices per axis; a 2D grid has `dims[2] == 1`.
    pub dims: [u32; 3],
}

impl Frame {
    pub fn is_planar(&self) -> bool {
        self.dims[2] == 1
    }

    pub fn vertex_count(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }

    /// Scene coordinates of vertex `(i, j, k)`.
    pub fn position(&self, ijk: [u32; 3]) -> DVec3 {
        self.origin
            + (0..3)
                .map(|a| self.axes[a] * (f64::from(ijk[a]) * self.spacing[a]))
                .sum::<DVec3>()
    }

    /// The vertex index of `(i, j, k)`.
    pub fn index(&self, ijk: [u32; 3]) -> usize {
        ijk[0] as usize
            + self.dims[0] as usize * (ijk[1] as usize + self.dims[1] as usize * ijk[2] as usize)
    }

    pub fn coords(&self, index: usize) -> [u32; 3] {
        let (n0, n1) = (self.dims[0] as usize, self.dims[1] as usize);
        [
            (index % n0) as u32,
            ((index / n0) % n1) as u32,
            (index / (n0 * n1)) as u32,
        ]
    }

    /// A scene vector in the frame's axes.
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(
            v.dot(self.axes[0]),
            v.dot(self.axes[1]),
            v.dot(self.axes[2]),
        )
    }

    /// The cell of point `p`: per axis the lower vertex and the fraction
    /// towards the upper one (0 along a one-vertex axis), clamped into
    /// the grid.
    fn cell(&self, p: DVec3) -> ([u32; 3], [f64; 3]) {
        let local = self.to_local(p - self.origin);
        let mut base = [0u32; 3];
        let mut t = [0.0f64; 3];
        for a in 0..3 {
            let n = self.dims[a];
            if n < 2 || self.spacing[a] <= 0.0 {
                continue;
            }
            let f = (local[a] / self.spacing[a]).clamp(0.0, f64::from(n - 1));
            let i = (f.floor() as u32).min(n - 2);
            base[a] = i;
            t[a] = f - f64::from(i);
        }
        (base, t)
    }
}

/// The six directions' vectors of one vertex: `[direction][channel]`, in
/// the frame's axes, direction `2 a` being `+a_a` and `2 a + 1` `-a_a`.
pub type Vectors = [[Vec3; 3]; 6];

/// One object's grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The object it shades.
    pub object: String,
    pub frame: Frame,
    /// Per vertex: computed and outside the object.
    pub valid: Vec<bool>,
    /// Per vertex; invalid vertices hold dilated values (or zero).
    pub vectors: Vec<Vectors>,
}

/// An interpolated irradiance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interpolated {
    /// W/m² per channel, `max(0, n · E(p, n))`.
    pub irradiance: [f32; 3],
    /// Whether every corner of the cell was valid.
    pub all_valid: bool,
    /// Whether any corner was valid (else the dilated values were used).
    pub any_valid: bool,
}

/// Whether interpolation honours the validity bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Validity {
    /// Leave invalid corners out (the rule; see the module documentation).
    #[default]
    Respect,
    /// Interpolate every corner's stored values, as a grid without
    /// validity would: for measuring what the rule buys.
    Ignore,
}

/// How the three interpolated directions' vectors combine for a normal
/// `n` (components `n_i` in the grid's axes): `E(p, n) = Σ_i w_i
/// E_{sign(n_i) a_i}(p)`, irradiance `max(0, n · E)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reconstruction {
    /// `w_i = n_i²` (Granier, Pacanowski and Schlick): exact for normals
    /// along an axis and for light from one direction inside the three
    /// hemispheres; `1/√3` of the truth under uniform light at a diagonal
    /// normal.
    Paper,
    /// `w_i = |n_i|`: exact for normals along an axis and under uniform
    /// light at any normal (`Σ |n_i| · π L |n_i| = π L`); up to `√3` too
    /// high for one collimated beam at a diagonal normal. Same data, same
    /// cost on the GPU (docs/light.md gives both measured).
    Balanced,
    /// All six directions' vectors (18 moments a channel) fitted by least
    /// squares with the radiance's spherical harmonics of bands 0 to 2,
    /// whose irradiance is then exact (Ramamoorthi and Hanrahan 2001):
    /// exact for any radiance of bands 0 to 2 at any normal, close for the
    /// smooth light that reaches surfaces indirectly. The default: on a
    /// scanned statue in a room it is within 2% where the paper's weights
    /// are 24% off with the same vectors (docs/light.md).
    #[default]
    Harmonics,
    /// The paper's weights on the compact form (format-spec 7.4: per
    /// direction one RGB colour and one unit direction the channels
    /// share), colours and directions interpolated each on its own and the
    /// direction renormalised: what the GPU's `paper` reconstruction
    /// computes from its textures (`render::gpu::indirect`), so that a
    /// CPU image can be compared with it like for like. Equal to `Paper`
    /// where the channels' vectors are parallel and every corner's
    /// direction is the same.
    PaperCompact,
}

/// How a point's value is gathered from the vertices around it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interpolation {
    /// The 8 corners of its cell (4 in a 2D grid), linear per axis.
    #[default]
    Trilinear,
    /// The 64 vertices around it (16), Catmull-Rom per axis: exact for
    /// quadratic fields, smoother across cells, negative lobes.
    Tricubic,
}

impl std::str::FromStr for Interpolation {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "trilinear" => Ok(Interpolation::Trilinear),
            "tricubic" => Ok(Interpolation::Tricubic),
            _ => Err(format!("expected trilinear or tricubic, found {s:?}")),
        }
    }
}

/// The options of a grid lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Lookup {
    pub validity: Validity,
    pub reconstruction: Reconstruction,
    pub interpolation: Interpolation,
}

impl std::str::FromStr for Reconstruction {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "paper" => Ok(Reconstruction::Paper),
            "balanced" => Ok(Reconstruction::Balanced),
            "harmonics" => Ok(Reconstruction::Harmonics),
            "paper-compact" => Ok(Reconstruction::PaperCompact),
            _ => Err(format!(
                "expected paper, balanced, harmonics or paper-compact, found {s:?}"
            )),
        }
    }
}

impl Grid {
    /// The irradiance at scene point `p` for unit normal `n` (see the
    /// module documentation), by the default reconstruction.
    pub fn irradiance(&self, p: DVec3, n: DVec3) -> Interpolated {
        self.irradiance_with(p, n, Lookup::default())
    }

    /// [`Grid::irradiance`] with the given lookup options.
    pub fn irradiance_with(&self, p: DVec3, n: DVec3, lookup: Lookup) -> Interpolated {
        let nl = self.frame.to_local(n).normalize_or_zero();
        if lookup.reconstruction == Reconstruction::PaperCompact {
            // Colours and directions are what the GPU filters: each
            // corner's compact form is interpolated, not its full vectors.
            let corner = |i: usize| self.vectors.get(i).map(compact_as_vectors);
            let (v, all_valid, any_valid) = self.interpolate(p, lookup, &corner);
            return Interpolated {
                irradiance: reconstruct_compact(&v, nl),
                all_valid,
                any_valid,
            };
        }
        let corner = |i: usize| self.vectors.get(i).copied();
        let (v, all_valid, any_valid) = self.interpolate(p, lookup, &corner);
        Interpolated {
            irradiance: reconstruct(&v, nl, lookup.reconstruction),
            all_valid,
            any_valid,
        }
    }

    /// The vectors `corner(i)` gives for vertex `i`, interpolated at `p`
    /// with the validity rule, whether every weighted corner was valid and
    /// whether any was.
    fn interpolate(
        &self,
        p: DVec3,
        lookup: Lookup,
        corner: &dyn Fn(usize) -> Option<Vectors>,
    ) -> (Vectors, bool, bool) {
        let (taps, count) = self.taps(p, lookup.interpolation);
        let least = match lookup.interpolation {
            Interpolation::Trilinear => 0.0,
            Interpolation::Tricubic => 0.25,
        };
        let interpolated = self.blend(&taps[..count], lookup.validity, least, corner);
        // Tricubic weights have negative lobes: where the invalid corners
        // take most of the positive weight, renormalising over the rest
        // is ill-conditioned, and the trilinear cell decides instead.
        match interpolated {
            Some(r) => r,
            None => {
                let (taps, count) = self.taps(p, Interpolation::Trilinear);
                self.blend(&taps[..count], lookup.validity, 0.0, corner)
                    .unwrap_or(([[Vec3::ZERO; 3]; 6], false, false))
            }
        }
    }

    /// The vertices and weights that interpolate at `p`: the 8 (4 in a 2D
    /// grid) corners of its cell, or the 64 (16) vertices around it for
    /// Catmull-Rom tricubic interpolation (indices clamped at the grid's
    /// boundary, so the weights still sum to one).
    fn taps(&self, p: DVec3, interpolation: Interpolation) -> ([(usize, f64); 64], usize) {
        let (base, t) = self.frame.cell(p);
        let mut per_axis = [[(0u32, 0.0f64); 4]; 3];
        let mut counts = [1usize; 3];
        for a in 0..3 {
            let n = self.frame.dims[a];
            if n < 2 {
                per_axis[a][0] = (0, 1.0);
                continue;
            }
            match interpolation {
                Interpolation::Trilinear => {
                    per_axis[a][0] = (base[a], 1.0 - t[a]);
                    per_axis[a][1] = (base[a] + 1, t[a]);
                    counts[a] = 2;
                }
                Interpolation::Tricubic => {
                    let x = t[a];
                    let w = [
                        0.5 * (-x * x * x + 2.0 * x * x - x),
                        0.5 * (3.0 * x * x * x - 5.0 * x * x + 2.0),
                        0.5 * (-3.0 * x * x * x + 4.0 * x * x + x),
                        0.5 * (x * x * x - x * x),
                    ];
                    for (k, wk) in w.iter().enumerate() {
                        let i =
                            (i64::from(base[a]) + k as i64 - 1).clamp(0, i64::from(n) - 1) as u32;
                        per_axis[a][k] = (i, *wk);
                    }
                    counts[a] = 4;
                }
            }
        }
        let mut taps = [(0usize, 0.0f64); 64];
        let mut count = 0;
        for k in 0..counts[2] {
            for j in 0..counts[1] {
                for i in 0..counts[0] {
                    let (xi, wx) = per_axis[0][i];
                    let (yj, wy) = per_axis[1][j];
                    let (zk, wz) = per_axis[2][k];
                    taps[count] = (self.frame.index([xi, yj, zk]), wx * wy * wz);
                    count += 1;
                }
            }
        }
        (taps, count)
    }

    /// The taps' vectors blended for every direction with the validity
    /// rule (weights renormalised over the valid taps; the stored values
    /// with the plain weights when none is valid), whether every weighted
    /// tap was valid, and whether any was; `None` when the valid taps'
    /// weights sum to `least` or less (tricubic weights, whose negative
    /// lobes can cancel the positive ones, ask for a quarter; trilinear
    /// weights are positive and ask for none).
    fn blend(
        &self,
        taps: &[(usize, f64)],
        validity: Validity,
        least: f64,
        corner: &dyn Fn(usize) -> Option<Vectors>,
    ) -> Option<(Vectors, bool, bool)> {
        let respect = validity == Validity::Respect;
        let valid = |i: usize| self.valid.get(i).copied().unwrap_or(false);
        let valid_sum: f64 = taps
            .iter()
            .filter(|(i, _)| !respect || valid(*i))
            .map(|(_, w)| *w)
            .sum();
        let any_valid = taps.iter().any(|(i, w)| *w != 0.0 && valid(*i));
        // Taps that carry no weight (a point on a cell face) do not count
        // against validity.
        let all_valid = taps.iter().all(|(i, w)| *w == 0.0 || valid(*i));
        let renormalise = respect && any_valid;
        if renormalise && valid_sum <= least {
            return None;
        }
        let mut v = [[Vec3::ZERO; 3]; 6];
        for &(i, w) in taps {
            let w = if renormalise {
                if valid(i) {
                    w / valid_sum
                } else {
                    0.0
                }
            } else {
                w
            };
            if w == 0.0 {
                continue;
            }
            let Some(corner) = corner(i) else {
                continue;
            };
            for (vd, cd) in v.iter_mut().zip(&corner) {
                for (vc, cc) in vd.iter_mut().zip(cd) {
                    *vc += *cc * w as f32;
                }
            }
        }
        Some((v, all_valid, any_valid || !respect))
    }

    /// Bytes the grid holds in memory.
    pub fn bytes(&self) -> usize {
        self.vectors.len() * std::mem::size_of::<Vectors>() + self.valid.len()
    }
}

/// The irradiance per channel for unit normal `n` (the frame's axes) from
/// one point's six directions' vectors `v`.
pub fn reconstruct(v: &Vectors, n: DVec3, reconstruction: Reconstruction) -> [f32; 3] {
    match reconstruction {
        Reconstruction::Paper | Reconstruction::Balanced => {
            let nf = n.as_vec3();
            let mut e = [Vec3::ZERO; 3];
            for a in 0..3 {
                let d = if n[a] >= 0.0 { 2 * a } else { 2 * a + 1 };
                let w = match reconstruction {
                    Reconstruction::Paper => (n[a] * n[a]) as f32,
                    _ => n[a].abs() as f32,
                };
                for (ec, vc) in e.iter_mut().zip(&v[d]) {
                    *ec += *vc * w;
                }
            }
            e.map(|ec| nf.dot(ec).max(0.0))
        }
        Reconstruction::PaperCompact => reconstruct_compact(&compact_as_vectors(v), n),
        Reconstruction::Harmonics => {
            let fit = sh_fit();
            let y = sh_basis(n);
            let mut out = [0.0f32; 3];
            for (c, o) in out.iter_mut().enumerate() {
                let mut m = [0.0f64; 18];
                for d in 0..6 {
                    for j in 0..3 {
                        m[d * 3 + j] = f64::from(v[d][c][j]);
                    }
                }
                let mut e = 0.0;
                for k in 0..9 {
                    let coeff: f64 = (0..18).map(|i| fit[k][i] * m[i]).sum();
                    e += SH_BAND_SCALE[sh_band(k)] * y[k] * coeff;
                }
                *o = e.max(0.0) as f32;
            }
            out
        }
    }
}

/// A vertex's six directions in the compact form (format-spec 7.4, as
/// [`crate::format::CompactVector`] derives it: colours exact in `f16`,
/// the direction octahedral), as `[direction] = [colour, unit direction,
/// 0]` so that the interpolation of full vectors serves it unchanged.
pub fn compact_as_vectors(v: &Vectors) -> Vectors {
    v.map(|d| {
        let c = crate::format::CompactVector::from_rgb_vectors(d.map(|c| c.to_array()));
        [
            Vec3::from(c.colour),
            Vec3::from(crate::format::oct::decode(c.direction)),
            Vec3::ZERO,
        ]
    })
}

/// The paper's reconstruction from interpolated compact vectors `v` (see
/// [`compact_as_vectors`]; the direction is renormalised, interpolation
/// having shortened it): `E_c = Σ_i n_i² colour_{d_i, c} u_{d_i}`,
/// irradiance `max(0, n · E_c)`, `d_i` the direction the sign of `n_i`
/// picks.
fn reconstruct_compact(v: &Vectors, n: DVec3) -> [f32; 3] {
    let nf = n.as_vec3();
    let mut e = [0.0f32; 3];
    for a in 0..3 {
        let d = if n[a] >= 0.0 { 2 * a } else { 2 * a + 1 };
        let w = (n[a] * n[a]) as f32;
        let along = nf.dot(v[d][1].normalize_or_zero());
        for (ec, c) in e.iter_mut().zip(v[d][0].to_array()) {
            *ec += w * c * along;
        }
    }
    e.map(|x| x.max(0.0))
}

/// The irradiance coefficients of a vertex for the `harmonics`
/// reconstruction, `[k][channel]`: the least-squares band-0..2 radiance
/// coefficients of its 18 moments a channel times the clamped cosine's
/// band scale, so that the irradiance at unit `n` (frame axes) is
/// `max(0, Σ_k Y_k(n) c_k)`. The map is linear, so interpolating these
/// equals fitting the interpolated vectors: what the GPU stores and
/// filters in place of the 54 scalars.
pub fn harmonic_coefficients(v: &Vectors) -> [[f32; 3]; 9] {
    let fit = sh_fit();
    let mut out = [[0.0f32; 3]; 9];
    for c in 0..3 {
        let mut m = [0.0f64; 18];
        for d in 0..6 {
            for j in 0..3 {
                m[d * 3 + j] = f64::from(v[d][c][j]);
            }
        }
        for (k, o) in out.iter_mut().enumerate() {
            let coeff: f64 = (0..18).map(|i| fit[k][i] * m[i]).sum();
            o[c] = (SH_BAND_SCALE[sh_band(k)] * coeff) as f32;
        }
    }
    out
}

/// The nine real spherical harmonics of bands 0 to 2 at unit `d`.
fn sh_basis(d: DVec3) -> [f64; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        0.282_094_791_773_878_1,
        0.488_602_511_902_919_9 * y,
        0.488_602_511_902_919_9 * z,
        0.488_602_511_902_919_9 * x,
        1.092_548_430_592_079 * x * y,
        1.092_548_430_592_079 * y * z,
        0.315_391_565_252_520_05 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079 * x * z,
        0.546_274_215_296_039_5 * (x * x - y * y),
    ]
}

fn sh_band(k: usize) -> usize {
    match k {
        0 => 0,
        1..=3 => 1,
        _ => 2,
    }
}

/// The clamped cosine's band scales (Ramamoorthi and Hanrahan 2001): the
/// irradiance of radiance `Σ c_k Y_k` is `Σ A_l c_k Y_k(n)`.
const SH_BAND_SCALE: [f64; 3] = [
    std::f64::consts::PI,
    2.0 * std::f64::consts::PI / 3.0,
    std::f64::consts::PI / 4.0,
];

/// The least-squares map from a point's 18 moments per channel
/// (`m[3 d + j] = ∫_{H(d)} L ω_j dω`) to the radiance's nine band-0..2
/// harmonic coefficients: `(Mᵀ M)⁻¹ Mᵀ`, with `M[3 d + j][k] = ∫_{H(d)}
/// Y_k ω_j dω` by midpoint quadrature (1024 x 2048 cells, error under
/// 1e-6). Computed once.
fn sh_fit() -> &'static [[f64; 18]; 9] {
    static FIT: std::sync::OnceLock<[[f64; 18]; 9]> = std::sync::OnceLock::new();
    FIT.get_or_init(|| {
        let (nt, np) = (1024usize, 2048usize);
        let mut m = [[0.0f64; 9]; 18];
        for it in 0..nt {
            let theta = std::f64::consts::PI * (it as f64 + 0.5) / nt as f64;
            let dw = (std::f64::consts::PI / nt as f64)
                * (2.0 * std::f64::consts::PI / np as f64)
                * theta.sin();
            for ip in 0..np {
                let phi = 2.0 * std::f64::consts::PI * (ip as f64 + 0.5) / np as f64;
                let w = DVec3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                );
                let y = sh_basis(w);
                for a in 0..3 {
                    let d = if w[a] > 0.0 { 2 * a } else { 2 * a + 1 };
                    for j in 0..3 {
                        for k in 0..9 {
                            m[d * 3 + j][k] += y[k] * w[j] * dw;
                        }
                    }
                }
            }
        }
        // Normal equations, solved by Gauss-Jordan elimination (MᵀM is
        // symmetric positive definite: the moments determine bands 0-2).
        let mut a = [[0.0f64; 27]; 9];
        for r in 0..9 {
            for c in 0..9 {
                a[r][c] = (0..18).map(|i| m[i][r] * m[i][c]).sum();
            }
            for i in 0..18 {
                a[r][9 + i] = m[i][r];
            }
        }
        for col in 0..9 {
            let pivot = (col..9)
                .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
                .unwrap_or(col);
            a.swap(col, pivot);
            let d = a[col][col];
            for x in a[col].iter_mut() {
                *x /= d;
            }
            for r in 0..9 {
                if r != col {
                    let f = a[r][col];
                    if f != 0.0 {
                        let row = a[col];
                        for (x, y) in a[r].iter_mut().zip(row.iter()) {
                            *x -= f * y;
                        }
                    }
                }
            }
        }
        let mut fit = [[0.0f64; 18]; 9];
        for r in 0..9 {
            fit[r].copy_from_slice(&a[r][9..]);
        }
        fit
    })
}

/// The signed axis direction `d` (0..6) as a vector in the frame's axes.
pub fn direction(d: usize) -> Vec3 {
    let mut v = Vec3::ZERO;
    v[d / 2] = if d.is_multiple_of(2) { 1.0 } else { -1.0 };
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(dims: [u32; 3]) -> Frame {
        Frame {
            origin: DVec3::new(1.0, 2.0, 3.0),
            axes: [DVec3::X, DVec3::Y, DVec3::Z],
            spacing: [0.5, 0.25, 1.0],
            dims,
        }
    }

    /// Every vertex valid, vectors from `f(position)`.
    fn grid_of(frame: Frame, f: impl Fn(DVec3) -> Vectors) -> Grid {
        let n = frame.vertex_count();
        let vectors = (0..n).map(|i| f(frame.position(frame.coords(i)))).collect();
        Grid {
            object: "o".into(),
            frame,
            valid: vec![true; n],
            vectors,
        }
    }

    /// A field where direction `d`'s vectors are `π L d` (a constant
    /// environment of radiance L).
    fn uniform(l: [f32; 3]) -> Vectors {
        std::array::from_fn(|d| l.map(|c| direction(d) * (std::f32::consts::PI * c)))
    }

    #[test]
    fn axis_aligned_normals_read_their_own_direction_exactly() {
        let g = grid_of(frame([3, 4, 2]), |_| uniform([1.0, 2.0, 3.0]));
        for d in 0..6 {
            let n = direction(d).as_dvec3();
            let e = g.irradiance(DVec3::new(1.3, 2.4, 3.7), n);
            for (c, want) in [1.0f32, 2.0, 3.0].iter().enumerate() {
                let want = std::f32::consts::PI * want;
                assert!(
                    (e.irradiance[c] - want).abs() < 1e-5 * want,
                    "{d}: {:?}",
                    e.irradiance
                );
            }
            assert!(e.all_valid);
        }
    }

    #[test]
    fn balanced_is_exact_under_uniform_light_at_any_normal_paper_at_axes() {
        let g = grid_of(frame([2, 2, 2]), |_| uniform([1.0; 3]));
        let pi = std::f32::consts::PI;
        let p = DVec3::new(1.2, 2.1, 3.5);
        for n in [
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.3, -0.5, 0.8),
            DVec3::X,
        ] {
            let n = n.normalize();
            let b = g
                .irradiance_with(
                    p,
                    n,
                    Lookup {
                        reconstruction: Reconstruction::Balanced,
                        ..Lookup::default()
                    },
                )
                .irradiance[0];
            assert!((b - pi).abs() < 1e-5, "balanced at {n}: {b}");
            let paper = g
                .irradiance_with(
                    p,
                    n,
                    Lookup {
                        reconstruction: Reconstruction::Paper,
                        ..Lookup::default()
                    },
                )
                .irradiance[0];
            let want: f64 = (0..3).map(|i| n[i].abs().powi(3)).sum::<f64>() * std::f64::consts::PI;
            assert!(
                (f64::from(paper) - want).abs() < 1e-5,
                "paper at {n}: {paper} against {want}"
            );
        }
    }

    /// The six hemispheres' moments of a radiance `f` (by quadrature), and
    /// its exact irradiance at `n`.
    fn moments_and_irradiance(f: impl Fn(DVec3) -> f64, n: DVec3) -> (Vectors, f64) {
        let (nt, np) = (400usize, 800usize);
        let mut v = [[Vec3::ZERO; 3]; 6];
        let mut e = 0.0;
        let mut acc = [DVec3::ZERO; 6];
        for it in 0..nt {
            let th = std::f64::consts::PI * (it as f64 + 0.5) / nt as f64;
            let dw = (std::f64::consts::PI / nt as f64)
                * (2.0 * std::f64::consts::PI / np as f64)
                * th.sin();
            for ip in 0..np {
                let ph = 2.0 * std::f64::consts::PI * (ip as f64 + 0.5) / np as f64;
                let w = DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                let l = f(w);
                for a in 0..3 {
                    let d = if w[a] > 0.0 { 2 * a } else { 2 * a + 1 };
                    acc[d] += w * (l * dw);
                }
                e += l * n.dot(w).max(0.0) * dw;
            }
        }
        for d in 0..6 {
            v[d] = [acc[d].as_vec3(); 3];
        }
        (v, e)
    }

    #[test]
    fn harmonics_are_exact_for_band_two_radiance_at_any_normal() {
        let f = |w: DVec3| 1.0 + 0.5 * w.x - 0.3 * w.z + 0.4 * w.x * w.y + 0.2 * (w.z * w.z - 0.3);
        for n in [
            DVec3::Z,
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(-0.2, 0.7, -0.4),
        ] {
            let n = n.normalize();
            let (v, want) = moments_and_irradiance(f, n);
            let got = f64::from(reconstruct(&v, n, Reconstruction::Harmonics)[0]);
            assert!(
                (got - want).abs() < 2e-4 * want,
                "{n}: {got} against {want}"
            );
        }
    }

    #[test]
    fn paper_compact_equals_paper_where_the_channels_are_parallel() {
        // Per direction one tilted unit direction shared by the channels
        // and every vertex, magnitudes linear in position and per channel:
        // the compact form loses only its f16 colours (2^-11 relative) and
        // octahedral directions (under 1e-4 rad, format::oct).
        let dirs: [Vec3; 6] = std::array::from_fn(|d| {
            (direction(d) + Vec3::new(0.2, -0.1, 0.15) * (d as f32 + 1.0) / 6.0).normalize()
        });
        let field = |p: DVec3| -> Vectors {
            let s = (0.3 * p.x - 0.2 * p.y + 0.4 * p.z + 2.0) as f32;
            std::array::from_fn(|d| [dirs[d] * s, dirs[d] * (1.5 * s), dirs[d] * (0.25 * s)])
        };
        let g = grid_of(frame([3, 4, 3]), field);
        let with = |r| Lookup {
            reconstruction: r,
            ..Lookup::default()
        };
        for (p, n) in [
            (DVec3::new(1.3, 2.4, 3.7), DVec3::new(1.0, 1.0, 1.0)),
            (DVec3::new(1.9, 2.1, 4.2), DVec3::new(-0.3, 0.8, -0.5)),
            (DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.1, -0.2, 0.97)),
        ] {
            let n = n.normalize();
            let paper = g.irradiance_with(p, n, with(Reconstruction::Paper));
            let compact = g.irradiance_with(p, n, with(Reconstruction::PaperCompact));
            let v = field(p);
            let pairs = paper.irradiance.iter().zip(&compact.irradiance);
            for (c, (&a, &b)) in pairs.enumerate() {
                // |n · E| ≤ Σ n_i² |v_{d_i}|: the scale both errors apply to.
                let scale: f32 = (0..3)
                    .map(|a| {
                        let d = if n[a] >= 0.0 { 2 * a } else { 2 * a + 1 };
                        (n[a] * n[a]) as f32 * v[d][c].length()
                    })
                    .sum();
                let tol = scale * (2f32.powi(-11) + 1e-4) + 1e-6;
                assert!((a - b).abs() <= tol, "{p} {n} channel {c}: {a} against {b}");
            }
        }
    }

    #[test]
    fn harmonic_coefficients_give_the_harmonics_reconstruction() {
        let f = |w: DVec3| 1.0 + 0.5 * w.x - 0.3 * w.z + 0.4 * w.x * w.y;
        let (v, _) = moments_and_irradiance(f, DVec3::Z);
        let c = harmonic_coefficients(&v);
        for n in [DVec3::Z, DVec3::new(0.6, -0.64, 0.48), -DVec3::X] {
            let y = sh_basis(n);
            let got: f64 = (0..9).map(|k| y[k] * f64::from(c[k][0])).sum();
            let want = f64::from(reconstruct(&v, n, Reconstruction::Harmonics)[0]);
            // f32 coefficients: a few ulps of the largest term.
            assert!(
                (got.max(0.0) - want).abs() < 1e-5 * want.abs().max(1.0),
                "{n}: {got} {want}"
            );
        }
    }

    #[test]
    fn tricubic_reproduces_a_quadratic_field_inside_the_grid() {
        let field = |p: DVec3| -> Vectors {
            let s = (0.3 * p.x * p.x - 0.7 * p.y + 0.2 * p.z * p.y + 2.0) as f32;
            std::array::from_fn(|d| [direction(d) * s; 3])
        };
        let g = grid_of(frame([6, 7, 5]), field);
        let cubic = Lookup {
            interpolation: Interpolation::Tricubic,
            ..Lookup::default()
        };
        // Away from the boundary (where indices clamp), Catmull-Rom is
        // exact for quadratics.
        for p in [DVec3::new(2.1, 2.6, 4.3), DVec3::new(1.9, 2.9, 4.9)] {
            let want = field(p)[4][0].z;
            let e = g.irradiance_with(p, DVec3::Z, cubic);
            assert!(
                (e.irradiance[0] - want).abs() < 1e-4,
                "{p}: {} against {want}",
                e.irradiance[0]
            );
        }
    }

    #[test]
    fn trilinear_reproduces_a_linear_field() {
        // Vectors linear in position: trilinear interpolation is exact.
        let field = |p: DVec3| -> Vectors {
            let s = (0.3 * p.x - 0.7 * p.y + 1.1 * p.z + 2.0) as f32;
            std::array::from_fn(|d| {
                [
                    direction(d) * s,
                    direction(d) * 2.0 * s,
                    direction(d) * 3.0 * s,
                ]
            })
        };
        let g = grid_of(frame([4, 5, 3]), field);
        for p in [
            DVec3::new(1.1, 2.3, 3.2),
            DVec3::new(2.2, 2.9, 4.9),
            DVec3::new(1.0, 2.0, 3.0),
        ] {
            let want = field(p)[4][0].z;
            let e = g.irradiance(p, DVec3::Z);
            assert!(
                (e.irradiance[0] - want).abs() < 1e-5,
                "{p}: {} against {want}",
                e.irradiance[0]
            );
        }
    }

    #[test]
    fn invalid_corners_are_left_out_and_the_weights_renormalised() {
        let mut g = grid_of(frame([2, 2, 2]), |_| uniform([1.0; 3]));
        // A poisoned corner: huge values, marked invalid.
        g.valid[0] = false;
        g.vectors[0] = uniform([1000.0; 3]);
        let e = g.irradiance(DVec3::new(1.1, 2.1, 3.1), DVec3::Z);
        assert!((e.irradiance[0] - std::f32::consts::PI).abs() < 1e-5);
        assert!(!e.all_valid && e.any_valid);
        // One valid corner of little weight (the point near the opposite
        // corner) still decides alone: regression test, such points read
        // zero when a tricubic-only threshold applied to trilinear too.
        let mut g1 = grid_of(frame([2, 2, 2]), |_| uniform([1.0; 3]));
        g1.valid = vec![false; 8];
        g1.valid[0] = true;
        let e = g1.irradiance(DVec3::new(1.45, 2.24, 3.95), DVec3::Z);
        assert!(
            (e.irradiance[0] - std::f32::consts::PI).abs() < 1e-4,
            "{e:?}"
        );
        // No valid corner: the stored (dilated) values, plainly weighted.
        g.valid = vec![false; 8];
        g.vectors = vec![uniform([2.0; 3]); 8];
        let e = g.irradiance(DVec3::new(1.1, 2.1, 3.1), DVec3::Z);
        assert!((e.irradiance[0] - 2.0 * std::f32::consts::PI).abs() < 1e-4);
        assert!(!e.any_valid);
    }

    #[test]
    fn a_two_by_two_by_two_grid_and_a_one_vertex_2d_grid_interpolate() {
        let g = grid_of(frame([2, 2, 2]), |_| uniform([1.0; 3]));
        let e = g.irradiance(DVec3::new(100.0, -50.0, 3.5), -DVec3::X);
        assert!(
            (e.irradiance[0] - std::f32::consts::PI).abs() < 1e-5,
            "clamped outside: {e:?}"
        );
        // A 1 x 1 2D grid: one vertex, every point reads it.
        let g = grid_of(frame([1, 1, 1]), |_| uniform([1.0; 3]));
        let e = g.irradiance(DVec3::new(7.0, 7.0, 7.0), DVec3::Z);
        assert!(
            (e.irradiance[0] - std::f32::consts::PI).abs() < 1e-5,
            "{e:?}"
        );
    }
}
