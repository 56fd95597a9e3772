//! `ivga inspect` (placeholder).
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_a: Args, _g: &Global) -> CmdResult {
    anyhow::bail!("not built yet")
}
