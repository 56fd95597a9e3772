//! The pinhole camera shared by the mesh rasteriser and the point splatter.
//!
//! Input: an eye, a target, an up vector, a vertical field of view and an
//! image size, all in the asset's local frame (positions relative to the
//! META `origin`, `f32`; a scan's `f64` points are shifted by the same
//! origin in `f64` before they are rounded, see [`crate::scan::Origin`]).
//! Output: pixel coordinates and depths of points, or homogeneous clip
//! coordinates for the rasteriser's clipper. No allocation, any thread.
//!
//! Conventions: pixel `(0, 0)` is the top-left corner of the image, `x`
//! grows to the right and `y` downwards, pixel `(i, j)` has its centre at
//! `(i + 0.5, j + 0.5)`. Depth is the distance along the viewing axis
//! (view-space `z`), positive in front of the eye. Pixels are square: the
//! focal length in pixels is `f = (height / 2) / tan(fov_y / 2)` and the
//! horizontal field of view follows from the aspect ratio.
//!
//! Clip space is `(X, Y, W) = (f x + cx z, -f y + cy z, z)` for a view-space
//! point `(x, y, z)` (x right, y up, z forward) and the image centre
//! `(cx, cy)`: affine in the position, so a segment can be clipped there
//! by linear interpolation, and the pixel is `(X / W, Y / W)`.

use serde::Serialize;

use crate::error::{Error, Result};

/// A perspective look-at camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Camera {
    eye: [f32; 3],
    target: [f32; 3],
    /// The up vector as given (only its part across the view counts).
    up_hint: [f32; 3],
    /// Vertical field of view, radians.
    fov_y: f32,
    width: u32,
    height: u32,
    /// Depth of the near clipping plane (the rasteriser clips there; the
    /// splatter drops points nearer than it).
    near: f32,
    /// Orthonormal view basis: right, up, forward (eye -> target).
    right: [f32; 3],
    up: [f32; 3],
    forward: [f32; 3],
    /// Focal length in pixels.
    focal: f32,
}

/// The largest image edge accepted, in pixels: 16384 keeps every pixel
/// coordinate, in the rasteriser's 8-bit sub-pixel fixed point and with
/// its guard band, far inside `i64` products (see `raster`).
pub const MAX_IMAGE_EDGE: u32 = 16384;

impl Camera {
    /// A camera at `eye` looking at `target`, `up` giving the roll,
    /// `fov_y` the vertical field of view in radians, and a near plane at
    /// `near` (positive, in scene units).
    #[allow(clippy::too_many_arguments)]
    pub fn look_at(
        eye: [f32; 3],
        target: [f32; 3],
        up: [f32; 3],
        fov_y: f32,
        width: u32,
        height: u32,
        near: f32,
    ) -> Result<Self> {
        if !(fov_y > 1e-4 && fov_y < std::f32::consts::PI - 1e-4) {
            return Err(Error::Invalid(format!(
                "camera: field of view {} degrees; expected between 0 and 180",
                fov_y.to_degrees()
            )));
        }
        if width == 0 || height == 0 || width > MAX_IMAGE_EDGE || height > MAX_IMAGE_EDGE {
            return Err(Error::Invalid(format!(
                "camera: image {width} x {height}; expected 1 to {MAX_IMAGE_EDGE} pixels a side"
            )));
        }
        if !(near > 0.0 && near.is_finite()) {
            return Err(Error::Invalid(format!(
                "camera: near plane at {near}; expected a positive distance"
            )));
        }
        let forward = normalize(sub(target, eye)).ok_or_else(|| {
            Error::Invalid(format!(
                "camera: eye {eye:?} and target {target:?} coincide (or are not finite)"
            ))
        })?;
        let right = normalize(cross(forward, up)).ok_or_else(|| {
            Error::Invalid(format!(
                "camera: up {up:?} is parallel to the viewing direction {forward:?}"
            ))
        })?;
        let view_up = cross(right, forward);
        let focal = 0.5 * height as f32 / (0.5 * fov_y).tan();
        Ok(Camera {
            eye,
            target,
            up_hint: up,
            fov_y,
            width,
            height,
            near,
            right,
            up: view_up,
            forward,
            focal,
        })
    }

