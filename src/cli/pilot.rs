//! `jphmm` commands (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct PilotArgs {}

/// Runs the command (in progress).
pub fn pilot(_args: PilotArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct RealismArgs {}

/// Runs the command (in progress).
pub fn realism(_args: RealismArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
