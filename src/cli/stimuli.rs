//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct PoolsArgs {}

/// Runs the command (in progress).
pub fn pools(_args: PoolsArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct ExportArgs {}

/// Runs the command (in progress).
pub fn export(_args: ExportArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs the command (in progress).
pub fn bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
