//! The viewer's parts that run without a window: the camera controllers'
//! math, the font and text layout, the probe instances, the keys and the
//! frame timer; the overlay and probe passes drawn headless into a
//! texture and read back; and the `#[repr(C)]` structs of both against
//! naga's layout of their shaders.

use std::time::{Duration, Instant};

use glam::{DVec3, Vec3};

use ivga::light::grid::{Frame, Grid, Vectors};
use ivga::render::gpu::controls::{
    clip_range, Basis, Bounds, Controls, Input, Mode, FLY_RADII_PER_SECOND, MAX_PITCH, ZOOM_STEP,
};
use ivga::render::gpu::font::{self, GLYPH_H, GLYPH_W, ROWS};
use ivga::render::gpu::overlay::{self, Glyph, Overlay, ADVANCE, LINE, PANEL};
use ivga::render::gpu::probe::{self, Probe, ProbePass, ProbeView};
use ivga::render::gpu::shaders::{self, validate};
use ivga::render::gpu::view::{action, status_lines, Action, FrameTimer, Toggles};
use ivga::render::gpu::LightMode;

fn room() -> Bounds {
    Bounds {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    }
}

/// f32 rounding of unit vectors and of sums of a few terms of the size of
/// the scene: a few ulps of 1.
const EPS: f32 = 1e-5;

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

#[test]
fn orbit_from_a_scene_camera_reproduces_its_eye_and_direction() {
    let (eye, target) = (Vec3::new(0.5, 0.03, 0.5), Vec3::new(0.5, 1.0, 0.45));
    let c = Controls::from_camera(eye, target, Vec3::Z, 75f32.to_radians(), room());
    let (e, d) = c.eye_and_direction();
    assert!(close(e, eye, EPS), "eye {e} for {eye}");
    assert!(close(d, (target - eye).normalize(), EPS), "direction {d}");
    // The pivot is the view ray's point nearest the room's centre.
    let Mode::Orbit(o) = c.mode else {
        panic!("not an orbit: {:?}", c.mode)
    };
    let to_centre = room().centre() - o.pivot;
    assert!(
        to_centre.dot(d).abs() < EPS,
        "pivot {} not abreast of the centre",
        o.pivot
    );
}

#[test]
fn orbit_turns_on_its_sphere_and_the_wheel_scales_its_distance() {
    let mut c = Controls::framing(room(), Vec3::Z, 50f32.to_radians(), 4.0 / 3.0);
    let Mode::Orbit(start) = c.mode else {
        panic!("not an orbit")
    };
    c.update(
        &Input {
            drag: [120.0, -40.0],
            ..Input::default()
        },
        0.016,
    );
    let Mode::Orbit(o) = c.mode else {
        panic!("not an orbit")
    };
    let (eye, dir) = c.eye_and_direction();
    assert!(((eye - o.pivot).length() - start.distance).abs() < EPS * start.distance);
    assert!(close(eye + dir * o.distance, o.pivot, EPS));
    // A drag far past the pole stops short of it.
    c.update(
        &Input {
            drag: [0.0, 1e6],
            ..Input::default()
        },
        0.016,
    );
    let Mode::Orbit(o) = c.mode else {
        panic!("not an orbit")
    };
    assert!((o.pitch.abs() - MAX_PITCH).abs() < EPS, "pitch {}", o.pitch);
    // Three wheel steps in: the distance times ZOOM_STEP cubed.
    let before = o.distance;
    c.update(
        &Input {
            wheel: 3.0,
            ..Input::default()
        },
        0.016,
    );
    let Mode::Orbit(o) = c.mode else {
        panic!("not an orbit")
    };
    let want = before * ZOOM_STEP.powi(3);
    assert!(
        (o.distance - want).abs() <= EPS * want,
        "{} for {want}",
        o.distance
    );
}

