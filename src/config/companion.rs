//! Placeholder: filled by the issue that owns `params/companion`.

use super::ConfigError;
use std::path::Path;

/// Load and validate (placeholder: accepts any TOML table).
pub fn load(path: &Path) -> Result<toml::Table, ConfigError> {
    super::read_toml(path)
}
