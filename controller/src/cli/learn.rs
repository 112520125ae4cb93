//! `synergait learn` (placeholder during bring-up).
/// Arguments.
#[derive(Debug, clap::Args)]
pub struct LearnArgs {}
/// Run.
pub fn run(_a: LearnArgs) -> anyhow::Result<()> { anyhow::bail!("not built yet") }