#[test]
fn fly_moves_at_its_speed_and_switching_keeps_the_view() {
    let mut c = Controls::framing(room(), Vec3::Z, 50f32.to_radians(), 1.0);
    let (eye0, dir0) = c.eye_and_direction();
    c.to_fly();
    let (eye1, dir1) = c.eye_and_direction();
    assert!(close(eye0, eye1, EPS) && close(dir0, dir1, EPS));
    let dt = 0.25;
    c.update(
        &Input {
            forward: true,
            ..Input::default()
        },
        dt,
    );
    let (eye2, dir2) = c.eye_and_direction();
    let step = FLY_RADII_PER_SECOND * room().radius() * dt;
    assert!(
        close(eye2, eye1 + dir1 * step, EPS),
        "{eye2} for {}",
        eye1 + dir1 * step
    );
    assert!(close(dir2, dir1, EPS));
    // Sideways (D) is across the view and level.
    c.update(
        &Input {
            right: true,
            ..Input::default()
        },
        dt,
    );
    let (eye3, _) = c.eye_and_direction();
    let side = eye3 - eye2;
    assert!((side.length() - step).abs() < EPS && side.dot(dir2).abs() < EPS && side.z.abs() < EPS);
    c.to_orbit();
    let (eye4, dir4) = c.eye_and_direction();
    assert!(close(eye4, eye3, EPS) && close(dir4, dir2, EPS));
}

#[test]
fn the_basis_angles_invert_its_directions() {
    let b = Basis::new(Vec3::new(0.0, 1.0, 1.0));
    for (yaw, pitch) in [(0.3, -0.2), (-2.9, 1.2), (1.5, 0.0)] {
        let (y, p) = b.angles(b.direction(yaw, pitch));
        assert!(
            (y - yaw).abs() < EPS && (p - pitch).abs() < EPS,
            "{yaw},{pitch} -> {y},{p}"
        );
    }
}

#[test]
fn the_camera_sees_every_corner_of_the_framed_bounds_between_its_planes() {
    let b = Bounds {
        min: Vec3::new(-2.0, 10.0, 0.5),
        max: Vec3::new(1.0, 13.0, 4.0),
    };
    let (w, h) = (640, 480);
    let c = Controls::framing(b, Vec3::Z, 50f32.to_radians(), w as f32 / h as f32);
    let cam = c.camera(w, h).expect("camera");
    for i in 0..8 {
        let p = Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
        let [x, y, depth] = cam.project(p.to_array()).expect("in front");
        assert!(
            (0.0..w as f32).contains(&x) && (0.0..h as f32).contains(&y),
            "{p} at {x},{y}"
        );
        assert!(
            depth > cam.near() && depth < cam.far(),
            "{p} at depth {depth}"
        );
    }
    // From inside the bounds, near is a thousandth of far.
    let (near, far) = clip_range(b.centre(), b);
    assert!((near - 1e-3 * far).abs() <= EPS * far && far >= b.radius());
}

#[test]
fn every_glyph_is_distinct_and_packs_as_the_shader_reads_it() {
    for (i, a) in ROWS.iter().enumerate() {
        for b in &ROWS[i + 1..] {
            assert_ne!(
                a,
                b,
                "glyph {} repeated",
                char::from_u32(i as u32 + 32).unwrap_or('?')
            );
        }
        assert!(
            a.iter().all(|r| r >> GLYPH_W == 0),
            "glyph {i} wider than 5"
        );
    }
    let packed = font::packed();
    for g in 0..ROWS.len() as u32 {
        for y in 0..GLYPH_H {
            let row = (packed[g as usize][(y / 4) as usize] >> (8 * (y % 4))) & 0xff;
            for x in 0..GLYPH_W {
                let bit = (row >> (GLYPH_W - 1 - x)) & 1 == 1;
                assert_eq!(bit, font::pixel(g, x, y), "glyph {g} pixel {x},{y}");
            }
        }
    }
    assert_eq!(font::glyph('a'), font::glyph('A'));
    assert_eq!(font::glyph('é'), font::glyph('?'));
}

