//! Stanford `.conf` registered scan sets -> point batches in one frame.
//!
//! Input: a Stanford 3D Scanning Repository / Scanalyze `.conf` file, one
//! directive per line: `bmesh FILE tx ty tz qx qy qz qw` (a member scan and
//! the rigid motion that takes it into the common frame), `mesh FILE ...`
//! (read exactly like `bmesh`: ivga assumes Scanalyze gives it the same
//! fields), `camera tx ty tz qx qy qz qw` (a viewpoint: accepted, ignored),
//! blank lines and `#` comments. Members are opened with [`crate::scan::open`]
//! relative to the `.conf`'s directory. Output: every member's batches, in
//! member order, with positions (f64) and normals moved by that member's
//! transform; faces pass through (their indices refer to the member's rows).
//!
//! The transform convention is [`Convention::STANFORD`], `p' = R(q)^T p + t`
//! with `q = (qx, qy, qz, qw)`, found empirically on the bunny range scans
//! (see its docs and the `bunny_alignment` test): of the eight readings of
//! the seven numbers, it is the one under which the scans overlap best.
//!
//! Memory bound: the `.conf` text (at most [`MAX_CONF_BYTES`]) while
//! opening, then one [`Rigid`] (96 bytes) per member on top of what each
//! member source holds (see the member readers); batches are transformed in
//! place. Threads: `open` on the caller's thread; `parse` is reentrant and
//! runs on any number of pipeline workers, delegating to the member.

use std::path::{Path, PathBuf};

use crate::error::{show_bytes, Error, Location, Result};
use crate::scan::{Batch, ChunkSpan, Encoding, OpenOptions, ScanInfo, ScanSource};

/// A `.conf` larger than this is not a list of scans.
pub const MAX_CONF_BYTES: u64 = 4 << 20;

/// Members per set at most (each holds an open, mapped file).
pub const MAX_MEMBERS: usize = 4096;

/// A quaternion whose norm is within this of 1 is renormalised; beyond it
/// the line is rejected. The Stanford files print 6 significant digits, so
/// their norms are off by at most about `1e-6`; 1e-3 leaves room for hand-edited
/// files while catching a mistyped digit.
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// How the seven numbers `tx ty tz q0 q1 q2 q3` of a `.conf` line become a
/// rigid motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Convention {
    /// The quaternion is written `qx qy qz qw` (scalar last), else
    /// `qw qx qy qz`.
    pub scalar_last: bool,
    /// The rotation used is the quaternion's inverse (its transpose).
    pub inverse: bool,
    /// `p' = M p + t` (translate after rotating), else `p' = M (p - t)`.
    pub translate_after: bool,
}

impl Convention {
    /// The reading of Stanford's `.conf` files: scalar-last quaternion
    /// `qx qy qz qw`, and `p' = R(q)^T p + t`, i.e. the member is rotated by
    /// the quaternion's inverse, then translated. Chosen empirically: on
    /// `bun000/045/090` it is the one of the eight readings under which the
    /// scans overlap (67% of points within three spacings of another scan,
    /// against at most 15% for any other reading); the `bunny_alignment`
    /// test asserts that it stays the best.
    pub const STANFORD: Convention = Convention {
        scalar_last: true,
        inverse: true,
        translate_after: true,
    };

    /// All eight readings, for the empirical check.
    pub fn all() -> [Convention; 8] {
        let mut out = [Convention::STANFORD; 8];
        for (k, c) in out.iter_mut().enumerate() {
            *c = Convention {
                scalar_last: k & 1 == 0,
                inverse: k & 2 != 0,
                translate_after: k & 4 == 0,
            };
        }
        out
    }
}

/// A rigid motion `p' = rotation * p + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Row-major rotation matrix.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

impl Rigid {
    pub const IDENTITY: Rigid = Rigid {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// From a `.conf` line's numbers; `q` must be of unit norm.
    pub fn from_conf(t: [f64; 3], q: [f64; 4], conv: Convention) -> Rigid {
        let [x, y, z, w] = if conv.scalar_last {
            q
        } else {
            [q[1], q[2], q[3], q[0]]
        };
        // The rotation matrix of a unit quaternion (Shoemake 1985).
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        let m = if conv.inverse { transpose(r) } else { r };
        let translation = if conv.translate_after {
            t
        } else {
            let mt = mul(&m, t);
            [-mt[0], -mt[1], -mt[2]]
        };
        Rigid {
            rotation: m,
            translation,
        }
    }

    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = mul(&self.rotation, p);
        [
            r[0] + self.translation[0],
            r[1] + self.translation[1],
            r[2] + self.translation[2],
        ]
    }

