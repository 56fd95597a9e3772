//! Shared helpers of the PLY tests: collecting a source's batches, reading
//! the shared data, writing small PLY files in all three encodings.
#![allow(dead_code)]

use ivga::pipeline::{self, Config, NoProgress};
use ivga::scan::ply::PlySource;
use ivga::scan::{Batch, NormalSource, Rejects, ScanSource};
use ivga::Result;

/// Everything a source delivered, concatenated in file order.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Collected {
    pub first_rows: Vec<u64>,
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub sources: Vec<NormalSource>,
    pub colors: Vec<[u8; 4]>,
    pub triangles: Vec<[u32; 3]>,
    pub rejects: Rejects,
    pub rejected_faces: u64,
}

impl Collected {
    fn add(&mut self, batch: Batch) {
        match batch {
            Batch::Points(p) => {
                self.first_rows.push(p.first_row);
                self.positions.extend_from_slice(&p.positions);
                self.normals.extend_from_slice(&p.normals);
                self.sources.extend_from_slice(&p.normal_source);
                self.colors.extend_from_slice(&p.colors);
                self.rejects.add(&p.rejects);
            }
            Batch::Faces(f) => {
                self.triangles.extend_from_slice(&f.triangles);
                self.rejected_faces += f.rejected_faces;
            }
        }
    }

    /// The same data without span boundaries (for comparing cuts).
    pub fn merged(mut self) -> Self {
        self.first_rows.clear();
        self
    }

    /// Bit patterns, so that NaN-free data compares exactly.
    pub fn bits(&self) -> (Vec<[u64; 3]>, Vec<[u32; 3]>) {
        (
            self.positions.iter().map(|p| p.map(f64::to_bits)).collect(),
            self.normals.iter().map(|n| n.map(f32::to_bits)).collect(),
        )
    }
}

/// Collects through `pipeline::run` (which cuts spans of at least 4 KiB).
pub fn run(src: &dyn ScanSource, chunk_bytes: usize) -> Result<Collected> {
    let mut out = Collected::default();
    let cfg = Config {
        chunk_bytes,
        window: 4,
    };
    pipeline::run(src, &cfg, &NoProgress, |_, b| {
        out.add(b);
        Ok(())
    })?;
    Ok(out)
}

/// Collects by iterating `chunks` and `parse` directly, with any span size.
pub fn walk(src: &dyn ScanSource, target: usize) -> Result<Collected> {
    let mut out = Collected::default();
    for span in src.chunks(target) {
        out.add(src.parse(&span?)?);
    }
    Ok(out)
}

#[path = "../common/mod.rs"]
mod common;
pub use common::shared;

pub fn open(rel: &str) -> PlySource {
    let p = shared(rel);
    PlySource::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

pub fn from_bytes(bytes: &[u8]) -> Result<PlySource> {
    PlySource::from_bytes("test.ply", bytes.to_vec())
}

/// A tiny xorshift64* generator, so that tests need no RNG crate.
pub struct XorShift(pub u64);

impl XorShift {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The encodings a test file can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Enc {
    Ascii,
    Le,
    Be,
}

pub const ALL: [Enc; 3] = [Enc::Ascii, Enc::Le, Enc::Be];

/// A property value to write.
#[derive(Debug, Clone)]
pub enum Val {
    F32(f32),
    F64(f64),
    U8(u8),
    I32(i32),
    U16(u16),
    /// A list: count type name, item type name, items.
    List(&'static str, &'static str, Vec<i64>),
}

/// An element to write: name, [(type, property name)], rows.
pub type ElementData<'a> = (&'a str, Vec<(&'a str, &'a str)>, Vec<Vec<Val>>);

/// A PLY writer for tests.
pub fn write(enc: Enc, comments: &[&str], elements: &[ElementData]) -> Vec<u8> {
    let mut out = Vec::new();
    let fmt = match enc {
        Enc::Ascii => "ascii",
        Enc::Le => "binary_little_endian",
        Enc::Be => "binary_big_endian",
    };
    out.extend_from_slice(format!("ply\nformat {fmt} 1.0\n").as_bytes());
    for c in comments {
        out.extend_from_slice(format!("{c}\n").as_bytes());
    }
    for (name, props, rows) in elements {
        out.extend_from_slice(format!("element {name} {}\n", rows.len()).as_bytes());
        for (ty, pname) in props {
            out.extend_from_slice(format!("property {ty} {pname}\n").as_bytes());
        }
    }
    out.extend_from_slice(b"end_header\n");
    for (_, _, rows) in elements {
        for row in rows {
            let mut words = Vec::new();
            for v in row {
                match enc {
                    Enc::Ascii => match v {
                        Val::F32(x) => words.push(format!("{x:?}")),
                        Val::F64(x) => words.push(format!("{x:?}")),
                        Val::U8(x) => words.push(x.to_string()),
                        Val::I32(x) => words.push(x.to_string()),
                        Val::U16(x) => words.push(x.to_string()),
                        Val::List(_, _, items) => {
                            words.push(items.len().to_string());
                            words.extend(items.iter().map(|i| i.to_string()));
                        }
                    },
                    Enc::Le | Enc::Be => {
                        let be = enc == Enc::Be;
                        let mut put = |le: &[u8], bebytes: &[u8]| {
                            out.extend_from_slice(if be { bebytes } else { le })
                        };
                        match v {
                            Val::F32(x) => put(&x.to_le_bytes(), &x.to_be_bytes()),
                            Val::F64(x) => put(&x.to_le_bytes(), &x.to_be_bytes()),
                            Val::U8(x) => put(&[*x], &[*x]),
                            Val::I32(x) => put(&x.to_le_bytes(), &x.to_be_bytes()),
                            Val::U16(x) => put(&x.to_le_bytes(), &x.to_be_bytes()),
                            Val::List(ct, it, items) => {
                                scalar(&mut put, ct, items.len() as i64);
                                for &i in items {
                                    scalar(&mut put, it, i);
                                }
                            }
                        }
                    }
                }
            }
            if enc == Enc::Ascii {
                out.extend_from_slice(words.join(" ").as_bytes());
                out.push(b'\n');
            }
        }
    }
    out
}

fn scalar(put: &mut impl FnMut(&[u8], &[u8]), ty: &str, v: i64) {
    match ty {
        "uchar" | "uint8" => put(&[v as u8], &[v as u8]),
        "char" | "int8" => put(&[v as i8 as u8], &[v as i8 as u8]),
        "short" | "int16" => put(&(v as i16).to_le_bytes(), &(v as i16).to_be_bytes()),
        "ushort" | "uint16" => put(&(v as u16).to_le_bytes(), &(v as u16).to_be_bytes()),
        "int" | "int32" => put(&(v as i32).to_le_bytes(), &(v as i32).to_be_bytes()),
        "uint" | "uint32" => put(&(v as u32).to_le_bytes(), &(v as u32).to_be_bytes()),
        other => panic!("test writer: no list type {other}"),
    }
}
