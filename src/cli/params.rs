//! `dynsoar params`: validate parameter files.

use dynsoar::config::{check_file, FileKind};
use std::path::PathBuf;

/// Parameter-file commands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Validate parameter files (unknown keys, wrong types, values out of range, missing files).
    ///
    /// The kind is told from the directory (params/aircraft, environment, solver, sitl,
    /// companion) unless --kind is given. Exits non-zero if any file is refused.
    Check {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Kind of every file, overriding the directory rule.
        #[arg(long, value_enum)]
        kind: Option<FileKind>,
    },
}

/// Run.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Check { files, kind } => {
            let mut bad = 0usize;
            for f in &files {
                match check_file(f, kind) {
                    Ok(what) => println!("ok    {}: {what}", f.display()),
                    Err(e) => {
                        bad += 1;
                        eprintln!("error {e}");
                    }
                }
            }
            if bad > 0 {
                anyhow::bail!("{bad} of {} parameter files refused", files.len());
            }
            Ok(())
        }
    }
}
