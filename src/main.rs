//! The `ivga` command line: parse arguments, call the library, report.
//!
//! Exit codes: 0 on success, 1 on a failure the user can fix (bad input, a
//! damaged file, an output that already exists), 2 on usage errors (clap's
//! own code for bad arguments).

mod cli;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Turns raw 3D scans into compact .ivga assets: out-of-core
/// simplification and normal-map tiles (the Irradiance Vector Grids and a
/// wgpu renderer are coming, not written yet).
#[derive(Parser)]
#[command(name = "ivga", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(flatten)]
    global: cli::Global,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read scans through the streaming pipeline and report what they hold.
    Inspect(cli::inspect::Args),
    /// Convert scans (PLY, XYZ/PTS/TXT, a .conf set) into one binary PLY.
    Convert(cli::convert::Args),
    /// Write a procedural scan (statue, bas-relief) of any size, streaming.
    Generate(cli::generate::Args),
    /// Simplify scans into an .ivga asset holding the low-resolution mesh.
    Simplify(cli::simplify::Args),
    /// Build a whole asset: simplify, then bake the normal-map tiles.
    Build(cli::build::Args),
    /// Bake the normal-map tiles of an asset's mesh from its scans again.
    Bake(cli::build::RebakeArgs),
    /// Query an asset: projections onto its mesh and the baked normals there.
    Query(cli::query::Args),
    /// Render an asset's mesh and its scans alike and compare them (CIE ΔE).
    Appearance(cli::render::Args),
    /// Path-trace a scene: irradiance at points, or an image (ground truth).
    Reference(cli::reference::Args),
    /// Precompute the scene's irradiance grids into a lit folder.
    Light(cli::light::Args),
    /// Render a scene or an asset on the GPU, headless, to PNG or EXR.
    Render(cli::gpu_render::Args),
    /// Describe an .ivga asset: version, chunks, sizes.
    Info(cli::container::InfoArgs),
    /// Check an .ivga asset's structure and every checksum.
    Verify(cli::container::VerifyArgs),
    /// Extract the parts of an .ivga asset as PLY, PNG and EXR files.
    Extract(cli::container::ExtractArgs),
    /// Open a window onto a scene: orbit and fly cameras, light toggles, probe view.
    View(cli::view::Args),
}

/// Lets a closed stdout end the process quietly, as it ends `cat`.
///
/// Rust ignores SIGPIPE, so `ivga inspect --json | head -1` would make the
/// next `println!` panic with "Broken pipe"; a report nobody reads is not
/// an error, so restore the default action (termination by the signal).
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists;
    // SIG_DFL is a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    restore_sigpipe();
    ivga::pipeline::memory::tune_allocator();
    // Before any thread exists (they inherit the blocked signals): Ctrl-C,
    // SIGTERM and SIGHUP remove every temporary output file first.
    ivga::pipeline::output::remove_temps_on_signals();
    let cli = Cli::parse();
    let g = &cli.global;
    let result = match cli.command {
        Command::Inspect(a) => cli::inspect::run(a, g),
        Command::Convert(a) => cli::convert::run(a, g),
        Command::Generate(a) => cli::generate::run(a, g),
        Command::Simplify(a) => cli::simplify::run(a, g),
        Command::Build(a) => cli::build::run(a, g),
        Command::Bake(a) => cli::build::rebake(a, g),
        Command::Query(a) => cli::query::run(a, g),
        Command::Appearance(a) => cli::render::run(a, g),
        Command::Reference(a) => cli::reference::run(a, g),
        Command::Light(a) => cli::light::run(a, g),
        Command::Render(a) => cli::gpu_render::run(a, g),
        Command::Info(a) => cli::container::info(a, g),
        Command::Verify(a) => cli::container::verify(a, g),
        Command::Extract(a) => cli::container::extract(a, g),
        Command::View(a) => cli::view::run(a, g),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let mut shown = e.to_string();
            eprintln!("ivga: error: {shown}");
            // Library errors already include their cause in their message
            // (`path: os error`); print only causes that add something.
            let mut cause = e.source();
            while let Some(c) = cause {
                let text = c.to_string();
                if !shown.contains(&text) {
                    eprintln!("  caused by: {text}");
                    shown = text;
                }
                cause = c.source();
            }
            if e.downcast_ref::<cli::Usage>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
