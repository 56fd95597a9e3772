//! The viewer's two camera controllers: orbit (around a pivot in the
//! scene's bounds) and fly (WASD and mouse look), and the switch between
//! them that keeps the view.
//!
//! Input: the scene's bounds and up axis, an optional starting camera, and
//! per frame an [`Input`] (keys held, mouse motion while a button is held,
//! wheel steps) with the frame's duration. Output: a
//! [`crate::render::Camera`] for the window's size, near and far planes
//! enclosing the bounds. Pure math on a few floats: no allocation, no
//! device, no threads; `tests/gpu/view.rs` checks it.
//!
//! Directions are angles in a frame built on the scene's up axis `u`:
//! `dir(yaw, pitch) = cos(pitch) (cos(yaw) e1 + sin(yaw) e2) + sin(pitch) u`
//! with `e1, e2, u` right-handed. Pitch stays within [`MAX_PITCH`] of the
//! horizon so that `up` never becomes parallel to the view.

use glam::Vec3;

use crate::error::Result;
use crate::render::Camera;

/// How far from straight up or down the view may turn, radians: 89°.
pub const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;
/// Radians the view turns per pixel of mouse motion.
pub const TURN_PER_PIXEL: f32 = 0.005;
/// Each wheel step scales the orbit distance by this (in) or its inverse.
pub const ZOOM_STEP: f32 = 0.9;
/// Fly speed: the scene's bounding radius per second (Shift: four times).
pub const FLY_RADII_PER_SECOND: f32 = 0.5;

/// An axis-aligned box in scene coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Bounds {
    pub fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Half the diagonal (at least `1e-6`, so that a point scene frames).
    pub fn radius(&self) -> f32 {
        (0.5 * (self.max - self.min).length()).max(1e-6)
    }
}

/// What the user does during one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Input {
    pub forward: bool,
    pub back: bool,
    pub left: bool,
    pub right: bool,
    pub up: bool,
    pub down: bool,
    /// Shift: fly faster.
    pub fast: bool,
    /// Mouse motion in pixels while a button is held (x right, y down).
    pub drag: [f32; 2],
    /// Wheel steps, positive away from the user (zoom in).
    pub wheel: f32,
}

/// The frame of directions: `e1, e2, u`, right-handed, `u` the scene's up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    e1: Vec3,
    e2: Vec3,
    up: Vec3,
}

impl Basis {
    /// The basis around `up` (normalised; `+z` where it has no length).
    pub fn new(up: Vec3) -> Basis {
        let up = up.try_normalize().unwrap_or(Vec3::Z);
        let e1 = up.any_orthonormal_vector();
        Basis {
            e1,
            e2: up.cross(e1),
            up,
        }
    }

    pub fn up(&self) -> Vec3 {
        self.up
    }

    /// The unit direction of `yaw, pitch`.
    pub fn direction(&self, yaw: f32, pitch: f32) -> Vec3 {
        let (sy, cy) = yaw.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        cp * (cy * self.e1 + sy * self.e2) + sp * self.up
    }

    /// `yaw, pitch` of direction `d` (pitch clamped to [`MAX_PITCH`]).
    pub fn angles(&self, d: Vec3) -> (f32, f32) {
        let d = d.try_normalize().unwrap_or(self.e1);
        let pitch = d.dot(self.up).clamp(-1.0, 1.0).asin();
        let yaw = d.dot(self.e2).atan2(d.dot(self.e1));
        (yaw, pitch.clamp(-MAX_PITCH, MAX_PITCH))
    }
}

/// Orbit: the eye on a sphere around `pivot`, looking at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    pub pivot: Vec3,
    pub distance: f32,
    /// Angles of the view direction (eye towards pivot).
    pub yaw: f32,
    pub pitch: f32,
}

/// Fly: the eye anywhere, looking along `yaw, pitch`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fly {
    pub eye: Vec3,
    pub yaw: f32,
    pub pitch: f32,
}

/// The active controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Orbit(Orbit),
    Fly(Fly),
}

