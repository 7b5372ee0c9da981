//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct HmmArgs {}

/// Runs the command (in progress).
pub fn run(_args: HmmArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs the command (in progress).
pub fn bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