    /// A camera looking along `view_dir` (from the camera towards the
    /// object) that frames the box `[min, max]` whole: its bounding sphere
    /// just fits the narrower of the two fields of view. Up is `+z`, or
    /// `+y` when the view is within 8 degrees of the z axis.
    pub fn fit(
        min: [f32; 3],
        max: [f32; 3],
        view_dir: [f32; 3],
        fov_y: f32,
        width: u32,
        height: u32,
    ) -> Result<Self> {
        Self::fit_up(
            min,
            max,
            view_dir,
            default_up(view_dir),
            fov_y,
            width,
            height,
        )
    }

    /// [`Camera::fit`] with an explicit up vector.
    pub fn fit_up(
        min: [f32; 3],
        max: [f32; 3],
        view_dir: [f32; 3],
        up: [f32; 3],
        fov_y: f32,
        width: u32,
        height: u32,
    ) -> Result<Self> {
        let dir = normalize(view_dir).ok_or_else(|| {
            Error::Invalid(format!("camera: view direction {view_dir:?} has no length"))
        })?;
        if (0..3).any(|k| !(min[k].is_finite() && max[k].is_finite() && min[k] <= max[k])) {
            return Err(Error::Invalid(format!(
                "camera: bounds {min:?} .. {max:?} are empty or not finite"
            )));
        }
        let centre = [0, 1, 2].map(|k| 0.5 * (min[k] + max[k]));
        let radius = (0.5 * length(sub(max, min))).max(1e-6);
        let half_y = 0.5 * fov_y;
        let half_x = (half_y.tan() * width as f32 / height.max(1) as f32).atan();
        let distance = radius / half_y.min(half_x).sin();
        let eye = [0, 1, 2].map(|k| centre[k] - dir[k] * distance);
        // The whole sphere lies beyond `distance - radius > 0`; half of
        // that keeps every point of the object in front of the near plane.
        let near = 0.5 * (distance - radius).max(1e-3 * distance);
        Self::look_at(eye, centre, up, fov_y, width, height, near)
    }

    pub fn eye(&self) -> [f32; 3] {
        self.eye
    }
    pub fn target(&self) -> [f32; 3] {
        self.target
    }
    /// Unit vector from the eye towards the target.
    pub fn forward(&self) -> [f32; 3] {
        self.forward
    }
    /// Unit vectors of the image's right and up directions in the scene.
    pub fn right(&self) -> [f32; 3] {
        self.right
    }
    pub fn up(&self) -> [f32; 3] {
        self.up
    }
    /// The up vector the camera was built with.
    pub fn up_hint(&self) -> [f32; 3] {
        self.up_hint
    }
    pub fn fov_y(&self) -> f32 {
        self.fov_y
    }
    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    pub fn near(&self) -> f32 {
        self.near
    }
    /// Focal length in pixels.
    pub fn focal(&self) -> f32 {
        self.focal
    }

    /// The angle one pixel subtends at the image centre, radians: a pixel
    /// at depth `d` is `d x pixel_angle` scene units wide.
    pub fn pixel_angle(&self) -> f32 {
        1.0 / self.focal
    }

