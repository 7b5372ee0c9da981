//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct SessionArgs {}

/// Runs the command (in progress).
pub fn run(_args: SessionArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
