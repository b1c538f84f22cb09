//! Placeholder: the companion issue fills `dynsoar log summary`.

/// Log commands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Summarise a tlog.
    Summary {
        /// The tlog file.
        file: std::path::PathBuf,
    },
}

/// Run.
pub fn run(_c: Command) -> anyhow::Result<()> {
    anyhow::bail!("this subcommand is not built yet")
}