#[test]
fn text_layout_places_each_character_on_its_cell_over_one_panel() {
    let lines = vec!["ab c".to_string(), "12.5 ms".to_string()];
    let scale = 2.0;
    let g = overlay::layout(&lines, [10.0, 20.0], scale);
    // Panel, then every character but the spaces.
    assert_eq!(g.len(), 1 + 3 + 6);
    assert_eq!(g[0].glyph, PANEL);
    let panel = g[0];
    for q in &g[1..] {
        assert!(q.pos[0] >= panel.pos[0] && q.pos[1] >= panel.pos[1]);
        assert!(q.pos[0] + q.size[0] <= panel.pos[0] + panel.size[0] + 1e-4);
        assert!(q.pos[1] + q.size[1] <= panel.pos[1] + panel.size[1] + 1e-4);
    }
    // 'c' is column 3 of line 0; '5' is column 3 of line 1.
    let c = g.iter().find(|q| q.glyph == font::glyph('c')).expect("c");
    assert_eq!(c.pos, [10.0 + 3.0 * ADVANCE as f32 * scale, 20.0]);
    let five = g.iter().find(|q| q.glyph == font::glyph('5')).expect("5");
    assert_eq!(
        five.pos,
        [
            10.0 + 3.0 * ADVANCE as f32 * scale,
            20.0 + LINE as f32 * scale
        ]
    );
    assert!(overlay::layout(&[], [0.0, 0.0], 1.0).is_empty());
}

/// A 3 x 2 planar grid in the plane z = 1 with spacing 0.5, every vertex
/// receiving `E` from above on its +z face only (so the mean of the six
/// `d · E_d` is `E / 6`), the vertex `(1, 0)` invalid.
fn planar_grid(e: [f32; 3]) -> Grid {
    let frame = Frame {
        origin: DVec3::new(0.0, 0.0, 1.0),
        axes: [DVec3::X, DVec3::Y, DVec3::Z],
        spacing: [0.5, 0.5, 0.0],
        dims: [3, 2, 1],
    };
    let n = frame.vertex_count();
    let mut v: Vectors = [[Vec3::ZERO; 3]; 6];
    for (ch, value) in e.iter().enumerate() {
        // Direction 4 is +a2 (z): a vector along +z of length E.
        v[4][ch] = Vec3::new(0.0, 0.0, *value);
    }
    let mut valid = vec![true; n];
    valid[1] = false;
    Grid {
        object: "plane".into(),
        frame,
        valid,
        vectors: vec![v; n],
    }
}

#[test]
fn probes_sit_on_the_grid_vertices_with_their_tone_mapped_irradiance() {
    let e = [6.0, 3.0, 0.0];
    let grid = planar_grid(e);
    let origin = DVec3::new(0.25, 0.0, 0.0);
    let p = probe::probes(&[&grid], origin);
    assert_eq!(p.len(), 6);
    assert_eq!(p.iter().filter(|q| q.valid == 0).count(), 1);
    assert_eq!(p[1].valid, 0);
    // Vertex (2, 1) = index 5 at (1.0, 0.5, 1.0), minus the origin.
    assert_eq!(p[5].pos, [0.75, 0.5, 1.0]);
    // Mean of d . E_d is E/6; every valid vertex has the same luminance,
    // so it is the median and maps to one half: k = ln 2 / L(E/6).
    let mean = Vec3::from(e) / 6.0;
    let lum = mean.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let k = std::f32::consts::LN_2 / lum;
    assert!((probe::tone_scale(&[&grid]) - k).abs() < EPS * k);
    let want = Vec3::ONE - (-k * mean).exp();
    assert!(
        close(Vec3::from(p[0].colour), want, EPS),
        "{:?} for {want}",
        p[0].colour
    );
    assert!(close(probe::mean_irradiance(&grid.vectors[0]), mean, EPS));
}

