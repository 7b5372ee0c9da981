//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct AnalyseArgs {}

/// Runs the command (in progress).
pub fn run(_args: AnalyseArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
