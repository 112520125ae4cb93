//! `synergait compare` (placeholder during bring-up).
/// Arguments.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {}
/// Run.
pub fn run(_a: CompareArgs) -> anyhow::Result<()> { anyhow::bail!("not built yet") }