#[test]
fn keys_toggle_and_the_timer_smooths() {
    let mut t = Toggles::default();
    assert_eq!(t.light, LightMode::Both);
    for code in [
        winit::keyboard::KeyCode::KeyP,
        winit::keyboard::KeyCode::Digit1,
    ] {
        t.apply(action(code).expect("mapped"));
    }
    assert!(t.probes && t.light == LightMode::Direct);
    t.apply(Action::Probes);
    assert!(!t.probes);
    assert_eq!(action(winit::keyboard::KeyCode::Escape), Some(Action::Quit));

    let mut timer = FrameTimer::new();
    let t0 = Instant::now();
    for i in 0..50u32 {
        timer.tick(t0 + Duration::from_millis(10 * u64::from(i)));
    }
    assert!((timer.ms - 10.0).abs() < 1e-3 && (timer.fps() - 100.0).abs() < 1e-2);
    let lines = status_lines(
        &timer,
        &t,
        &Controls::framing(room(), Vec3::Z, 1.0, 1.0).mode,
        (6, 1),
    );
    assert_eq!(lines[0], "10.0 ms  100 fps");
}

/// The size and member offsets of `name` in a shader module.
fn wgsl_layout(module: &shaders::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let m = validate(module).expect("valid");
    let ty = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in {}", module.name))
        .1;
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            *span,
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect(),
        ),
        other => panic!("{name} is {other:?}"),
    }
}

/// A struct to check: its shader module and WGSL name, its Rust size,
/// and each member's name and Rust offset.
type Check<'a> = (&'a shaders::Module, &'a str, usize, Vec<(&'a str, usize)>);

#[test]
fn the_viewer_passes_structs_match_their_shaders() {
    use ivga::render::gpu::residency::ResidencyView;
    use std::mem::{offset_of, size_of};
    let checks: [Check; 4] = [
        (
            &shaders::RESIDENCY,
            "ResidencyView",
            size_of::<ResidencyView>(),
            vec![(
                "view_projection",
                offset_of!(ResidencyView, view_projection),
            )],
        ),
        (
            &shaders::OVERLAY,
            "Glyph",
            size_of::<Glyph>(),
            vec![
                ("pos", offset_of!(Glyph, pos)),
                ("size", offset_of!(Glyph, size)),
                ("colour", offset_of!(Glyph, colour)),
                ("glyph", offset_of!(Glyph, glyph)),
            ],
        ),
        (
            &shaders::PROBE,
            "Probe",
            size_of::<Probe>(),
            vec![
                ("pos", offset_of!(Probe, pos)),
                ("valid", offset_of!(Probe, valid)),
                ("colour", offset_of!(Probe, colour)),
            ],
        ),
        (
            &shaders::PROBE,
            "ProbeView",
            size_of::<ProbeView>(),
            vec![
                ("view_projection", offset_of!(ProbeView, view_projection)),
                ("eye", offset_of!(ProbeView, eye)),
                ("pull", offset_of!(ProbeView, pull)),
                ("viewport", offset_of!(ProbeView, viewport)),
                ("size", offset_of!(ProbeView, size)),
            ],
        ),
    ];
    for (module, name, size, members) in checks {
        let (span, offsets) = wgsl_layout(module, name);
        assert_eq!(span as usize, size, "{name}: WGSL size {span}, Rust {size}");
        for (member, offset) in members {
            let found = offsets
                .iter()
                .find(|(n, _)| n == member)
                .map(|(_, o)| *o as usize);
            assert_eq!(found, Some(offset), "{name}.{member}");
        }
    }
}

/// Draws `draw` into a cleared `width x height` Rgba8Unorm target and
/// reads it back, row-major.
fn draw_and_read(
    gpu: &ivga::render::gpu::Gpu,
    width: u32,
    height: u32,
    clear: [f64; 3],
    draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
) -> Vec<[u8; 4]> {
    draw_and_read_into(gpu, TARGET, width, height, clear, false, draw)
}

/// [`draw_and_read`], with a `Depth32Float` target cleared to 1 when
/// `depth`.
fn draw_and_read_with_depth(
    gpu: &ivga::render::gpu::Gpu,
    width: u32,
    height: u32,
    clear: [f64; 3],
    depth: bool,
    draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
) -> Vec<[u8; 4]> {
    draw_and_read_into(gpu, TARGET, width, height, clear, depth, draw)
}