    /// Rotates a normal (rigid motions keep normals unit and need no
    /// inverse transpose).
    pub fn apply_normal(&self, n: [f32; 3]) -> [f32; 3] {
        let r = mul(&self.rotation, [n[0] as f64, n[1] as f64, n[2] as f64]);
        [r[0] as f32, r[1] as f32, r[2] as f32]
    }
}

fn transpose(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

fn mul(m: &[[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2],
        m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2],
        m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2],
    ]
}

/// One `bmesh`/`mesh` line of a `.conf`, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfEntry {
    /// The member file as written (relative to the `.conf`'s directory).
    pub file: String,
    /// 1-based line in the `.conf`.
    pub line: u64,
    pub translation: [f64; 3],
    /// The four quaternion numbers as written, renormalised to unit norm.
    pub quaternion: [f64; 4],
}

/// What a `.conf` file says: its member lines and its comment and camera
/// lines (verbatim).
#[derive(Debug, Clone, Default)]
pub struct ConfFile {
    pub entries: Vec<ConfEntry>,
    pub comments: Vec<String>,
}

impl ConfFile {
    /// Parses `.conf` text; `path` is used in messages.
    pub fn parse(path: &Path, text: &[u8]) -> Result<ConfFile> {
        let mut out = ConfFile::default();
        for (k, raw) in text.split(|&b| b == b'\n').enumerate() {
            let line = k as u64 + 1;
            let at = Location::Line(line);
            let raw = std::str::from_utf8(raw)
                .map_err(|_| Error::parse(path, at, "a line of UTF-8 text", show_bytes(raw, 60)))?;
            let content = raw.split('#').next().unwrap_or_default().trim();
            if content.is_empty() {
                if !raw.trim().is_empty() {
                    out.comments.push(raw.trim().to_string());
                }
                continue;
            }
            let tokens: Vec<&str> = content.split_whitespace().collect();
            match tokens.first().copied() {
                Some("camera") => out.comments.push(content.to_string()),
                Some(kw @ ("bmesh" | "mesh")) => {
                    if tokens.len() != 9 {
                        return Err(Error::parse(
                            path,
                            at,
                            format!("{kw} FILE tx ty tz qx qy qz qw (9 tokens)"),
                            format!(
                                "{} tokens: {}",
                                tokens.len(),
                                show_bytes(content.as_bytes(), 80)
                            ),
                        ));
                    }
                    if out.entries.len() >= MAX_MEMBERS {
                        return Err(Error::TooLarge {
                            path: path.to_path_buf(),
                            at,
                            what: "member scans in one .conf".into(),
                            claimed: out.entries.len() as u64 + 1,
                            limit: MAX_MEMBERS as u64,
                        });
                    }
                    let mut v = [0f64; 7];
                    const NAMES: [&str; 7] = ["tx", "ty", "tz", "qx", "qy", "qz", "qw"];
                    for ((slot, tok), name) in v.iter_mut().zip(tokens.iter().skip(2)).zip(NAMES) {
                        *slot = tok
                            .parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| {
                                Error::parse(
                                    path,
                                    at,
                                    format!("a finite number for {name}"),
                                    show_bytes(tok.as_bytes(), 40),
                                )
                            })?;
                    }
                    let q = [v[3], v[4], v[5], v[6]];
                    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                    if norm == 0.0 {
                        return Err(Error::parse(
                            path,
                            at,
                            "a non-zero rotation quaternion",
                            "0 0 0 0",
                        ));
                    }
                    if (norm - 1.0).abs() > QUATERNION_TOLERANCE {
                        return Err(Error::parse(
                            path,
                            at,
                            format!("a unit rotation quaternion (norm within {QUATERNION_TOLERANCE} of 1)"),
                            format!("norm {norm}"),
                        ));
                    }
                    out.entries.push(ConfEntry {
                        file: tokens.get(1).copied().unwrap_or_default().to_string(),
                        line,
                        translation: [v[0], v[1], v[2]],
                        quaternion: q.map(|x| x / norm),
                    });
                }
                _ => {
                    return Err(Error::parse(
                        path,
                        at,
                        "a camera, bmesh or mesh line",
                        show_bytes(content.as_bytes(), 60),
                    ))
                }
            }
        }
        if out.entries.is_empty() {
            return Err(Error::parse(
                path,
                Location::File,
                "at least one bmesh or mesh line",
                "none",
            ));
        }
        Ok(out)
    }
}

struct Member {
    source: Box<dyn ScanSource>,
    transform: Rigid,
}

/// An opened `.conf`: every member open, transforms ready.
pub struct ConfSet {
    info: ScanInfo,
    members: Vec<Member>,
}

impl ConfSet {
    pub fn open(path: &Path, opts: &OpenOptions) -> Result<Self> {
        Self::open_with(path, opts, Convention::STANFORD)
    }

