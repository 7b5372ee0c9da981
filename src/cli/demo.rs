//! `jphmm demo` (in progress).

/// Arguments (in progress).
#[derive(Debug, clap::Args)]
pub struct DemoArgs {}

/// Runs the command (in progress).
pub fn run(_args: DemoArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