    /// View-space coordinates `(x right, y up, z forward)` of `p`.
    pub fn to_view(&self, p: [f32; 3]) -> [f32; 3] {
        let d = sub(p, self.eye);
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// View-space components `(x right, y up, z forward)` of a direction.
    pub fn direction_to_view(&self, d: [f32; 3]) -> [f32; 3] {
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// Clip coordinates `(X, Y, W)` of `p` (see the module docs).
    pub fn to_clip(&self, p: [f32; 3]) -> [f32; 3] {
        let [x, y, z] = self.to_view(p);
        let cx = 0.5 * self.width as f32;
        let cy = 0.5 * self.height as f32;
        [self.focal * x + cx * z, -self.focal * y + cy * z, z]
    }

    /// Pixel coordinates and depth of `p`; `None` when it is nearer than
    /// the near plane (or behind the eye).
    pub fn project(&self, p: [f32; 3]) -> Option<[f32; 3]> {
        let [x, y, w] = self.to_clip(p);
        (w >= self.near).then(|| [x / w, y / w, w])
    }

    /// The scene point at pixel coordinates `(px, py)` and `depth`: the
    /// inverse of [`Camera::project`].
    pub fn unproject(&self, px: f32, py: f32, depth: f32) -> [f32; 3] {
        let x = (px - 0.5 * self.width as f32) * depth / self.focal;
        let y = -(py - 0.5 * self.height as f32) * depth / self.focal;
        [0, 1, 2]
            .map(|k| self.eye[k] + x * self.right[k] + y * self.up[k] + depth * self.forward[k])
    }
}

/// `+z`, unless `view_dir` is within 8 degrees of the z axis (cos 8 deg =
/// 0.990), then `+y`.
pub fn default_up(view_dir: [f32; 3]) -> [f32; 3] {
    match normalize(view_dir) {
        Some(d) if d[2].abs() > 0.990 => [0.0, 1.0, 0.0],
        _ => [0.0, 0.0, 1.0],
    }
}

pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn length(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` for a zero or non-finite vector.
pub(crate) fn normalize(a: [f32; 3]) -> Option<[f32; 3]> {
    let l = length(a);
    (l > 1e-30 && l.is_finite()).then(|| a.map(|x| x / l))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `unproject` inverts `project` (to f32 rounding relative to the
    /// coordinates, a few ulps of 512), and the target lands on the image
    /// centre.
    #[test]
    fn project_inverts_unproject_and_centres_the_target() {
        let c = Camera::look_at(
            [1.0, -3.0, 0.5],
            [0.1, 0.2, 0.3],
            [0.0, 0.0, 1.0],
            0.6,
            640,
            480,
            0.01,
        )
        .unwrap();
        let t = c.project(c.target()).unwrap();
        assert!((t[0] - 320.0).abs() < 1e-3 && (t[1] - 240.0).abs() < 1e-3);
        for &(px, py, d) in &[(0.0, 0.0, 1.0), (639.5, 10.25, 3.0), (100.0, 479.0, 0.5)] {
            let p = c.unproject(px, py, d);
            let q = c.project(p).unwrap();
            assert!((q[0] - px).abs() < 2e-3 && (q[1] - py).abs() < 2e-3);
            assert!((q[2] - d).abs() < 1e-5 * d.max(1.0));
        }
        // Up in the scene is up in the image (smaller y).
        let above = c.project([0.1, 0.2, 0.5]).unwrap();
        assert!(above[1] < t[1]);
    }

    /// `fit` puts all eight corners of the box inside the image and in
    /// front of the near plane, for views along an axis and oblique ones.
    #[test]
    fn fit_frames_the_whole_box() {
        let (min, max) = ([-0.35, -0.3, -1.0], [0.35, 0.3, 1.0]);
        for dir in [[0.0, 1.0, 0.0], [1.0, 1.0, -0.5], [0.0, 0.0, -1.0]] {
            let c = Camera::fit(min, max, dir, 0.5, 300, 200).unwrap();
            for i in 0..8 {
                let p = [0, 1, 2].map(|k| if i >> k & 1 == 0 { min[k] } else { max[k] });
                let q = c.project(p).unwrap();
                assert!(q[0] >= 0.0 && q[0] <= 300.0 && q[1] >= 0.0 && q[1] <= 200.0);
                assert!(q[2] > c.near());
            }
        }
    }

    #[test]
    fn bad_cameras_are_refused() {
        let ok = |e, t, u, f, w, h| Camera::look_at(e, t, u, f, w, h, 0.1).is_ok();
        assert!(!ok([0.0; 3], [0.0; 3], [0.0, 0.0, 1.0], 0.5, 10, 10));
        assert!(!ok([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.5, 10, 10));
        assert!(!ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.0, 10, 10));
        assert!(!ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5, 0, 10));
        assert!(ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5, 10, 10));
        assert!(Camera::fit([0.0; 3], [1.0; 3], [0.0; 3], 0.5, 10, 10).is_err());
        assert!(Camera::fit([1.0; 3], [0.0; 3], [1.0, 0.0, 0.0], 0.5, 10, 10).is_err());
    }
}
