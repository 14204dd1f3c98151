//! The rule set file format (TOML, `format = "rulesim-rules"`, `version = 1`).
//!
//! ```toml
//! format = "rulesim-rules"
//! version = 1
//! name = "merge"
//!
//! [labels]                      # label parameters for every rule (all optional), e.g.
//! sd_reaction_time_s = 1.0      # sd_front: reaction time δ (s, >= 0)
//!
//! [[rules]]
//! name = "zipper"               # unique, [a-z0-9_-]+
//! formula = "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)"
//! weight = -1.0                 # penalty per violation (finite, <= 0); default -1
//! priority = 1                  # optional: the rule's rank for planners (1 = most important)
//! labels = { sd_reaction_time_s = 0.5 }   # optional per-rule overrides of [labels]
//! keep_exited_agents = false    # optional: keep the instances of agents that left through an
//!                               # exit, reading them as beyond it (see rulesim-world's labels)
//! ```
//!
//! The formula syntax is Spot's (see `rulesim-rules`); which labels exist, what they mean and
//! which parameters they take (names, defaults, ranges) is defined by `rulesim-world`'s
//! `labels` module, one definition per label (`rulesim rules check` applies them). This module
//! checks the file's shape and value ranges and keeps spans, so that later errors (a bad formula, an unknown label) can name the
//! file position of the offending rule.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_spanned::Spanned;

use crate::source::{FormatError, SourceText, check_header};

/// The format tag every rule set file carries.
pub const RULESET_FORMAT: &str = "rulesim-rules";
/// The rule set format version this build reads.
pub const RULESET_VERSION: u32 = 1;

/// Label parameter overrides as written in a file (`[labels]` or a rule's `labels = {...}`):
/// parameter name to value, each with its span. Which names exist, their defaults and ranges
/// are the labels' (`rulesim-world`'s `labels` module, each label's definition); this format
/// only keeps the numbers and where they were written, so that the rule book can check them
/// against the label table and name the file position of a bad one.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(transparent)]
pub struct LabelOverrides(pub BTreeMap<String, Spanned<f64>>);