/// A controller with the scene it moves in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controls {
    pub mode: Mode,
    pub basis: Basis,
    pub bounds: Bounds,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl Controls {
    /// Orbit controls that reproduce the camera at `eye` looking at
    /// `target` exactly: the pivot is the point of the view ray nearest
    /// the bounds' centre (at least a hundredth of the bounding radius
    /// ahead), so that dragging turns around the scene, not around a
    /// point behind the eye.
    pub fn from_camera(eye: Vec3, target: Vec3, up: Vec3, fov_y: f32, bounds: Bounds) -> Controls {
        let basis = Basis::new(up);
        let dir = (target - eye).try_normalize().unwrap_or(-basis.up);
        let ahead = (bounds.centre() - eye).dot(dir).max(0.01 * bounds.radius());
        let (yaw, pitch) = basis.angles(dir);
        Controls {
            mode: Mode::Orbit(Orbit {
                pivot: eye + dir * ahead,
                distance: ahead,
                yaw,
                pitch,
            }),
            basis,
            bounds,
            fov_y,
        }
    }

    /// Orbit controls framing the bounds whole for a window of `aspect`
    /// (width / height), looking down 30 degrees onto the scene (as
    /// `Camera::fit` frames a bounding sphere).
    pub fn framing(bounds: Bounds, up: Vec3, fov_y: f32, aspect: f32) -> Controls {
        let basis = Basis::new(up);
        let half_y = 0.5 * fov_y;
        let half_x = (half_y.tan() * aspect.max(1e-3)).atan();
        let distance = bounds.radius() / half_y.min(half_x).sin();
        Controls {
            mode: Mode::Orbit(Orbit {
                pivot: bounds.centre(),
                distance,
                yaw: std::f32::consts::FRAC_PI_4,
                pitch: -30f32.to_radians(),
            }),
            basis,
            bounds,
            fov_y,
        }
    }

    /// The eye and the unit view direction.
    pub fn eye_and_direction(&self) -> (Vec3, Vec3) {
        match self.mode {
            Mode::Orbit(o) => {
                let d = self.basis.direction(o.yaw, o.pitch);
                (o.pivot - d * o.distance, d)
            }
            Mode::Fly(f) => (f.eye, self.basis.direction(f.yaw, f.pitch)),
        }
    }

    /// Switches to orbit, keeping the view: the pivot is where the view
    /// ray passes nearest the bounds' centre.
    pub fn to_orbit(&mut self) {
        if let Mode::Fly(_) = self.mode {
            let (eye, dir) = self.eye_and_direction();
            *self = Controls::from_camera(eye, eye + dir, self.basis.up, self.fov_y, self.bounds);
        }
    }

    /// Switches to fly, keeping the view.
    pub fn to_fly(&mut self) {
        if let Mode::Orbit(o) = self.mode {
            let (eye, _) = self.eye_and_direction();
            self.mode = Mode::Fly(Fly {
                eye,
                yaw: o.yaw,
                pitch: o.pitch,
            });
        }
    }

    /// Applies one frame of input lasting `dt` seconds. Orbit: dragging
    /// right turns the eye to the left around the pivot (the scene seems
    /// to follow the mouse), the wheel scales the distance, WASD are
    /// ignored. Fly: dragging turns the view (mouse right: look right),
    /// W/S along the view, A/D sideways, E/Q (or Space/Ctrl) along up.
    pub fn update(&mut self, input: &Input, dt: f32) {
        let turn_yaw = -input.drag[0] * TURN_PER_PIXEL;
        let turn_pitch = -input.drag[1] * TURN_PER_PIXEL;
        match &mut self.mode {
            Mode::Orbit(o) => {
                // The scene follows the mouse: the eye moves the other way.
                o.yaw += turn_yaw;
                o.pitch = (o.pitch + turn_pitch).clamp(-MAX_PITCH, MAX_PITCH);
                let min = 1e-3 * self.bounds.radius();
                o.distance = (o.distance * ZOOM_STEP.powf(input.wheel)).max(min);
            }
            Mode::Fly(f) => {
                f.yaw += turn_yaw;
                f.pitch = (f.pitch + turn_pitch).clamp(-MAX_PITCH, MAX_PITCH);
                let forward = self.basis.direction(f.yaw, f.pitch);
                let right = forward.cross(self.basis.up).normalize_or_zero();
                let axis = |plus: bool, minus: bool| f32::from(plus as u8) - f32::from(minus as u8);
                let step = forward * axis(input.forward, input.back)
                    + right * axis(input.right, input.left)
                    + self.basis.up * axis(input.up, input.down);
                let speed = FLY_RADII_PER_SECOND
                    * self.bounds.radius()
                    * if input.fast { 4.0 } else { 1.0 };
                f.eye += step.normalize_or_zero() * speed * dt.max(0.0);
            }
        }
    }

    /// The camera for a `width x height` window: near and far planes
    /// enclose the bounds as seen from the eye (near at most a thousandth
    /// of far when the eye is inside them).
    pub fn camera(&self, width: u32, height: u32) -> Result<Camera> {
        let (eye, dir) = self.eye_and_direction();
        let (near, far) = clip_range(eye, self.bounds);
        Camera::look_at(
            eye.to_array(),
            (eye + dir).to_array(),
            self.basis.up.to_array(),
            self.fov_y,
            width.max(1),
            height.max(1),
            near,
            far,
        )
    }
}

/// Near and far depths that keep the whole of `bounds` visible from `eye`:
/// far beyond the farthest point of its bounding sphere, near half way to
/// the sphere (or `far / 1000` from inside it).
pub fn clip_range(eye: Vec3, bounds: Bounds) -> (f32, f32) {
    let d = (eye - bounds.centre()).length();
    let r = bounds.radius();
    let far = 1.01 * (d + r);
    let near = (0.5 * (d - r)).max(1e-3 * far);
    (near, far)
}
