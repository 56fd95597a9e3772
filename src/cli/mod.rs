//! Subcommands. Each file parses its own arguments and calls the library.

pub mod build;
pub mod container;
pub mod convert;
pub mod generate;
pub mod gpu_render;
pub mod inspect;
pub mod light;
pub mod points;
pub mod progress;
pub mod query;
pub mod reference;
pub mod render;
pub mod simplify;
pub mod view;

/// Flags shared by every subcommand.
#[derive(clap::Args, Clone, Debug)]
pub struct Global {
    /// Print nothing but errors (no progress bar, no report).
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Print a machine-readable JSON summary on stdout instead of the report.
    #[arg(long, global = true)]
    pub json: bool,
}

/// A usage error that only the whole command line shows (clap judged
/// each argument alone): `main` exits with 2 for it, as clap does for its
/// own, and as the README promises for every usage error.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Usage(pub String);

/// Refuses an output whose extension names another format than the one
/// `tool` writes (`wants`: its extensions, without the dot, the usual
/// first): `convert -o x.xyz` wrote a
/// binary PLY named `.xyz`, which `inspect` then refused by its name. A
/// name without an extension, or with one no format claims, is taken as
/// given.
pub fn check_output_extension(
    path: &std::path::Path,
    wants: &[&str],
    tool: &str,
) -> Result<(), Usage> {
    const FORMATS: [&str; 17] = [
        "ivga", "ply", "xyz", "pts", "txt", "csv", "conf", "png", "exr", "json", "obj", "stl",
        "las", "laz", "e57", "glb", "gltf",
    ];
    let Some(ext) = path.extension().and_then(|e| e.to_str()) else {
        return Ok(());
    };
    let ext = ext.to_ascii_lowercase();
    if !wants.contains(&ext.as_str()) && FORMATS.contains(&ext.as_str()) {
        return Err(Usage(format!(
            "{}: `ivga {tool}` writes .{want}, but the name ends in .{ext}, which names \
             another format; name the output *.{want}",
            path.display(),
            want = wants.first().copied().unwrap_or_default(),
        )));
    }
    Ok(())
}

/// Value parsers for numbers whose range clap cannot state: a value out
/// of range is then a usage error (exit 2) with the option's own message,
/// found before any file is opened. The arguments that use them also set
/// `allow_negative_numbers`, so that `--cell -1` reaches the parser
/// instead of reading as an unknown flag `-1`.
fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("'{s}': expected a number"))
}

/// A finite number above 0 (a cell size, a texel size, a period).
pub fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a positive finite number, found {s}"))
    }
}

/// A finite number of at least 0 (a noise sigma, a tolerance).
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a finite number >= 0, found {s}"))
    }
}

/// A cell count for the bake's reach: above 0 and at most 4 (the
/// locator's memory grows with the cube of the reach).
pub fn reach_cells(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 && v <= 4.0 {
        Ok(v)
    } else {
        Err(format!(
            "expected a number of cells above 0 and at most 4, found {s}"
        ))
    }
}

/// A field of view in degrees, strictly between 0 and 180.
pub fn field_of_view(s: &str) -> Result<f32, String> {
    let v = number(s)?;
    if v > 0.0 && v < 180.0 {
        Ok(v as f32)
    } else {
        Err(format!("expected degrees between 0 and 180, found {s}"))
    }
}

/// A contrast in `[0, 1)`.
pub fn unit_contrast(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected a number in [0, 1), found {s}"))
    }
}

/// Result of a subcommand: the exit code on success, an error otherwise.
pub type CmdResult = anyhow::Result<std::process::ExitCode>;

/// The report lines for the rows the readers dropped and the normals they
/// could not use (`first`: where the first dropped row is); none when the
/// scans were clean.
fn print_rejects(r: &ivga::scan::Rejects, first: Option<&str>) {
    if r.rows_dropped() > 0 {
        println!(
            "  rejected    {} rows dropped ({}){}",
            r.rows_dropped(),
            r.kinds(),
            first
                .map(|at| format!(", the first at {at}"))
                .unwrap_or_default()
        );
    }
    if r.bad_normals > 0 {
        println!(
            "  normals     {} points with a zero or non-finite normal (kept without one)",
            r.bad_normals
        );
    }
}
