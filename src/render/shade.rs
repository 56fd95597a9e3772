//! Direct lighting of a normal image: a few directional lights and an
//! ambient term on a constant Lambertian albedo, in linear RGB. Lights are
//! in the world frame, as the normals are; a rig given relative to the
//! camera ([`CameraRig`], the CLI's studio, raking and grazing sets) becomes world
//! directions in one place, [`CameraRig::to_world`].
//!
//! Input: a [`NormalImage`] (one unit normal per covered pixel, from the
//! rasteriser or the splatter); output: an [`RgbImage`] of linear
//! radiances. Memory: `16 x width x height` bytes for the output. Threads:
//! rows are shaded on the rayon pool.
//!
//! The reflected radiance of a Lambertian surface of albedo `rho` lit by
//! directional lights of irradiance `E_i` (on a surface facing the light)
//! from directions `l_i` is `rho / pi x sum_i E_i max(0, n . l_i)`; the
//! ambient term adds `rho x A` for a uniform surrounding radiance `A`. No
//! shadows and no interreflection: both images of a comparison get the same
//! direct lighting, so every difference between them comes from the
//! normals (and from coverage, which is reported apart).

use rayon::prelude::*;
use serde::Serialize;

use super::camera::{unit, Camera};

/// One unit normal per pixel, `None` where nothing covers the pixel; row
/// major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Option<[f32; 3]>>,
}

impl NormalImage {
    /// An image with no pixel covered.
    pub fn empty(width: u32, height: u32) -> Self {
        NormalImage {
            width,
            height,
            pixels: vec![None; width as usize * height as usize],
        }
    }

    pub fn covered(&self) -> usize {
        self.pixels.iter().filter(|p| p.is_some()).count()
    }
}

/// Linear RGB radiance per pixel, `None` where nothing covers the pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Option<[f32; 3]>>,
}

impl RgbImage {
    /// Display bytes (8-bit sRGB, RGB row-major), `background` where
    /// nothing covers a pixel.
    pub fn to_srgb8(&self, background: [u8; 3]) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| p.map_or(background, super::color::linear_to_srgb8))
            .collect()
    }
}

/// A directional light in the scene (world) frame, the frame of the
/// normals it shades.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Light {
    /// Unit vector from the surface towards the light, world frame.
    pub direction: [f32; 3],
    /// Irradiance on a surface facing the light, linear RGB.
    pub irradiance: [f32; 3],
}

/// Lights, ambient and albedo of a rendering, all in the world frame: the
/// same `Lighting` shades any view of the scene alike (a GPU renderer's
/// uniform buffer holds the same directions). A rig that follows the
/// camera is a [`CameraRig`], turned into a `Lighting` for one camera by
/// [`CameraRig::to_world`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lighting {
    pub lights: Vec<Light>,
    /// Uniform surrounding radiance, linear RGB.
    pub ambient: [f32; 3],
    /// Lambertian albedo, linear RGB in `[0, 1]`.
    pub albedo: [f32; 3],
}

/// A light set given relative to the camera, so that any view is lit the
/// same way: each light's direction as components along the image's right
/// and up and the viewing direction (towards the object), not necessarily
/// unit.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraRig {
    /// `(right, up, forward)` components of the direction towards each
    /// light, and its irradiance.
    pub lights: Vec<([f32; 3], [f32; 3])>,
    pub ambient: [f32; 3],
    pub albedo: [f32; 3],
}

impl CameraRig {
    /// A three-light studio set: a warm key light from the upper left in
    /// front, a cool fill light from the right, a rim light from behind and
    /// above; a dim ambient; a light grey albedo. The strengths keep the
    /// brightest radiance (key and fill on one normal) below 1, so nothing
    /// clips on the display and every normal difference stays visible.
    pub fn studio() -> Self {
        CameraRig {
            lights: vec![
                ([-0.5, 0.6, -0.65], [2.2, 2.1, 1.9]),
                ([0.75, -0.1, -0.5], [0.5, 0.55, 0.65]),
                ([0.2, 0.55, 0.8], [0.6, 0.6, 0.6]),
            ],
            ambient: [0.03; 3],
            albedo: [0.75; 3],
        }
    }

    /// Raking light, as conservators light a relief to read it: one light
    /// 75 degrees off the viewing axis from the upper left, a dim fill
    /// from the opposite side and a dim ambient. Shading then changes
    /// fastest with the normal where the surface faces the viewer, so the
    /// comparison is stricter on fine relief than under [`CameraRig::studio`].
    pub fn raking() -> Self {
        CameraRig {
            lights: vec![
                // 75 degrees off the axis: cos 75 = 0.259 towards the
                // camera, the rest (0.966) across the image, split
                // 0.8 : 0.54 left : up.
                ([-0.8, 0.54, -0.259], [2.6, 2.5, 2.3]),
                ([0.8, -0.3, -0.5], [0.3, 0.32, 0.38]),
            ],
            ambient: [0.03; 3],
            albedo: [0.75; 3],
        }
    }

