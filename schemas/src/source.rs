//! Source text with positions: turns byte offsets (from TOML spans) into line/column and
//! formats "file:line:col: message" diagnostics.

use std::fmt;
use std::ops::Range;

/// 1-based line and column (column counted in characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineCol {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub col: usize,
}

impl fmt::Display for LineCol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// A named source text (a file's path and content).
#[derive(Debug, Clone)]
pub struct SourceText {
    /// The path or name shown in messages.
    pub name: String,
    /// The full text.
    pub text: String,
}

impl SourceText {
    /// Wraps a name and a text.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            text: text.into(),
        }
    }

    /// Line and column of a byte offset (clamped to the text).
    pub fn line_col(&self, offset: usize) -> LineCol {
        line_col(&self.text, offset)
    }

    /// "name:line:col" for the start of a span, or just "name" without one.
    pub fn locate(&self, span: Option<&Range<usize>>) -> String {
        match span {
            Some(r) => format!("{}:{}", self.name, self.line_col(r.start)),
            None => self.name.clone(),
        }
    }
}

/// Line and column of a byte offset in `text` (clamped to the text, snapped to a char boundary).
pub fn line_col(text: &str, offset: usize) -> LineCol {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = text[line_start..offset].chars().count() + 1;
    LineCol { line, col }
}

/// A file that could not be parsed as its format: where and what was expected.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}{}: {message}", at.map(|p| format!(":{p}")).unwrap_or_default())]
pub struct FormatError {
    /// The file's name.
    pub file: String,
    /// Position of the problem, when known.
    pub at: Option<LineCol>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl FormatError {
    /// Builds an error at a span of a source.
    pub fn at_span(
        src: &SourceText,
        span: Option<Range<usize>>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            file: src.name.clone(),
            at: span.map(|r| src.line_col(r.start)),
            message: message.into(),
        }
    }

    /// Converts a TOML parse/deserialize error, keeping its position and first message line.
    pub fn from_toml(src: &SourceText, err: &toml::de::Error) -> Self {
        let msg = err.message().trim().to_string();
        Self::at_span(src, err.span(), msg)
    }
}

/// Checks a file's `format` tag and `version` against what this build reads.
pub fn check_header(
    src: &SourceText,
    format: &serde_spanned::Spanned<String>,
    version: &serde_spanned::Spanned<u32>,
    expected_format: &str,
    expected_version: u32,
) -> Result<(), FormatError> {
    if format.get_ref() != expected_format {
        return Err(FormatError::at_span(
            src,
            Some(format.span()),
            format!(
                "expected format = \"{expected_format}\", found \"{}\"",
                format.get_ref()
            ),
        ));
    }
    if *version.get_ref() != expected_version {
        return Err(FormatError::at_span(
            src,
            Some(version.span()),
            format!(
                "unsupported {expected_format} version {}, this build reads version {expected_version}",
                version.get_ref()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let t = "ab\ncde\n\nf";
        assert_eq!(line_col(t, 0), LineCol { line: 1, col: 1 });
        assert_eq!(line_col(t, 1), LineCol { line: 1, col: 2 });
        assert_eq!(line_col(t, 3), LineCol { line: 2, col: 1 });
        assert_eq!(line_col(t, 5), LineCol { line: 2, col: 3 });
        assert_eq!(line_col(t, 8), LineCol { line: 4, col: 1 });
        assert_eq!(line_col(t, 999), LineCol { line: 4, col: 2 });
    }

    #[test]
    fn line_col_counts_chars_not_bytes() {
        let t = "äö=1";
        assert_eq!(line_col(t, 4), LineCol { line: 1, col: 3 });
        // offset inside a multi-byte char snaps back
        assert_eq!(line_col(t, 1), LineCol { line: 1, col: 1 });
    }

    #[test]
    fn format_error_display_has_position() {
        let src = SourceText::new("x.toml", "a = 1\nb = ?\n");
        let e = FormatError::at_span(&src, Some(10..11), "expected a value");
        assert_eq!(e.to_string(), "x.toml:2:5: expected a value");
    }
}
