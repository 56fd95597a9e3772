//! `ivga generate`: parses the arguments, calls
//! [`ivga::synth::generate::generate`] (a procedural scan of any size,
//! [`ivga::synth`], written as one PLY or XYZ file, atomically, in memory
//! bounded whatever `--points` is: see there) with a progress bar, and
//! prints its report.
//!
//! Normals written to the file are the exact normals of the noise-free
//! surface, tilted by `--normal-noise` (default 0, i.e. exact to f32
//! rounding), whatever the position noise: a scanner's normals come from a
//! fit over many points, which averages the per-point range noise away.

use std::path::PathBuf;
use std::process::ExitCode;

use ivga::synth::generate::{self, Format, GenerateOptions};
use ivga::synth::{Noise, Options, Sampling, ShapeKind};

use super::progress::Bar;
use super::{CmdResult, Global};

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ShapeArg {
    Statue,
    BasRelief,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    PlyBinaryLe,
    PlyBinaryBe,
    PlyAscii,
    Xyz,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The surface: a statue (closed, 2 m tall) or a bas-relief (1 m x 0.7 m
    /// slab).
    #[arg(long, value_enum, default_value = "statue")]
    shape: ShapeArg,
    /// Number of points.
    #[arg(long, default_value_t = 1_000_000, allow_negative_numbers = true)]
    points: u64,
    /// Seed of the random streams; the same arguments give the same bytes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Standard deviation of the position noise along the normal, metres.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = super::non_negative)]
    noise: f64,
    /// Standard deviation of the tangential position noise, metres
    /// (default: a fifth of --noise).
    #[arg(long, allow_negative_numbers = true, value_parser = super::non_negative)]
    tangential_noise: Option<f64>,
    /// Standard deviation of the normals' tilt, radians.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = super::non_negative)]
    normal_noise: f64,
    /// Contrast in [0, 1) of scanner-sweep density stripes.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = super::unit_contrast)]
    stripes: f64,
    /// Period of the density stripes, metres.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true, value_parser = super::positive)]
    stripe_period: f64,
    /// Number of unscanned holes.
    #[arg(long, default_value_t = 0)]
    holes: u32,
    /// Write a per-point colour (a procedural marble albedo).
    #[arg(long)]
    colors: bool,
    /// Write normals (the default).
    #[arg(long, overrides_with = "no_normals")]
    normals: bool,
    /// Do not write normals.
    #[arg(long, overrides_with = "normals")]
    no_normals: bool,
    /// PLY: store positions as `float` (as most scanners do) instead of
    /// `double`; the shapes are centred on the origin, so nothing is lost
    /// beyond f32 rounding.
    #[arg(long)]
    float: bool,
    /// Output encoding.
    #[arg(long, value_enum, default_value = "ply-binary-le")]
    format: FormatArg,
    /// Output file.
    #[arg(short, long)]
    output: PathBuf,
    /// Replace the output if it exists.
    #[arg(long)]
    force: bool,
    /// Points per parallel chunk.
    #[arg(long, default_value_t = 1 << 15, hide = true)]
    chunk_points: u64,
}

pub fn run(a: Args, g: &Global) -> CmdResult {
    let exts: &[&str] = match a.format {
        FormatArg::Xyz => &["xyz", "pts", "txt", "csv"],
        _ => &["ply"],
    };
    super::check_output_extension(&a.output, exts, "generate")?;
    let opts = Options {
        shape: match a.shape {
            ShapeArg::Statue => ShapeKind::Statue,
            ShapeArg::BasRelief => ShapeKind::BasRelief,
        },
        seed: a.seed,
        noise: Noise {
            sigma_normal: a.noise,
            sigma_tangent: a.tangential_noise.unwrap_or(0.2 * a.noise),
            normal_angle: a.normal_noise,
        },
        sampling: Sampling {
            stripes: a.stripes,
            stripe_period: a.stripe_period,
            holes: a.holes,
        },
    };
    let options = GenerateOptions {
        options: opts,
        points: a.points,
        format: match a.format {
            FormatArg::PlyBinaryLe => Format::PlyBinaryLe,
            FormatArg::PlyBinaryBe => Format::PlyBinaryBe,
            FormatArg::PlyAscii => Format::PlyAscii,
            FormatArg::Xyz => Format::Xyz,
        },
        normals: !a.no_normals,
        colors: a.colors,
        float: a.float,
        output: a.output.clone(),
        force: a.force,
        chunk_points: a.chunk_points,
    };
    // The bar's total is in bytes; text rows vary in length, so it is
    // estimated from the first chunk and fixed thereafter.
    let mut bar: Option<Bar> = None;
    let generated = generate::generate(&options, &mut |points, bytes| {
        let b = bar.get_or_insert_with(|| {
            let total = (bytes as f64 / points.max(1) as f64 * a.points as f64) as u64;
            Bar::new(&[total], g.quiet || g.json, "generate")
        });
        ivga::pipeline::Progress::update(&b.for_input(0), 0, bytes, points);
    });
    if let Some(b) = &bar {
        b.finish();
    }
    let summary = generated?;
    let (file_bytes, seconds) = (summary.file_bytes, summary.seconds);
    if g.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !g.quiet {
        eprintln!(
            "wrote {} points ({:.1} MB) to {} in {:.2} s: {:.1} MB/s, {:.2} Mpts/s",
            summary.points,
            file_bytes as f64 / 1e6,
            a.output.display(),
            seconds,
            summary.mb_per_s,
            summary.points_per_s / 1e6
        );
    }
    Ok(ExitCode::SUCCESS)
}
