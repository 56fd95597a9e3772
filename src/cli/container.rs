//! `ivga info`, `ivga verify`, `ivga extract` (placeholder).
use super::{CmdResult, Global};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {}
#[derive(clap::Args, Debug)]
pub struct VerifyArgs {}
#[derive(clap::Args, Debug)]
pub struct ExtractArgs {}

pub fn info(_a: InfoArgs, _g: &Global) -> CmdResult {
    anyhow::bail!("not built yet")
}
pub fn verify(_a: VerifyArgs, _g: &Global) -> CmdResult {
    anyhow::bail!("not built yet")
}
pub fn extract(_a: ExtractArgs, _g: &Global) -> CmdResult {
    anyhow::bail!("not built yet")
}
