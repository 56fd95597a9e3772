//! What the viewer's keys do and what its overlay says: the key table,
//! the toggles they flip, the frame timer and the status lines.
//!
//! Input: key codes and present times. Output: [`Toggles`], the smoothed
//! frame time and the overlay's lines of text. A few bytes of state, no
//! allocation but the lines, no device, no threads: `tests/gpu/view.rs`
//! checks it without a window.

use std::time::Instant;

use winit::keyboard::KeyCode;

use super::controls::Mode;
use super::forward::LightMode;

/// The keys, as `--help` prints them and `H` shows them on screen.
pub const KEYS: &[(&str, &str)] = &[
    ("1/2/3", "direct / indirect / both"),
    ("N", "normal maps on / off"),
    ("P", "probes (invalid: magenta)"),
    ("T", "tile residency"),
    ("O/F", "orbit / fly camera"),
    ("drag", "turn (orbit), look (fly)"),
    ("wheel", "closer / farther (orbit)"),
    ("WASD", "fly: move (Shift: faster)"),
    ("E/Q", "fly: up / down"),
    ("H", "this help"),
    ("Esc", "quit"),
];

/// [`KEYS`] as lines of text, for `ivga view --help`.
pub fn keys_help() -> String {
    let mut s = String::from("Keys:\n");
    for (k, what) in KEYS {
        s.push_str(&format!("  {k:<10} {what}\n"));
    }
    s
}

/// The name the overlay gives a light mode.
pub fn light_name(m: LightMode) -> &'static str {
    match m {
        LightMode::Direct => "direct",
        LightMode::Indirect => "indirect",
        LightMode::Both => "both",
    }
}

/// What a key press asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Light(LightMode),
    NormalMaps,
    Probes,
    Residency,
    Orbit,
    Fly,
    Help,
    Quit,
}

/// The action of key `code`, if it has one ([`KEYS`]).
pub fn action(code: KeyCode) -> Option<Action> {
    Some(match code {
        KeyCode::Digit1 | KeyCode::Numpad1 => Action::Light(LightMode::Direct),
        KeyCode::Digit2 | KeyCode::Numpad2 => Action::Light(LightMode::Indirect),
        KeyCode::Digit3 | KeyCode::Numpad3 => Action::Light(LightMode::Both),
        KeyCode::KeyN => Action::NormalMaps,
        KeyCode::KeyP => Action::Probes,
        KeyCode::KeyT => Action::Residency,
        KeyCode::KeyO => Action::Orbit,
        KeyCode::KeyF => Action::Fly,
        KeyCode::KeyH => Action::Help,
        KeyCode::Escape => Action::Quit,
        _ => return None,
    })
}

/// What the frame shows, as the keys set it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Toggles {
    pub light: LightMode,
    pub normal_maps: bool,
    pub probes: bool,
    pub residency: bool,
    pub help: bool,
}

impl Default for Toggles {
    fn default() -> Toggles {
        Toggles {
            light: LightMode::Both,
            normal_maps: true,
            probes: false,
            residency: false,
            help: false,
        }
    }
}

impl Toggles {
    /// Applies `a` (camera switches and quitting are the caller's).
    pub fn apply(&mut self, a: Action) {
        match a {
            Action::Light(m) => self.light = m,
            Action::NormalMaps => self.normal_maps = !self.normal_maps,
            Action::Probes => self.probes = !self.probes,
            Action::Residency => self.residency = !self.residency,
            Action::Help => self.help = !self.help,
            Action::Orbit | Action::Fly | Action::Quit => {}
        }
    }
}

/// The frame timer: the time between presents, smoothed exponentially
/// over about [`FrameTimer::SPAN`] frames so that the figure on screen can
/// be read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTimer {
    last: Option<Instant>,
    /// Smoothed frame time, milliseconds (0 before the second frame).
    pub ms: f32,
    pub frames: u64,
}

impl Default for FrameTimer {
    fn default() -> FrameTimer {
        FrameTimer::new()
    }
}

impl FrameTimer {
    /// Frames the smoothing spans (its weight is `1 / SPAN`).
    pub const SPAN: f32 = 20.0;

    pub fn new() -> FrameTimer {
        FrameTimer {
            last: None,
            ms: 0.0,
            frames: 0,
        }
    }

    /// Records a frame at `now`; returns the seconds since the previous
    /// one (0 for the first), for the camera's motion.
    pub fn tick(&mut self, now: Instant) -> f32 {
        self.frames += 1;
        let Some(last) = self.last.replace(now) else {
            return 0.0;
        };
        let dt = now.saturating_duration_since(last).as_secs_f32();
        let ms = 1e3 * dt;
        self.ms = if self.frames == 2 {
            ms
        } else {
            self.ms + (ms - self.ms) / Self::SPAN
        };
        dt
    }

    /// Frames a second at the smoothed frame time (0 before it is known).
    pub fn fps(&self) -> f32 {
        if self.ms > 0.0 {
            1e3 / self.ms
        } else {
            0.0
        }
    }
}

/// The overlay's lines: frame time always, then the state, and the keys
/// when `toggles.help` is set.
pub fn status_lines(
    timer: &FrameTimer,
    toggles: &Toggles,
    mode: &Mode,
    probes: (u32, u32),
) -> Vec<String> {
    let mut lines = vec![format!("{:.1} ms  {:.0} fps", timer.ms, timer.fps())];
    let camera = match mode {
        Mode::Orbit(_) => "orbit",
        Mode::Fly(_) => "fly",
    };
    lines.push(format!(
        "{} light  maps {}  {}",
        light_name(toggles.light),
        if toggles.normal_maps { "on" } else { "off" },
        camera
    ));
    if toggles.probes {
        lines.push(format!("probes {} ({} invalid)", probes.0, probes.1));
    }
    if toggles.residency {
        lines.push("tiles green resident, yellow pending".to_string());
        lines.push("orange vertex normals".to_string());
    }
    if toggles.help {
        lines.extend(KEYS.iter().map(|(k, what)| format!("{k:>5}  {what}")));
    } else {
        lines.push("H: keys".to_string());
    }
    lines
}
