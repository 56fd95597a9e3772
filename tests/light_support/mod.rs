//! Scenes built in a temporary folder for the light tests: PLY meshes
//! written from vertex and triangle lists, scene files from text.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::path::PathBuf;

use ivga::light::integrator::{self, Estimate, Quantity, QueryPoint};
use ivga::light::scene::RenderSettings;
use ivga::light::{Scene, World};

pub struct SceneDir {
    pub dir: tempfile::TempDir,
}

impl SceneDir {
    pub fn new() -> Self {
        SceneDir {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes an ASCII PLY mesh.
    pub fn ply(&self, name: &str, verts: &[[f64; 3]], tris: &[[u32; 3]]) {
        let mut s = format!(
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
             element face {}\nproperty list uchar int vertex_indices\nend_header\n",
            verts.len(),
            tris.len()
        );
        for v in verts {
            s.push_str(&format!("{} {} {}\n", v[0], v[1], v[2]));
        }
        for t in tris {
            s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
        }
        std::fs::write(self.path(name), s).expect("write ply");
    }

    /// A square of side `2 h` in the plane z = 0 centred on the origin,
    /// facing +z.
    pub fn square(&self, name: &str, h: f64) {
        self.ply(
            name,
            &[[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]],
            &[[0, 1, 2], [0, 2, 3]],
        );
    }

    /// A closed sphere of radius 1, outward faces.
    pub fn sphere(&self, name: &str) {
        let (rings, segs) = (16u32, 32u32);
        let mut v = vec![[0.0, 0.0, 1.0]];
        for i in 1..rings {
            let th = PI * f64::from(i) / f64::from(rings);
            for j in 0..segs {
                let ph = 2.0 * PI * f64::from(j) / f64::from(segs);
                v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
            }
        }
        v.push([0.0, 0.0, -1.0]);
        let mut t = Vec::new();
        for j in 0..segs {
            t.push([0, 1 + j, 1 + (j + 1) % segs]);
        }
        for i in 0..rings - 2 {
            for j in 0..segs {
                let a = 1 + i * segs + j;
                let b = 1 + i * segs + (j + 1) % segs;
                t.push([a, a + segs, b + segs]);
                t.push([a, b + segs, b]);
            }
        }
        let last = v.len() as u32 - 1;
        let base = 1 + (rings - 2) * segs;
        for j in 0..segs {
            t.push([last, base + (j + 1) % segs, base + j]);
        }
        self.ply(name, &v, &t);
    }

    /// A closed unit cube `[0, 1]^3`, outward faces.
    pub fn cube(&self, name: &str) {
        let v: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    f64::from(i & 1),
                    f64::from((i >> 1) & 1),
                    f64::from((i >> 2) & 1),
                ]
            })
            .collect();
        let t = [
            [0, 2, 3],
            [0, 3, 1],
            [4, 5, 7],
            [4, 7, 6],
            [0, 1, 5],
            [0, 5, 4],
            [2, 6, 7],
            [2, 7, 3],
            [0, 4, 6],
            [0, 6, 2],
            [1, 3, 7],
            [1, 7, 5],
        ];
        self.ply(name, &v, &t);
    }

    /// `ivga build`s the 1k-point statue fixture into `name` (300
    /// triangles, with its normal-map tiles).
    pub fn statue_asset(&self, name: &str) -> PathBuf {
        let scan = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/statue-1k-binary-le.ply"
        );
        let asset = self.path(name);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
            .args(["-q", "build", scan, "--triangles", "300", "-o"])
            .arg(&asset)
            .output()
            .expect("run ivga");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        asset
    }

    pub fn scene(&self, text: &str) -> Scene {
        let p = self.path("scene.toml");
        std::fs::write(&p, text).expect("write scene");
        Scene::load(&p).unwrap_or_else(|e| panic!("scene: {e}"))
    }
}

pub fn q(p: [f64; 3], n: [f64; 3]) -> QueryPoint {
    QueryPoint {
        position: p,
        normal: n,
    }
}

pub fn settings(samples: u32) -> RenderSettings {
    RenderSettings {
        samples,
        ..RenderSettings::default()
    }
}

pub fn estimate(
    world: &World,
    points: &[QueryPoint],
    quantity: Quantity,
    s: &RenderSettings,
) -> Vec<Estimate> {
    integrator::irradiance(world, points, quantity, s, &|_| {})
        .expect("estimate")
        .0
}

/// Asserts every channel of `e` within `k` standard errors plus `rel` of
/// `want` (the standard error alone is no bound for a sampler whose
/// error estimate can be zero, or for a constant integrand).
pub fn assert_close(what: &str, e: &Estimate, want: [f64; 3], k: f64, rel: f64) {
    for (c, w) in want.iter().enumerate() {
        let tol = k * e.stderr[c] + rel * w.abs() + 1e-12;
        assert!(
            (e.mean[c] - w).abs() <= tol,
            "{what}, channel {c}: {} +- {} against {w} (tolerance {tol})",
            e.mean[c],
            e.stderr[c],
        );
    }
}
