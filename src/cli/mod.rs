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

/// Result of a subcommand: the exit code on success, an error otherwise.
pub type CmdResult = anyhow::Result<std::process::ExitCode>;