impl LabelOverrides {
    /// The overrides in name order: name, value and the value's byte span in the file.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64, std::ops::Range<usize>)> + '_ {
        self.0
            .iter()
            .map(|(k, v)| (k.as_str(), *v.get_ref(), v.span()))
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRuleSet {
    format: Spanned<String>,
    version: Spanned<u32>,
    name: String,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    labels: LabelOverrides,
    #[serde(default)]
    rules: Vec<Spanned<RawRule>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRule {
    name: Spanned<String>,
    formula: Spanned<String>,
    #[serde(default)]
    weight: Option<Spanned<f64>>,
    #[serde(default)]
    priority: Option<Spanned<u32>>,
    #[serde(default)]
    labels: LabelOverrides,
    #[serde(default)]
    keep_exited_agents: bool,
}

/// One rule as written in a rule set file, with its resolved label parameters.
#[derive(Debug, Clone)]
pub struct RuleSpec {
    /// Unique name.
    pub name: String,
    /// The LTLf formula text (Spot syntax).
    pub formula: String,
    /// Byte offset in the file of the formula's first character, when the TOML string holds
    /// the formula verbatim (no escapes), so that a formula column maps to a file position.
    pub formula_offset: Option<usize>,
    /// Span of the whole `[[rules]]` entry.
    pub span: std::ops::Range<usize>,
    /// Penalty per violation (finite, <= 0).
    pub weight: f64,
    /// Rank for planners, 1 = most important.
    pub priority: Option<u32>,
    /// This rule's label parameter overrides (applied over the set's).
    pub labels: LabelOverrides,
    /// Keep the instances of agents that left through an exit (they read as beyond it)
    /// instead of dropping them (the reference's behaviour, the default).
    pub keep_exited_agents: bool,
}

/// A parsed rule set file.
#[derive(Debug, Clone)]
pub struct RuleSetFile {
    /// Rule set name.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// The set-wide label parameter overrides.
    pub labels: LabelOverrides,
    /// The rules, in file order.
    pub rules: Vec<RuleSpec>,
}

fn valid_name(n: &str) -> bool {
    !n.is_empty()
        && n.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-')
}

impl RuleSetFile {
    /// Parses and checks a rule set file.
    pub fn parse(src: &SourceText) -> Result<RuleSetFile, FormatError> {
        let raw: RawRuleSet =
            toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
        check_header(
            src,
            &raw.format,
            &raw.version,
            RULESET_FORMAT,
            RULESET_VERSION,
        )?;
        let mut rules: Vec<RuleSpec> = Vec::with_capacity(raw.rules.len());
        for r in &raw.rules {
            let span = r.span();
            let r = r.get_ref();
            let name = r.name.get_ref().clone();
            if !valid_name(&name) {
                return Err(FormatError::at_span(
                    src,
                    Some(r.name.span()),
                    format!("rule name '{name}' must be non-empty, of a-z, 0-9, '_' and '-'"),
                ));
            }
            if rules.iter().any(|o| o.name == name) {
                return Err(FormatError::at_span(
                    src,
                    Some(r.name.span()),
                    format!("a rule named '{name}' is already defined in this set"),
                ));
            }
            let weight = match &r.weight {
                Some(w) => {
                    let x = *w.get_ref();
                    if !x.is_finite() || x > 0.0 {
                        return Err(FormatError::at_span(
                            src,
                            Some(w.span()),
                            format!("weight must be a finite penalty <= 0, found {x}"),
                        ));
                    }
                    x
                }
                None => -1.0,
            };
            let priority = match &r.priority {
                Some(p) if *p.get_ref() == 0 => {
                    return Err(FormatError::at_span(
                        src,
                        Some(p.span()),
                        "priority counts from 1 (the most important rule)",
                    ));
                }
                Some(p) => Some(*p.get_ref()),
                None => None,
            };
            let formula = r.formula.get_ref().clone();
            let fspan = r.formula.span();
            // the literal is verbatim when the text between its quotes equals the value
            let formula_offset = src
                .text
                .get(fspan.start + 1..fspan.end.saturating_sub(1))
                .filter(|inner| *inner == formula)
                .map(|_| fspan.start + 1);
            rules.push(RuleSpec {
                name,
                formula,
                formula_offset,
                span,
                weight,
                priority,
                labels: r.labels.clone(),
                keep_exited_agents: r.keep_exited_agents,
            });
        }
        if rules.is_empty() {
            return Err(FormatError::at_span(
                src,
                None,
                "a rule set needs at least one [[rules]] entry",
            ));
        }
        Ok(RuleSetFile {
            name: raw.name,
            description: raw.description,
            labels: raw.labels,
            rules,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"format = "rulesim-rules"
version = 1
name = "t"
[labels]
sd_reaction_time_s = 0.5
[[rules]]
name = "sd"
formula = "G sd_front"
[[rules]]
name = "col"
formula = "G !collide"
weight = -2.0
priority = 1
labels = { sd_reaction_time_s = 2.0 }
"#;

    fn parse(t: &str) -> Result<RuleSetFile, FormatError> {
        RuleSetFile::parse(&SourceText::new("r.toml", t))
    }

    #[test]
    fn parses_defaults_overrides_and_offsets() {
        let r = parse(OK).unwrap();
        assert_eq!(r.rules.len(), 2);
        let set: Vec<_> = r.labels.iter().collect();
        let at = OK.find("0.5").unwrap();
        assert_eq!(set, [("sd_reaction_time_s", 0.5, at..at + 3)]);
        assert_eq!(r.rules[0].weight, -1.0);
        assert_eq!(r.rules[0].labels.iter().count(), 0);
        let rule: Vec<_> = r.rules[1].labels.iter().map(|(n, v, _)| (n, v)).collect();
        assert_eq!(rule, [("sd_reaction_time_s", 2.0)]);
        assert_eq!(r.rules[1].priority, Some(1));
        let off = r.rules[0].formula_offset.unwrap();
        assert_eq!(&OK[off..off + 10], "G sd_front");
    }

    #[test]
    fn errors_name_the_position() {
        let e = parse(&OK.replace("weight = -2.0", "weight = 2.0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.toml:12:10: weight must be a finite penalty <= 0, found 2"
        );
        let e = parse(&OK.replace("name = \"col\"", "name = \"sd\"")).unwrap_err();
        assert!(
            e.to_string().starts_with("r.toml:10:8: a rule named 'sd'"),
            "{e}"
        );
        // the parameters' names and ranges are the labels' (rulesim-world); the shape is ours
        let e = parse(&OK.replace("sd_reaction_time_s = 0.5", "sd_reaction_time_s = \"x\""))
            .unwrap_err();
        assert!(e.to_string().starts_with("r.toml:5:22: "), "{e}");
        let e = parse(&OK.replace("priority = 1", "priority = 0")).unwrap_err();
        assert!(e.to_string().contains("priority counts from 1"), "{e}");
        let e = parse(&OK.replace("formula = \"G !collide\"", "formla = \"x\"")).unwrap_err();
        assert!(e.to_string().contains("unknown field `formla`"), "{e}");
        let e = parse(&OK.replace("name = \"sd\"", "name = \"Safe Distance\"")).unwrap_err();
        assert!(e.to_string().contains("must be non-empty, of a-z"), "{e}");
    }

    #[test]
    fn escaped_formula_has_no_offset() {
        let t = OK.replace("\"G sd_front\"", "\"G \\u0073d_front\"");
        let r = parse(&t).unwrap();
        assert_eq!(r.rules[0].formula, "G sd_front");
        assert_eq!(r.rules[0].formula_offset, None);
    }

    #[test]
    fn empty_set_is_refused() {
        let t = "format = \"rulesim-rules\"\nversion = 1\nname = \"e\"\n";
        assert!(parse(t).unwrap_err().to_string().contains("at least one"));
    }
}
