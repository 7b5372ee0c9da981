//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct AamArgs {}

/// Runs the command (in progress).
pub fn run(_args: AamArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct TrackArgs {}

/// Runs the command (in progress).
pub fn run_track(_args: TrackArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs the command (in progress).
pub fn bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
