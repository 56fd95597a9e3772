//! Subcommands. Each file parses its own arguments and calls the library.

pub mod build;
pub mod container;
pub mod convert;
pub mod generate;
pub mod inspect;
pub mod progress;
pub mod query;
pub mod render;
pub mod simplify;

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