    /// Opens with another transform convention (to compare conventions).
    pub fn open_with(path: &Path, opts: &OpenOptions, conv: Convention) -> Result<Self> {
        // A regular file, opened without blocking (a FIFO would hang the
        // read below); see `pipeline::inputs`.
        let file = crate::pipeline::inputs::open_regular(path)?;
        let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if len > MAX_CONF_BYTES {
            return Err(Error::TooLarge {
                path: path.to_path_buf(),
                at: Location::File,
                what: ".conf file size".into(),
                claimed: len,
                limit: MAX_CONF_BYTES,
            });
        }
        let mut text = Vec::with_capacity(len as usize);
        std::io::Read::read_to_end(&mut std::io::Read::take(file, MAX_CONF_BYTES), &mut text)
            .map_err(|e| Error::io(path, e))?;
        let conf = ConfFile::parse(path, &text)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut members = Vec::with_capacity(conf.entries.len());
        for e in &conf.entries {
            let member_path = dir.join(&e.file);
            let at = Location::Line(e.line);
            let is_conf = member_path
                .extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| x.eq_ignore_ascii_case("conf"));
            if is_conf {
                return Err(Error::Unsupported {
                    path: path.to_path_buf(),
                    at,
                    what: format!(
                        "member {} is itself a .conf (nested sets are not read)",
                        e.file
                    ),
                });
            }
            if !member_path.is_file() {
                return Err(Error::parse(
                    path,
                    at,
                    "a member scan file",
                    format!("{} does not exist or is not a file", member_path.display()),
                ));
            }
            members.push(Member {
                source: crate::scan::open(&member_path, opts)?,
                transform: Rigid::from_conf(e.translation, e.quaternion, conv),
            });
        }
        let infos: Vec<ScanInfo> = members.iter().map(|m| m.source.info().clone()).collect();
        let sum = |f: fn(&ScanInfo) -> Option<u64>| infos.iter().map(f).sum::<Option<u64>>();
        let mut layouts: Vec<&str> = infos.iter().map(|i| i.layout.as_str()).collect();
        layouts.dedup();
        let info = ScanInfo {
            path: path.to_path_buf(),
            encoding: Encoding::RegisteredSet,
            // The members' bytes: what a progress bar over the set counts.
            file_bytes: infos.iter().map(|i| i.file_bytes).sum(),
            elements: Vec::new(),
            declared_points: sum(|i| i.declared_points),
            declared_faces: sum(|i| i.declared_faces),
            has_normals: infos.iter().any(|i| i.has_normals),
            has_colors: infos.iter().any(|i| i.has_colors),
            layout: layouts.join(" | "),
            comments: conf.comments,
            members: infos,
        };
        Ok(ConfSet { info, members })
    }

    /// The member files' paths, in member order.
    pub fn member_paths(&self) -> Vec<PathBuf> {
        self.info.members.iter().map(|i| i.path.clone()).collect()
    }

    /// Member `k`'s transform into the common frame.
    pub fn transform(&self, k: usize) -> Option<Rigid> {
        self.members.get(k).map(|m| m.transform)
    }
}

impl ScanSource for ConfSet {
    fn info(&self) -> &ScanInfo {
        &self.info
    }

    /// The members' spans in member order, each with `member` set to the
    /// member's index.
    fn chunks(
        &self,
        target_bytes: usize,
    ) -> Box<dyn Iterator<Item = Result<ChunkSpan>> + Send + '_> {
        Box::new(self.members.iter().enumerate().flat_map(move |(k, m)| {
            m.source.chunks(target_bytes).map(move |span| {
                span.map(|mut s| {
                    s.member = k;
                    s
                })
            })
        }))
    }

    fn parse(&self, span: &ChunkSpan) -> Result<Batch> {
        let member = self.members.get(span.member).ok_or_else(|| {
            Error::Invalid(format!(
                "{}: span names member {} of {}",
                self.info.path.display(),
                span.member,
                self.members.len()
            ))
        })?;
        let inner = ChunkSpan {
            member: 0,
            ..span.clone()
        };
        let mut batch = member.source.parse(&inner)?;
        if let Batch::Points(points) = &mut batch {
            let t = &member.transform;
            for p in &mut points.positions {
                *p = t.apply(*p);
            }
            for n in &mut points.normals {
                *n = t.apply_normal(*n);
            }
        }
        Ok(batch)
    }

    fn release(&self, member: usize, offset: u64) {
        if let Some(m) = self.members.get(member) {
            m.source.release(0, offset);
        }
    }

    fn check_intact(&self) -> Result<()> {
        self.members
            .iter()
            .try_for_each(|m| m.source.check_intact())
    }
}

#[cfg(test)]
mod tests;
