//! Rule sets for the server and `rulesim run`: the bundled merge rules and rule set files.

use std::path::Path;
use std::sync::Arc;

use rulesim_schemas::SourceText;
use rulesim_world::{RuleBook, RuleSetError};

/// Name shown for the bundled rule set.
pub const BUNDLED_RULES_NAME: &str = "<bundled scenarios/rules/merge.toml>";
/// The bundled merge rules (zipper, safe distance, collision).
pub const BUNDLED_RULES_TEXT: &str = include_str!("../../../scenarios/rules/merge.toml");

/// Why a rule set could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum RulesLoadError {
    /// The file cannot be read.
    #[error("cannot read rule set {path}: {cause}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The file is not a valid rule set.
    #[error(transparent)]
    Invalid(#[from] RuleSetError),
}

/// The bundled merge rules.
pub fn bundled_rules() -> Result<Arc<RuleBook>, RulesLoadError> {
    let src = SourceText::new(BUNDLED_RULES_NAME, BUNDLED_RULES_TEXT);
    Ok(Arc::new(RuleBook::load(&src)?))
}

/// Loads a rule set file.
pub fn load_rules(path: &Path) -> Result<Arc<RuleBook>, RulesLoadError> {
    let text = rulesim_schemas::input::read_text(path, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| RulesLoadError::Read {
            path: path.display().to_string(),
            cause,
        })?;
    let src = SourceText::new(path.display().to_string(), text);
    Ok(Arc::new(RuleBook::load(&src)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_rules_load() {
        let b = bundled_rules().unwrap();
        let names: Vec<&str> = b.rules().iter().map(|r| r.name()).collect();
        assert_eq!(names, ["zipper", "safe_distance", "collision"]);
    }

    #[test]
    fn missing_file_is_named() {
        let e = load_rules(Path::new("/nonexistent/r.toml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("cannot read rule set /nonexistent/r.toml")
        );
    }
}