/// [`draw_and_read_with_depth`] into a target of `format` (8 bits a
/// channel).
fn draw_and_read_into(
    gpu: &ivga::render::gpu::Gpu,
    format: wgpu::TextureFormat,
    width: u32,
    height: u32,
    clear: [f64; 3],
    depth: bool,
    draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
) -> Vec<[u8; 4]> {
    let device = &gpu.device;
    let depth_view = depth.then(|| {
        device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("view test depth"),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Depth32Float,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                texture_binding_view_dimension: None,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor::default())
    });
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("view test target"),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        texture_binding_view_dimension: None,
        view_formats: &[],
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    // Rows of a texture-to-buffer copy are padded to 256 bytes.
    let row = (4 * width).div_ceil(256) * 256;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("view test readback"),
        size: u64::from(row * height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
    {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("view test"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: clear[0],
                        g: clear[1],
                        b: clear[2],
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: depth_view.as_ref().map(|view| {
                wgpu::RenderPassDepthStencilAttachment {
                    view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        draw(&mut pass);
    }
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: None,
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    gpu.queue.submit([encoder.finish()]);
    buffer
        .slice(..)
        .map_async(wgpu::MapMode::Read, |r| r.expect("map"));
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .expect("poll");
    let bytes = buffer
        .slice(..)
        .get_mapped_range()
        .expect("mapped")
        .to_vec();
    (0..height)
        .flat_map(|y| {
            let start = (y * row) as usize;
            bytes[start..start + 4 * width as usize]
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A linear 8-bit target, so that expected values need no sRGB curve.
const TARGET: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

fn unorm(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Each channel within 1 of the expected (rounding of the blend).
fn near(a: [u8; 4], b: [u8; 4]) -> bool {
    a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= 1)
}

#[test]
fn the_overlay_pass_draws_every_font_pixel_of_its_layout() {
    let Some(gpu) = super::gpu() else { return };
    let (w, h) = (48u32, 32u32);
    let (scale, origin) = (3.0f32, [4.0f32, 4.0]);
    let text = "A1";
    let glyphs = overlay::layout(&[text.to_string()], origin, scale);
    let mut pass = Overlay::new(&gpu.device, TARGET);
    assert_eq!(pass.prepare(&gpu.queue, &glyphs, w, h), 0);
    let back = 0.5f32;
    let pixels = draw_and_read(gpu, w, h, [f64::from(back); 3], |p| pass.draw(p));
    let t = overlay::TEXT;
    let text_px = [unorm(t[0]), unorm(t[1]), unorm(t[2]), 255];
    // ALPHA_BLENDING: src * a + dst * (1 - a) on colour, over an opaque dst.
    let a = overlay::PANEL_COLOUR[3];
    let panel_px = [
        unorm(back * (1.0 - a)),
        unorm(back * (1.0 - a)),
        unorm(back * (1.0 - a)),
        255,
    ];
    let mut checked = 0;
    for (col, c) in text.chars().enumerate() {
        let g = font::glyph(c);
        for fy in 0..GLYPH_H {
            for fx in 0..GLYPH_W {
                // The centre window pixel of font pixel (fx, fy).
                let x = (origin[0] + (col as u32 * ADVANCE + fx) as f32 * scale + 1.0) as u32;
                let y = (origin[1] + fy as f32 * scale + 1.0) as u32;
                let got = pixels[(y * w + x) as usize];
                let want = if font::pixel(g, fx, fy) {
                    text_px
                } else {
                    panel_px
                };
                assert!(
                    near(got, want),
                    "{c} ({fx},{fy}) at ({x},{y}): {got:?}, want {want:?}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 2 * GLYPH_W * GLYPH_H);
    // Outside the panel the target is untouched.
    let corner = pixels[(w * h - 1) as usize];
    assert!(
        near(corner, [unorm(back), unorm(back), unorm(back), 255]),
        "{corner:?}"
    );
}

#[test]
fn the_probe_pass_draws_valid_probes_in_their_colour_and_invalid_ones_as_crosses() {
    let Some(gpu) = super::gpu() else { return };
    let (w, h) = (64u32, 48u32);
    let cam = ivga::render::Camera::look_at(
        [0.0, -4.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        40f32.to_radians(),
        w,
        h,
        0.1,
        10.0,
    )
    .expect("camera");
    let colour = [0.25, 0.5, 0.75];
    let probes = [
        Probe {
            pos: [0.0, 0.0, 0.0],
            valid: 1,
            colour,
            _pad: 0.0,
        },
        Probe {
            pos: [0.6, 0.0, 0.3],
            valid: 0,
            colour: [0.0; 3],
            _pad: 0.0,
        },
    ];
    let pass = ProbePass::new(&gpu.device, TARGET, None, &probes);
    assert_eq!(pass.count(), 2);
    pass.prepare(
        &gpu.queue,
        cam.view_projection(),
        Vec3::from(cam.eye()),
        1.0,
        w,
        h,
    );
    let pixels = draw_and_read(gpu, w, h, [0.5; 3], |p| pass.draw(p));
    let grey = [unorm(0.5), unorm(0.5), unorm(0.5), 255];
    let at = |x: f32, y: f32| pixels[(y as u32 * w + x as u32) as usize];
    let [x0, y0, _] = cam.project(probes[0].pos).expect("in view");
    let want = [unorm(colour[0]), unorm(colour[1]), unorm(colour[2]), 255];
    assert!(
        near(at(x0, y0), want),
        "valid probe centre {:?}",
        at(x0, y0)
    );
    // The pixel whose centre lies 2.5 to 3.5 pixels right of the centre
    // of the 7-pixel square is on its rim (beyond 0.7 of the half edge),
    // grey 0.05.
    let rim = at((x0 + 2.0).ceil(), y0);
    assert!(
        near(rim, [unorm(0.05), unorm(0.05), unorm(0.05), 255]),
        "rim {rim:?}"
    );
    let [x1, y1, _] = cam.project(probes[1].pos).expect("in view");
    assert!(
        near(at(x1, y1), [255, 0, 255, 255]),
        "cross centre {:?}",
        at(x1, y1)
    );
    // 2.5 to 3.5 pixels right of the centre is off both diagonals.
    assert!(
        near(at(x1 + 2.5, y1), grey),
        "beside the cross {:?}",
        at(x1 + 2.5, y1)
    );
    // Nothing else is drawn: count the pixels touched.
    let touched = pixels.iter().filter(|p| !near(**p, grey)).count();
    let most = 2 * (probe::PROBE_PIXELS.ceil() as usize + 1).pow(2);
    assert!(touched > 0 && touched <= most, "{touched} pixels touched");
}

/// The forward pass's vertex (position, normal, corner, triangle id), as
/// the residency overlay reads it.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SceneVertex {
    position: [f32; 3],
    normal: [f32; 3],
    corner: u32,
    triangle: u32,
}

#[test]
fn the_residency_overlay_tints_each_triangle_by_its_state() {
    use ivga::render::gpu::residency::{ResidencyPass, TileState};
    use wgpu::util::DeviceExt;
    let Some(gpu) = super::gpu() else { return };
    let (w, h) = (32u32, 16u32);
    // Two triangles given in clip space (identity view-projection): the
    // left one covers x < -0.2, the right one x > 0.2, both mid-depth.
    let v = |x: f32, y: f32, corner: u32, triangle: u32| SceneVertex {
        position: [x, y, 0.5],
        normal: [0.0, 0.0, 1.0],
        corner,
        triangle,
    };
    let vertices = [
        v(-1.0, -1.0, 0, 0),
        v(-0.2, -1.0, 1, 0),
        v(-1.0, 1.0, 2, 0),
        v(0.2, -1.0, 0, 1),
        v(1.0, -1.0, 1, 1),
        v(1.0, 1.0, 2, 1),
    ];
    let buffer = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("residency test vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
    let attributes =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32, 3 => Uint32];
    let layout = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<SceneVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &attributes,
    };
    let pass = ResidencyPass::new(
        &gpu.device,
        TARGET,
        wgpu::TextureFormat::Depth32Float,
        layout,
        &[TileState::Resident, TileState::VertexNormals],
    );
    pass.prepare(&gpu.queue, glam::Mat4::IDENTITY);
    let pixels = draw_and_read_with_depth(gpu, w, h, [0.5; 3], true, |p| pass.draw(p, &buffer, 6));
    // ALPHA_BLENDING of the shader's tints (alpha 0.45) over grey 0.5.
    let tint = |c: [f32; 3]| {
        let a = 0.45;
        [
            unorm(c[0] * a + 0.5 * (1.0 - a)),
            unorm(c[1] * a + 0.5 * (1.0 - a)),
            unorm(c[2] * a + 0.5 * (1.0 - a)),
            255,
        ]
    };
    // Pixel (1, 8) is deep inside the left triangle, (30, 8) in the right.
    let left = pixels[(8 * w + 1) as usize];
    let right = pixels[(8 * w + 30) as usize];
    let middle = pixels[(8 * w + 16) as usize];
    assert!(near(left, tint([0.1, 0.8, 0.1])), "resident {left:?}");
    assert!(
        near(right, tint([0.95, 0.35, 0.0])),
        "vertex normals {right:?}"
    );
    assert!(
        near(middle, [unorm(0.5), unorm(0.5), unorm(0.5), 255]),
        "between {middle:?}"
    );
    // Updating the second triangle to pending turns it yellow.
    pass.update(&gpu.queue, 1, &[TileState::Pending]);
    let pixels = draw_and_read_with_depth(gpu, w, h, [0.5; 3], true, |p| pass.draw(p, &buffer, 6));
    let right = pixels[(8 * w + 30) as usize];
    assert!(near(right, tint([0.9, 0.8, 0.05])), "pending {right:?}");
}

#[test]
fn the_present_pass_encodes_radiance_as_ivga_render_writes_its_png() {
    use ivga::render::gpu::forward::TARGET_FORMAT;
    use ivga::render::gpu::present::PresentPass;
    let Some(gpu) = super::gpu() else { return };
    let (w, h) = (16u32, 4u32);
    // A ramp of radiance from 0 to 1.5 (over 1 is clamped), a colour per
    // row, as the forward pass would leave it.
    let radiance: Vec<[f32; 4]> = (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let v = 1.5 * x as f32 / (w - 1) as f32;
                let tint = [
                    [1.0, 1.0, 1.0],
                    [1.0, 0.5, 0.25],
                    [0.1, 1.0, 0.3],
                    [0.02, 0.05, 1.0],
                ];
                let t = tint[y as usize];
                [v * t[0], v * t[1], v * t[2], 1.0]
            })
        })
        .collect();
    let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("present test radiance"),
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: TARGET_FORMAT,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        texture_binding_view_dimension: None,
        view_formats: &[],
    });
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        bytemuck::cast_slice(&radiance),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(16 * w),
            rows_per_image: None,
        },
        wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
    );
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let pass = PresentPass::new(&gpu.device, format);
    let group = pass.bind(&gpu.device, &view);
    let pixels = draw_and_read_into(gpu, format, w, h, [0.0; 3], false, |p| pass.draw(p, &group));
    for (i, (got, want)) in pixels.iter().zip(&radiance).enumerate() {
        let png = ivga::render::color::linear_to_srgb8([want[0], want[1], want[2]]);
        // The hardware's sRGB encode and linear_to_srgb8's may round the
        // same value to neighbouring levels.
        assert!(
            got[..3].iter().zip(&png).all(|(a, b)| a.abs_diff(*b) <= 1),
            "pixel {i}: {got:?}, the PNG has {png:?}"
        );
    }
}

#[test]
fn ivga_view_without_a_display_is_an_error_not_a_panic() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ivga"))
        .args(["view", "fixtures/scenes/room.toml"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("run ivga");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no display to open a window on"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
