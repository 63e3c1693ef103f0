//! `wbc record`: subscribes to state, command and diagnostics of a running loop and writes
//! them as CSV.

use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct RecordArgs {
    /// Directory for the CSVs and recording.json (created if missing).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: RecordArgs) -> Result<()> {
    bail!("wbc record is not implemented yet (would write {})", args.out.display())
}
