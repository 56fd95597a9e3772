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

//! The pinhole camera shared by the mesh rasteriser, the point splatter and
//! (through [`Camera::view_projection`]) a GPU renderer.
//!
//! Input: an eye, a target, an up vector, a vertical field of view, an
//! image size and a depth range `[near, far]`, all in the asset's local
//! frame (positions relative to the META `origin`, `f32`; a scan's `f64`
//! points are shifted by the same origin in `f64` before they are rounded,
//! see [`crate::scan::Origin`]). Output: pixel coordinates and depths of
//! points, or clip coordinates for the rasteriser's clipper. No
//! allocation, any thread.
//!
//! Conventions: pixel `(0, 0)` is the top-left corner of the image, `x`
//! grows to the right and `y` downwards, pixel `(i, j)` has its centre at
//! `(i + 0.5, j + 0.5)`. Depth is the distance along the viewing axis,
//! positive in front of the eye. Pixels are square: the focal length in
//! pixels is `f = (height / 2) / tan(fov_y / 2)` and the horizontal field
//! of view follows from the aspect ratio.
//!
//! Clip space is wgpu's and Vulkan's: [`Camera::view_projection`] maps a
//! point to `(x, y, z, w)` with `w` its depth, `x / w` and `y / w` in
//! `[-1, 1]` across the image (`y` up) and `z / w` in `[0, 1]` from the
//! near to the far plane (a right-handed view, `Mat4::perspective_rh`).
//! The pixel is `((x / w + 1) width / 2, (1 - y / w) height / 2)`, the
//! viewport transform a GPU applies. Clip coordinates are affine in the
//! position, so a segment can be clipped there by linear interpolation.
//! [`Camera::project`] computes the same pixel from view-space coordinates
//! and the focal length; the two agree to `f32` rounding.
//!
//! The light stage's path tracer keeps its own camera
//! ([`crate::light::scene::CameraSpec`]): it is given in the scene's `f64`
//! world coordinates and the tracer builds its rays from an `f64` basis,
//! which this `f32` camera would round differently, changing every
//! path-traced image; it has no near or far plane to share either.

use glam::{Mat4, Vec3, Vec4};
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
    /// Depth of the far clipping plane (the rasteriser clips there). Not
    /// in the JSON reports, which predate it and stay as they were.
    #[serde(skip)]
    far: f32,
    /// Orthonormal view basis: right, up, forward (eye -> target).
    right: [f32; 3],
    up: [f32; 3],
    forward: [f32; 3],
    /// Focal length in pixels.
    focal: f32,
    /// World -> clip, computed once (see the module docs).
    #[serde(skip)]
    view_projection: Mat4,
}

/// The largest image edge accepted, in pixels: 16384 keeps every pixel
/// coordinate, in the rasteriser's 8-bit sub-pixel fixed point and with
/// its guard band, far inside `i64` products (see `raster`).
pub const MAX_IMAGE_EDGE: u32 = 16384;

impl Camera {
    /// A camera at `eye` looking at `target`, `up` giving the roll,
    /// `fov_y` the vertical field of view in radians, and depths from
    /// `near` (positive, in scene units) to `far` (beyond `near`).
    #[allow(clippy::too_many_arguments)]
    pub fn look_at(
        eye: [f32; 3],
        target: [f32; 3],
        up: [f32; 3],
        fov_y: f32,
        width: u32,
        height: u32,
        near: f32,
        far: f32,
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
        if !(far > near && far.is_finite()) {
            return Err(Error::Invalid(format!(
                "camera: far plane at {far}; expected a finite distance beyond the near plane \
                 at {near}"
            )));
        }
        let forward = unit(Vec3::from(target) - Vec3::from(eye)).ok_or_else(|| {
            Error::Invalid(format!(
                "camera: eye {eye:?} and target {target:?} coincide (or are not finite)"
            ))
        })?;
        let right = unit(forward.cross(Vec3::from(up))).ok_or_else(|| {
            Error::Invalid(format!(
                "camera: up {up:?} is parallel to the viewing direction {:?}",
                forward.to_array()
            ))
        })?;
        let view_up = right.cross(forward);
        let focal = 0.5 * height as f32 / (0.5 * fov_y).tan();
        // The view matrix from the basis above rather than
        // `Mat4::look_at_rh`, which normalises by a reciprocal: the
        // rasteriser (through this matrix) and `project` (through the
        // basis) then see the same axes to the last bit.
        let eye_v = Vec3::from(eye);
        let view = Mat4::from_cols(
            Vec4::new(right.x, view_up.x, -forward.x, 0.0),
            Vec4::new(right.y, view_up.y, -forward.y, 0.0),
            Vec4::new(right.z, view_up.z, -forward.z, 0.0),
            Vec4::new(
                -right.dot(eye_v),
                -view_up.dot(eye_v),
                forward.dot(eye_v),
                1.0,
            ),
        );
        let projection = Mat4::perspective_rh(fov_y, width as f32 / height as f32, near, far);
        Ok(Camera {
            eye,
            target,
            up_hint: up,
            fov_y,
            width,
            height,
            near,
            far,
            right: right.to_array(),
            up: view_up.to_array(),
            forward: forward.to_array(),
            focal,
            view_projection: projection * view,
        })
    }

