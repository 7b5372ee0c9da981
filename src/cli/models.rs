//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct TrainArgs {}

/// Runs the command (in progress).
pub fn train(_args: TrainArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {}

/// Runs the command (in progress).
pub fn generate(_args: GenerateArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct FiguresArgs {}

/// Runs the command (in progress).
pub fn figures(_args: FiguresArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs the command (in progress).
pub fn bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