    /// Grazing light, the issue-#24 set every view of `ivga appearance`
    /// is also measured under: one light 80 degrees off the viewing axis
    /// from the upper left, so that it rakes across a surface facing the
    /// viewer (10 degrees above its tangent plane), the same dim fill as
    /// [`CameraRig::raking`] and a dim ambient. A new set beside `raking`
    /// rather than a change of it: `--lighting raking` keeps its images.
    /// The key is brighter than raking's (3.2 against 2.6) so that a
    /// surface facing the viewer gets about the same irradiance from it
    /// (`3.2 cos 80 = 0.56` against `2.6 cos 75 = 0.67`) and the two sets'
    /// ΔE read on a similar exposure; a normal facing the key still stays
    /// below the display's 1 (`0.75 x (3.2 / pi + 0.03) = 0.79`, tested).
    pub fn grazing() -> Self {
        CameraRig {
            lights: vec![
                // cos 80 = 0.174 towards the camera, sin 80 = 0.985 across
                // the image, split 0.8 : 0.54 left : up as raking's.
                ([-0.816, 0.551, -0.174], [3.2, 3.1, 2.9]),
                ([0.8, -0.3, -0.5], [0.3, 0.32, 0.38]),
            ],
            ambient: [0.03; 3],
            albedo: [0.75; 3],
        }
    }

    /// The rig in the world frame for `camera`: the one place where light
    /// directions go from the camera's frame to the scene's.
    pub fn to_world(&self, camera: &Camera) -> Lighting {
        Lighting {
            lights: self
                .lights
                .iter()
                .map(|&(towards, irradiance)| Light {
                    direction: unit(camera.direction_to_world(towards).into())
                        .map_or([0.0, 0.0, 1.0], |d| d.to_array()),
                    irradiance,
                })
                .collect(),
            ambient: self.ambient,
            albedo: self.albedo,
        }
    }
}

impl Lighting {
    /// The reflected radiance of a surface with unit normal `n`.
    pub fn radiance(&self, n: [f32; 3]) -> [f32; 3] {
        let mut e = [0.0f32; 3];
        for light in &self.lights {
            let l = light.direction;
            let cos = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
            for (e, i) in e.iter_mut().zip(light.irradiance) {
                *e += i * cos;
            }
        }
        [0, 1, 2].map(|k| self.albedo[k] * (e[k] / std::f32::consts::PI + self.ambient[k]))
    }

    /// Shades every covered pixel of `normals`.
    pub fn shade(&self, normals: &NormalImage) -> RgbImage {
        let pixels = normals
            .pixels
            .par_iter()
            .map(|p| p.map(|n| self.radiance(n)))
            .collect();
        RgbImage {
            width: normals.width,
            height: normals.height,
            pixels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A normal facing a light gets `albedo / pi x E` from it, plus the
    /// ambient; a normal facing away from every light gets the ambient
    /// alone.
    #[test]
    fn lambert_terms() {
        let lighting = Lighting {
            lights: vec![Light {
                direction: [0.0, 0.0, 1.0],
                irradiance: [3.0, 2.0, 1.0],
            }],
            ambient: [0.1; 3],
            albedo: [0.5; 3],
        };
        let pi = std::f32::consts::PI;
        let facing = lighting.radiance([0.0, 0.0, 1.0]);
        let oblique = lighting.radiance([0.6, 0.0, 0.8]);
        let away = lighting.radiance([0.0, 0.0, -1.0]);
        for k in 0..3 {
            let e = [3.0, 2.0, 1.0][k];
            assert!((facing[k] - 0.5 * (e / pi + 0.1)).abs() < 1e-6);
            assert!((oblique[k] - 0.5 * (0.8 * e / pi + 0.1)).abs() < 1e-6);
            assert!((away[k] - 0.05).abs() < 1e-7);
        }
    }

    /// No set clips: the largest radiance over a dense set of normals
    /// (a Fibonacci sphere) stays below the display's 1.
    #[test]
    fn studio_lighting_stays_in_display_range() {
        let c = Camera::look_at(
            [0.0, -3.0, 0.0],
            [0.0; 3],
            [0.0, 0.0, 1.0],
            0.5,
            64,
            64,
            0.1,
            10.0,
        )
        .unwrap();
        for lighting in [
            CameraRig::studio().to_world(&c),
            CameraRig::raking().to_world(&c),
            CameraRig::grazing().to_world(&c),
        ] {
            assert!(brightest(&lighting) < 1.0, "{lighting:?}");
        }
    }

    /// The key lights stand where their docs say: raking 75 and grazing
    /// 80 degrees off the viewing axis (to the rounding of the three
    /// components given, a tenth of a degree).
    #[test]
    fn key_lights_are_at_their_angles_off_the_view() {
        let c = Camera::look_at(
            [0.3, -3.0, 0.2],
            [0.0; 3],
            [0.0, 0.0, 1.0],
            0.5,
            64,
            64,
            0.1,
            10.0,
        )
        .unwrap();
        let towards_camera = c.forward().map(|x| -x);
        for (rig, degrees) in [(CameraRig::raking(), 75.0), (CameraRig::grazing(), 80.0)] {
            let l = rig.to_world(&c).lights[0].direction;
            let cos: f32 = (0..3).map(|k| l[k] * towards_camera[k]).sum();
            assert!((cos.acos().to_degrees() - degrees).abs() < 0.1, "{cos}");
        }
    }

    /// The largest radiance channel over a Fibonacci sphere of normals.
    fn brightest(lighting: &Lighting) -> f32 {
        let n = 20000;
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        let mut brightest = 0.0f32;
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f32;
            let l = lighting.radiance([r * a.cos(), r * a.sin(), z]);
            brightest = brightest.max(l[0].max(l[1]).max(l[2]));
        }
        brightest
    }
}
