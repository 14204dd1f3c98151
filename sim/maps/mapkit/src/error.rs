//! The error every importer returns: file, element, line and column.

use crate::xml::Pos;

/// Why a map file could not be imported, by any importer (the type every format shares). Every variant names the file; element errors
/// name the element and where it starts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportError {
    /// The text is not well-formed XML (a truncated file, for one).
    #[error("{file}:{line}:{col}: not a well-formed XML file: {message}")]
    Xml {
        /// The file.
        file: String,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        col: u32,
        /// The parser's message.
        message: String,
    },
    /// An element is missing something, has a bad value or refers to what is not there.
    #[error("{file}:{line}:{col}: {element}: {message}")]
    Element {
        /// The file.
        file: String,
        /// Line of the element (1-based).
        line: u32,
        /// Column of the element (1-based).
        col: u32,
        /// The element (`lanelet 20`, `way 11 (left bound of lanelet 20)`, `node 7`; OpenDRIVE:
        /// `road 0 geometry`, `road 0 lane -2`).
        element: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The map as a whole cannot become a rulesim road.
    #[error("{file}: {message}")]
    Map {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The options are not usable.
    #[error("{0}")]
    Options(String),
}

impl ImportError {
    /// An element error: `file:line:col: element: message`.
    pub fn element(file: &str, at: Pos, element: &str, message: String) -> Self {
        ImportError::Element {
            file: file.to_string(),
            line: at.line,
            col: at.col,
            element: element.to_string(),
            message,
        }
    }

    /// An error of the map as a whole: `file: message`.
    pub fn map(file: &str, message: String) -> Self {
        ImportError::Map {
            file: file.to_string(),
            message,
        }
    }
}