    /// A camera looking along `view_dir` (from the camera towards the
    /// object) that frames the box `[min, max]` whole: its bounding sphere
    /// just fits the narrower of the two fields of view, and lies between
    /// the near and far planes. Up is `+z`, or `+y` when the view is within
    /// 8 degrees of the z axis.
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
        let dir = unit(Vec3::from(view_dir)).ok_or_else(|| {
            Error::Invalid(format!("camera: view direction {view_dir:?} has no length"))
        })?;
        if (0..3).any(|k| !(min[k].is_finite() && max[k].is_finite() && min[k] <= max[k])) {
            return Err(Error::Invalid(format!(
                "camera: bounds {min:?} .. {max:?} are empty or not finite"
            )));
        }
        let (min, max) = (Vec3::from(min), Vec3::from(max));
        let centre = 0.5 * (min + max);
        let radius = (0.5 * (max - min).length()).max(1e-6);
        let half_y = 0.5 * fov_y;
        let half_x = (half_y.tan() * width as f32 / height.max(1) as f32).atan();
        let distance = radius / half_y.min(half_x).sin();
        let eye = centre - dir * distance;
        // The whole sphere lies beyond `distance - radius > 0`; half of
        // that keeps every point of the object in front of the near plane.
        let near = 0.5 * (distance - radius).max(1e-3 * distance);
        // And within `distance + radius`: twice that keeps every point
        // (and the rounding of its depth) before the far plane, while the
        // depth buffer's resolution stays that of a `far / near` of at most
        // `4 x 10^3` (at `distance = radius`, the widest view).
        let far = 2.0 * (distance + radius);
        Self::look_at(
            eye.to_array(),
            centre.to_array(),
            up,
            fov_y,
            width,
            height,
            near,
            far,
        )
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
    pub fn far(&self) -> f32 {
        self.far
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

    /// World -> clip: the right-handed view, then the perspective
    /// projection with depth `z / w` in `[0, 1]` from `near` to `far`, as
    /// wgpu and Vulkan expect (see the module docs for the pixel it gives).
    /// The CPU rasteriser projects through this matrix, so a GPU renderer
    /// given it draws the same pixels.
    pub fn view_projection(&self) -> Mat4 {
        self.view_projection
    }

    /// Clip coordinates `(x, y, z, w)` of `p`: `view_projection() * (p, 1)`.
    pub fn to_clip(&self, p: [f32; 3]) -> Vec4 {
        self.view_projection * Vec3::from(p).extend(1.0)
    }

    /// View-space coordinates `(x right, y up, z forward)` of `p`.
    pub fn to_view(&self, p: [f32; 3]) -> [f32; 3] {
        self.direction_to_view((Vec3::from(p) - Vec3::from(self.eye)).to_array())
    }

    /// View-space components `(x right, y up, z forward)` of a direction.
    pub fn direction_to_view(&self, d: [f32; 3]) -> [f32; 3] {
        let d = Vec3::from(d);
        [
            d.dot(self.right.into()),
            d.dot(self.up.into()),
            d.dot(self.forward.into()),
        ]
    }

    /// The scene direction with view-space components `(x right, y up, z
    /// forward)`: the inverse of [`Camera::direction_to_view`].
    pub fn direction_to_world(&self, v: [f32; 3]) -> [f32; 3] {
        let [x, y, z] = v;
        (x * Vec3::from(self.right) + y * Vec3::from(self.up) + z * Vec3::from(self.forward))
            .to_array()
    }

    /// Pixel coordinates and depth of `p`; `None` when it is nearer than
    /// the near plane (or behind the eye).
    pub fn project(&self, p: [f32; 3]) -> Option<[f32; 3]> {
        let [x, y, z] = self.to_view(p);
        let cx = 0.5 * self.width as f32;
        let cy = 0.5 * self.height as f32;
        let (px, py, w) = (self.focal * x + cx * z, -self.focal * y + cy * z, z);
        (w >= self.near).then(|| [px / w, py / w, w])
    }

    /// The scene point at pixel coordinates `(px, py)` and `depth`: the
    /// inverse of [`Camera::project`].
    pub fn unproject(&self, px: f32, py: f32, depth: f32) -> [f32; 3] {
        let x = (px - 0.5 * self.width as f32) * depth / self.focal;
        let y = -(py - 0.5 * self.height as f32) * depth / self.focal;
        let (r, u, f) = (self.right, self.up, self.forward);
        (Vec3::from(self.eye) + x * Vec3::from(r) + y * Vec3::from(u) + depth * Vec3::from(f))
            .to_array()
    }
}

/// `+z`, unless `view_dir` is within 8 degrees of the z axis (cos 8 deg =
/// 0.990), then `+y`.
pub fn default_up(view_dir: [f32; 3]) -> [f32; 3] {
    match unit(Vec3::from(view_dir)) {
        Some(d) if d.z.abs() > 0.990 => [0.0, 1.0, 0.0],
        _ => [0.0, 0.0, 1.0],
    }
}

/// `a / |a|`, or `None` for a zero or non-finite vector. Divides by the
/// length where glam's `try_normalize` multiplies by its reciprocal: the
/// rounding, and so the images, stay those of the code before glam.
pub(crate) fn unit(a: Vec3) -> Option<Vec3> {
    let l = a.length();
    (l > 1e-30 && l.is_finite()).then(|| a / l)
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
            100.0,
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
                assert!(q[2] > c.near() && q[2] < c.far());
            }
        }
    }

    #[test]
    fn bad_cameras_are_refused() {
        let ok = |e, t, u, f, w, h| Camera::look_at(e, t, u, f, w, h, 0.1, 10.0).is_ok();
        assert!(!ok([0.0; 3], [0.0; 3], [0.0, 0.0, 1.0], 0.5, 10, 10));
        assert!(!ok([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.5, 10, 10));
        assert!(!ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.0, 10, 10));
        assert!(!ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5, 0, 10));
        assert!(ok([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5, 10, 10));
        let far = |near, far| {
            Camera::look_at(
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                0.5,
                10,
                10,
                near,
                far,
            )
        };
        assert!(far(0.1, 0.1).is_err() && far(0.1, f32::INFINITY).is_err());
        assert!(Camera::fit([0.0; 3], [1.0; 3], [0.0; 3], 0.5, 10, 10).is_err());
        assert!(Camera::fit([1.0; 3], [0.0; 3], [1.0, 0.0, 0.0], 0.5, 10, 10).is_err());
    }

    /// The view-projection matrix is wgpu's clip space: the target lands
    /// on the image centre, points at the near and far depths get `z / w`
    /// of 0 and 1 (to f32 rounding) and those between the perspective
    /// value, `w` is the depth, and a point up and
    /// to the right in the view gets positive `x` and `y`.
    #[test]
    fn view_projection_is_wgpu_clip_space() {
        let c = Camera::look_at(
            [1.0, -3.0, 0.5],
            [0.1, 0.2, 0.3],
            [0.0, 0.0, 1.0],
            0.6,
            640,
            480,
            0.05,
            20.0,
        )
        .unwrap();
        let t = c.to_clip(c.target());
        assert!((t.x / t.w).abs() < 1e-5 && (t.y / t.w).abs() < 1e-5);
        // z / w = far (d - near) / (d (far - near)) at depth d.
        let (n, f) = (c.near(), c.far());
        for (depth, want) in [(n, 0.0), (1.0, f * (1.0 - n) / (f - n)), (f, 1.0)] {
            let q = c.to_clip(c.unproject(100.0, 400.0, depth));
            assert!((q.z / q.w - want).abs() < 1e-5, "{depth}: {q:?}");
            assert!((q.w - depth).abs() < 1e-5 * depth);
        }
        let a = c.to_clip(c.unproject(600.0, 20.0, 2.0));
        assert!(a.x > 0.0 && a.y > 0.0);
    }
}
