//! `ivga view SCENE_OR_ASSET`: parses the arguments, opens the interactive viewer
//! ([`ivga::render::gpu::view::run`]) and reports how many frames it drew.
//! No display or no adapter is an error (exit 1) with the reason, never a
//! panic.

use std::path::PathBuf;
use std::process::ExitCode;

use ivga::render::gpu::view::{self, ViewOptions};

use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
#[command(after_help = view::keys_help())]
pub struct Args {
    /// The scene file (TOML; see docs/scene.md; a lit folder's scene.toml
    /// from `ivga light` has the grids the probe view draws), or a bare
    /// .ivga asset (lit and framed as `ivga render` does).
    #[arg(value_name = "SCENE_OR_ASSET")]
    pub scene: PathBuf,
    /// The scene camera to start from (default: the scene's first; an
    /// asset's is the one `ivga render` frames it with).
    #[arg(long)]
    pub camera: Option<String>,
    /// Window width, pixels.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(16..=16384))]
    pub width: u32,
    /// Window height, pixels.
    #[arg(long, default_value_t = 768, value_parser = clap::value_parser!(u32).range(16..=16384))]
    pub height: u32,
    /// Sub-patches of each rectangle or disk light, each shadowed from its
    /// centre: a square (1, 4, 9, 16, ...; see docs/render.md).
    #[arg(long, default_value_t = ivga::render::gpu::shadow::DEFAULT_AREA_SAMPLES)]
    pub area_shadow_samples: u32,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let report = view::run(ViewOptions {
        input: a.scene,
        width: a.width,
        height: a.height,
        camera: a.camera,
        area_shadow_samples: a.area_shadow_samples,
    })?;
    if g.json {
        let first_ms = report.first_frame.map(|d| d.as_secs_f64() * 1e3);
        println!(
            "{}",
            serde_json::json!({
                "adapter": report.adapter,
                "frames": report.frames,
                "first_frame_ms": first_ms,
                "frame_ms": report.frame_ms,
            })
        );
    } else if !g.quiet {
        println!(
            "view: {} frames on {}, last frame time {:.1} ms",
            report.frames, report.adapter, report.frame_ms
        );
    }
    Ok(ExitCode::SUCCESS)
}
