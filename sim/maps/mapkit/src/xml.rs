//! XML as every importer reads it: a read-only document (no DTD, a node limit), where each
//! element starts, and errors that name the file, line and column.

use crate::ImportError;

/// Where an element starts in the file (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    /// Line.
    pub line: u32,
    /// Column.
    pub col: u32,
}

/// The most elements a map may have (a guard against decompression-bomb-like inputs; the
/// largest INTERACTION map has a few tens of thousands).
pub const MAX_XML_NODES: u32 = 5_000_000;

/// Reads an XML text as a read-only document (no DTD, at most [`MAX_XML_NODES`] nodes); a
/// text that is not well-formed gives where and why.
pub fn read_xml(text: &str) -> Result<roxmltree::Document<'_>, (Pos, String)> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_XML_NODES,
        ..roxmltree::ParsingOptions::default()
    };
    roxmltree::Document::parse_with_options(text, opts).map_err(|e| {
        if matches!(e, roxmltree::Error::UnexpectedEndOfStream) {
            // the parser says where the root started; where the text stops says more
            let line = text.lines().count().max(1);
            let last = text.lines().last().unwrap_or("");
            let (line, col) = if text.ends_with('\n') {
                (line + 1, 1)
            } else {
                (line, last.chars().count() + 1)
            };
            return (
                Pos {
                    line: u32::try_from(line).unwrap_or(u32::MAX),
                    col: u32::try_from(col).unwrap_or(u32::MAX),
                },
                "the text ends before its root element is closed (a truncated file?)".into(),
            );
        }
        let p = e.pos();
        (
            Pos {
                line: p.row,
                col: p.col,
            },
            e.to_string(),
        )
    })
}

/// Where an element starts in its document.
pub fn pos_of(doc: &roxmltree::Document, n: roxmltree::Node) -> Pos {
    let p = doc.text_pos_at(n.range().start);
    Pos {
        line: p.row,
        col: p.col,
    }
}

/// [`read_xml`] with the error naming `file`.
pub fn xml_document<'t>(file: &str, text: &'t str) -> Result<roxmltree::Document<'t>, ImportError> {
    read_xml(text).map_err(|(at, message)| ImportError::Xml {
        file: file.to_string(),
        line: at.line,
        col: at.col,
        message,
    })
}

/// The name of the root element of an XML text, read from its start without parsing the rest
/// (after the declaration, comments, processing instructions and a doctype): how a format
/// sniffs an `.xml` file. `None` when the text has no element start.
pub fn root_element_name(text: &str) -> Option<&str> {
    let mut rest = text.trim_start_matches('\u{feff}');
    loop {
        let at = rest.find('<')?;
        rest = &rest[at + 1..];
        if let Some(r) = rest.strip_prefix("!--") {
            rest = &r[r.find("-->")? + 3..];
        } else if rest.starts_with('?') || rest.starts_with('!') {
            rest = &rest[rest.find('>')? + 1..];
        } else {
            let end = rest
                .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
                .unwrap_or(rest.len());
            return (end > 0).then(|| &rest[..end]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_root_element_is_found_past_declarations_and_comments() {
        let t = "\u{feff}<?xml version='1.0'?>\n<!-- a <comment> -->\n<!DOCTYPE x>\n<commonRoad a=\"1\">";
        assert_eq!(root_element_name(t), Some("commonRoad"));
        assert_eq!(root_element_name("<osm/>"), Some("osm"));
        assert_eq!(root_element_name("<OpenDRIVE>"), Some("OpenDRIVE"));
        assert_eq!(root_element_name("<?xml version='1.0'?>"), None);
        assert_eq!(root_element_name("<!-- unclosed"), None);
        assert_eq!(root_element_name("format = \"rulesim-map\""), None);
    }

    #[test]
    fn a_truncated_text_says_where_it_stops() {
        let (at, m) = read_xml("<a>\n<b x=").unwrap_err();
        assert_eq!((at.line, at.col), (2, 6), "{m}");
        assert!(m.contains("truncated"), "{m}");
        let (at, _) = read_xml("<a>\n  <b></c></a>").unwrap_err();
        assert_eq!(at.line, 2);
    }
}
