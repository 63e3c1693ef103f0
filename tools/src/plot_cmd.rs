//! `wbc plot DIR`: PNG plots of a `wbc record` recording.

use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct PlotArgs {
    /// Directory written by `wbc record`.
    dir: PathBuf,
}

pub fn run(args: PlotArgs) -> Result<()> {
    bail!("wbc plot is not implemented yet (would read {})", args.dir.display())
}
