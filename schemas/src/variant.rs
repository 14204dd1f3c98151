//! MCTS planner variants as data: the variants file format (TOML, `format =
//! "rulesim-variants"`, `version = 1`) and [`VariantSet`], the one registry of variants that
//! the command line, the batch grid, the result rows and the report share. The paper's six are
//! the bundled file `scenarios/mcts/variants.toml` ([`VariantSet::bundled`]); `--variants FILE`
//! and a grid's `variants_file` add variants to them ([`VariantSet::load`]). The planner crate
//! (`rulesim-mcts`) turns each [`Element`] into its reward computation; here are names,
//! labels, order and parsing only.
//!
//! ```toml
//! format = "rulesim-variants"
//! version = 1
//!
//! [[variants]]
//! name = "sa-lex-keep"                          # what --variant, grids and the env name
//! label = "SA-Lex (Keep)"                       # what reports print
//! elements = ["collision", "keep_lane", "base"] # reward vector, priority order
//! thresholds = { keep_lane = -0.3 }             # optional, per element (see below)
//!
//! [[variants]]
//! name = "sa-keep"
//! label = "SA (Keep)"
//! elements = ["collision+base"]                 # SA's scalar form: one element r_col + r_base
//! ```
//!
//! - `name`: ASCII letters, digits, `-`, `_` and `.`, not `idm`, `constant`, `mobil` or `mcts`
//!   (a grid names those planners in the same list); unique over the bundled variants and every
//!   added file.
//! - `label`: non-empty; the report's column and row text.
//! - `elements`: 1 to [`MAX_ELEMENTS`] reward elements in priority order, each at most once:
//!   `"collision"` (r_col: −1 when the ego collides or leaves the road), `"base"` (r_base, the
//!   comfort reward with potential shaping), `"collision+base"` (SA's one scalar element,
//!   `sa_collision_weight · r_col + r_base`; not together with `"collision"` or `"base"`), or
//!   the name of a rule of the episode's rule set (its penalties: the rule's weight per
//!   violation). `"collision"` always means r_col, even when the rule set has a rule of that
//!   name. The planner's product state monitors exactly the rules the elements name. Whether a
//!   rule exists is checked against the rule set before any planner starts
//!   ([`VariantDef::check_rules`]).
//! - `thresholds`: optional, a table from element to the TLO threshold on its raw return.
//!   Without one an element takes the MCTS config's: `collision_threshold` (default −0.19) for
//!   `"collision"`, `rule_threshold` (default −0.3) for a rule, +∞ for `"base"`. The last
//!   element is maximised without a threshold, so it may not have one.
//! - `agents`: optional, 0 to [`MAX_PLANNING_AGENTS`] (default 0): how many of the other agents
//!   nearest the ego plan in the tree too (multi-agent search, `rulesim-mcts`' `joint`); 0 is
//!   the single-agent search, bit for bit.
//! - `cooperation`: optional, in [0, 1] (default 0): each planning agent's reward is its own
//!   plus this share of every other planning agent's (the reference's cooperation factor).
//! - `others`: optional, the other planning agents' reward elements, as `elements` and of the
//!   same length (the cooperation mixes them element by element); default: the ego's. Their
//!   thresholds are the MCTS config's.
//!
//! Every refusal names the file, line and column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::Deserialize;
use serde_spanned::Spanned;

use crate::source::{FormatError, LineCol, SourceText, check_header};

/// The variants file's format tag.
pub const VARIANTS_FORMAT: &str = "rulesim-variants";
/// The variants format version this build reads.
pub const VARIANTS_VERSION: u32 = 1;
/// The most reward elements a variant may have (the search's reward vector length).
pub const MAX_ELEMENTS: usize = 6;
/// The most other agents that plan in a multi-agent variant's tree (`agents`).
pub const MAX_PLANNING_AGENTS: u32 = 3;
/// The name the bundled file's positions are given under.
pub const BUNDLED_NAME: &str = "scenarios/mcts/variants.toml";
/// Names a grid gives other planners.
const RESERVED: [&str; 4] = ["idm", "constant", "mobil", "mcts"];

const BUNDLED_TEXT: &str = include_str!("../../scenarios/mcts/variants.toml");

/// One reward element of a variant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Element {
    /// `"collision+base"`: r_col and r_base in one (SA).
    CollisionAndBase,
    /// `"collision"`: r_col.
    Collision,
    /// A rule of the rule set, by name: its penalties.
    Rule(String),
    /// `"base"`: r_base.
    Base,
}

impl Element {
    /// The element as a variants file writes it.
    pub fn name(&self) -> &str {
        match self {
            Element::CollisionAndBase => "collision+base",
            Element::Collision => "collision",
            Element::Rule(r) => r,
            Element::Base => "base",
        }
    }

    fn of(name: &str) -> Element {
        match name {
            "collision+base" => Element::CollisionAndBase,
            "collision" => Element::Collision,
            "base" => Element::Base,
            r => Element::Rule(r.to_string()),
        }
    }
}

/// One variant: its name, label and reward vector.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantDef {
    /// What `--variant`, grids and result rows name it.
    pub name: String,
    /// What reports print.
    pub label: String,
    /// The reward elements, in priority order.
    pub elements: Vec<Element>,
    /// Per element, its TLO threshold if the file gives one (`None`: the MCTS config's).
    pub thresholds: Vec<Option<f64>>,
    /// The file it was defined in (for messages).
    pub file: String,
    /// Per element, where the file writes it.
    pub element_at: Vec<Option<LineCol>>,
    /// Where the file writes the name.
    pub name_at: Option<LineCol>,
    /// The other agents nearest the ego that plan in the tree too (0: single-agent search).
    pub agents: u32,
    /// The share of the other planning agents' rewards in each planning agent's reward.
    pub cooperation: f64,
    /// The other planning agents' reward elements (`None`: the ego's).
    pub others: Option<Vec<Element>>,
    /// Per element of `others`, where the file writes it.
    pub others_at: Vec<Option<LineCol>>,
}

impl VariantDef {
    /// The other planning agents' reward elements: `others`, else the ego's.
    pub fn others_elements(&self) -> &[Element] {
        self.others.as_deref().unwrap_or(&self.elements)
    }

    /// The rule names the elements name, with their element index, in element order.
    pub fn rules(&self) -> impl Iterator<Item = (usize, &str)> + '_ {
        self.elements
            .iter()
            .enumerate()
            .filter_map(|(i, e)| match e {
                Element::Rule(r) => Some((i, r.as_str())),
                _ => None,
            })
    }

    /// "file:line:col" of element `i` (the file alone without a position).
    pub fn locate(&self, i: usize) -> String {
        match self.element_at.get(i).copied().flatten() {
            Some(at) => format!("{}:{at}", self.file),
            None => self.file.clone(),
        }
    }

    /// Checks that every rule element names a rule of the rule set `set` (its rule names
    /// `rules`): the error is at the first element that does not.
    pub fn check_rules(&self, set: &str, rules: &[&str]) -> Result<(), FormatError> {
        if let Some(others) = &self.others {
            for (i, e) in others.iter().enumerate() {
                if let Element::Rule(r) = e
                    && !rules.contains(&r.as_str())
                {
                    return Err(FormatError {
                        file: self.file.clone(),
                        at: self.others_at.get(i).copied().flatten(),
                        message: format!(
                            "variant '{}': others' element '{r}' is neither \"collision\", \"base\" nor a rule of rule set '{set}' (rules: {})",
                            self.name,
                            rules.join(", ")
                        ),
                    });
                }
            }
        }
        for (i, r) in self.rules() {
            if !rules.contains(&r) {
                return Err(FormatError {
                    file: self.file.clone(),
                    at: self.element_at.get(i).copied().flatten(),
                    message: format!(
                        "variant '{}': element '{r}' is neither \"collision\", \"base\" nor a rule of rule set '{set}' (rules: {})",
                        self.name,
                        rules.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }
}

/// A name that is not a variant's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown variant '{name}', expected one of {known}")]
pub struct UnknownVariant {
    /// The name asked for.
    pub name: String,
    /// The names there are, comma-separated.
    pub known: String,
}

/// Why the variants could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadVariantsError {
    /// A file cannot be read.
    #[error("cannot read variants file {path}: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A file is not a variants file, or clashes with the variants before it.
    #[error(transparent)]
    Format(#[from] FormatError),
}

/// The variants there are: the bundled six, then those of the added files, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantSet {
    variants: Vec<VariantDef>,
    /// The added files, as given.
    added: Vec<PathBuf>,
    /// How many of `variants` are bundled.
    bundled: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    format: Spanned<String>,
    version: Spanned<u32>,
    #[serde(default)]
    variants: Vec<RawVariant>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVariant {
    name: Spanned<String>,
    label: Spanned<String>,
    elements: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    thresholds: BTreeMap<Spanned<String>, Spanned<f64>>,
    #[serde(default)]
    agents: Option<Spanned<u32>>,
    #[serde(default)]
    cooperation: Option<Spanned<f64>>,
    #[serde(default)]
    others: Option<Spanned<Vec<Spanned<String>>>>,
}

/// Checks a variant name's form (not whether it exists).
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("a variant name may not be empty".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
    {
        return Err(format!(
            "variant name '{name}': '{c}' is not allowed (ASCII letters, digits, '-', '_', '.')"
        ));
    }
    if RESERVED.contains(&name) {
        return Err(format!(
            "variant name '{name}' is a planner's (idm, constant, mobil, mcts)"
        ));
    }
    Ok(())
}

/// The reward elements of a list (`elements` or `others`), checked: not empty, each once,
/// `"collision+base"` not with `"collision"` or `"base"`.
fn parse_elements(
    name: &str,
    list: &[Spanned<String>],
    at: &dyn Fn(std::ops::Range<usize>, String) -> FormatError,
) -> Result<Vec<Element>, FormatError> {
    let mut elements = Vec::new();
    for e in list {
        let text = e.get_ref();
        if text.trim().is_empty() {
            return Err(at(
                e.span(),
                format!("variant '{name}': an element may not be empty"),
            ));
        }
        let el = Element::of(text);
        if elements.contains(&el) {
            return Err(at(
                e.span(),
                format!("variant '{name}': element '{text}' is listed twice"),
            ));
        }
        let scalar_mix = match el {
            Element::CollisionAndBase => elements
                .iter()
                .any(|x| matches!(x, Element::Collision | Element::Base)),
            Element::Collision | Element::Base => elements.contains(&Element::CollisionAndBase),
            Element::Rule(_) => false,
        };
        if scalar_mix {
            return Err(at(
                e.span(),
                format!(
                    "variant '{name}': \"collision+base\" already holds r_col and r_base; it cannot be listed with \"collision\" or \"base\""
                ),
            ));
        }
        elements.push(el);
    }
    Ok(elements)
}

/// Parses one variants file.
pub fn parse_file(src: &SourceText) -> Result<Vec<VariantDef>, FormatError> {
    let raw: RawFile = toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
    check_header(
        src,
        &raw.format,
        &raw.version,
        VARIANTS_FORMAT,
        VARIANTS_VERSION,
    )?;
    if raw.variants.is_empty() {
        return Err(FormatError::at_span(
            src,
            Some(raw.format.span()),
            "a variants file defines at least one variant ([[variants]] with name, label, elements)",
        ));
    }
    let at = |span: std::ops::Range<usize>, m: String| FormatError::at_span(src, Some(span), m);
    let mut out: Vec<VariantDef> = Vec::new();
    for v in raw.variants {
        let name = v.name.get_ref();
        check_name(name).map_err(|m| at(v.name.span(), m))?;
        if out.iter().any(|d| &d.name == name) {
            return Err(at(
                v.name.span(),
                format!("variant '{name}' is defined twice in this file"),
            ));
        }
        if v.label.get_ref().trim().is_empty() {
            return Err(at(
                v.label.span(),
                format!("variant '{name}': the label may not be empty"),
            ));
        }
        let list = v.elements.get_ref();
        if list.is_empty() {
            return Err(at(
                v.elements.span(),
                format!(
                    "variant '{name}': elements must list at least one reward element (\"collision\", a rule's name, \"base\", or \"collision+base\")"
                ),
            ));
        }
        if list.len() > MAX_ELEMENTS {
            return Err(at(
                v.elements.span(),
                format!(
                    "variant '{name}': {} elements, at most {MAX_ELEMENTS}",
                    list.len()
                ),
            ));
        }
        let elements = parse_elements(name, list, &at)?;
        let mut thresholds = vec![None; elements.len()];
        for (k, t) in &v.thresholds {
            let Some(i) = list.iter().position(|e| e.get_ref() == k.get_ref()) else {
                return Err(at(
                    k.span(),
                    format!(
                        "variant '{name}': threshold for '{}', which is not one of its elements",
                        k.get_ref()
                    ),
                ));
            };
            if i + 1 == list.len() {
                return Err(at(
                    k.span(),
                    format!(
                        "variant '{name}': '{}' is the last element, which is maximised without a threshold",
                        k.get_ref()
                    ),
                ));
            }
            if t.get_ref().is_nan() {
                return Err(at(
                    t.span(),
                    format!("variant '{name}': a threshold must be a number, found NaN"),
                ));
            }
            thresholds[i] = Some(*t.get_ref());
        }
        let agents = match &v.agents {
            None => 0,
            Some(a) if *a.get_ref() > MAX_PLANNING_AGENTS => {
                return Err(at(
                    a.span(),
                    format!(
                        "variant '{name}': agents = {}: at most {MAX_PLANNING_AGENTS} other agents plan in the tree",
                        a.get_ref()
                    ),
                ));
            }
            Some(a) => *a.get_ref(),
        };
        let cooperation = match &v.cooperation {
            None => 0.0,
            Some(c) if !(0.0..=1.0).contains(c.get_ref()) => {
                return Err(at(
                    c.span(),
                    format!(
                        "variant '{name}': cooperation must be in [0, 1], found {}",
                        c.get_ref()
                    ),
                ));
            }
            Some(c) => *c.get_ref(),
        };
        let (others, others_at) = match &v.others {
            None => (None, Vec::new()),
            Some(o) => {
                let olist = o.get_ref();
                if olist.len() != elements.len() {
                    return Err(at(
                        o.span(),
                        format!(
                            "variant '{name}': others lists {} elements, elements {}: they must be as many (the cooperation mixes them element by element)",
                            olist.len(),
                            elements.len()
                        ),
                    ));
                }
                (
                    Some(parse_elements(name, olist, &at)?),
                    olist
                        .iter()
                        .map(|e| Some(src.line_col(e.span().start)))
                        .collect(),
                )
            }
        };
        if agents == 0 {
            let stray = [
                v.cooperation.as_ref().map(|c| ("cooperation", c.span())),
                v.others.as_ref().map(|o| ("others", o.span())),
            ];
            if let Some((key, span)) = stray.into_iter().flatten().next() {
                return Err(at(
                    span,
                    format!(
                        "variant '{name}': {key} is for multi-agent variants; set agents = 1 to {MAX_PLANNING_AGENTS}"
                    ),
                ));
            }
        }
        out.push(VariantDef {
            agents,
            cooperation,
            others,
            others_at,
            name: name.clone(),
            label: v.label.get_ref().clone(),
            elements,
            thresholds,
            file: src.name.clone(),
            element_at: list
                .iter()
                .map(|e| Some(src.line_col(e.span().start)))
                .collect(),
            name_at: Some(src.line_col(v.name.span().start)),
        });
    }
    Ok(out)
}

impl VariantSet {
    /// The paper's six, from the bundled `scenarios/mcts/variants.toml`.
    pub fn bundled() -> &'static VariantSet {
        static SET: OnceLock<VariantSet> = OnceLock::new();
        SET.get_or_init(|| {
            let variants = parse_file(&SourceText::new(BUNDLED_NAME, BUNDLED_TEXT))
                .expect("the bundled variants file parses (a unit test checks it)");
            VariantSet {
                bundled: variants.len(),
                variants,
                added: Vec::new(),
            }
        })
    }

    /// The bundled variants and those of `files`, read in order.
    pub fn load(files: &[PathBuf]) -> Result<VariantSet, LoadVariantsError> {
        let mut set = VariantSet::bundled().clone();
        for f in files {
            let text =
                crate::input::read_text(f, crate::input::MAX_TEXT_BYTES).map_err(|cause| {
                    LoadVariantsError::Read {
                        path: f.display().to_string(),
                        cause,
                    }
                })?;
            set.add(&SourceText::new(f.display().to_string(), text), f)?;
        }
        Ok(set)
    }

    /// Adds the variants of one file (its text `src`, read from `path`): a name that is
    /// already a variant's is refused where the file defines it.
    pub fn add(&mut self, src: &SourceText, path: &Path) -> Result<(), FormatError> {
        let new = parse_file(src)?;
        for v in &new {
            if let Some(old) = self.variants.iter().find(|o| o.name == v.name) {
                return Err(FormatError {
                    file: src.name.clone(),
                    at: v.name_at,
                    message: format!(
                        "variant '{}' is already defined in {} (variant names must be unique)",
                        v.name, old.file
                    ),
                });
            }
        }
        self.variants.extend(new);
        self.added.push(path.to_path_buf());
        Ok(())
    }

    /// Every variant, the bundled ones first.
    pub fn variants(&self) -> &[VariantDef] {
        &self.variants
    }

    /// The variants of the added files.
    pub fn added_variants(&self) -> &[VariantDef] {
        &self.variants[self.bundled..]
    }

    /// The added files, as given to [`VariantSet::load`].
    pub fn added_files(&self) -> &[PathBuf] {
        &self.added
    }

    /// The variant of a name.
    pub fn get(&self, name: &str) -> Result<&VariantDef, UnknownVariant> {
        self.variants
            .iter()
            .find(|v| v.name == name)
            .ok_or_else(|| UnknownVariant {
                name: name.to_string(),
                known: self
                    .variants
                    .iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The label of a result-row name (`variant` column): a variant's label, else the name.
    pub fn label(&self, name: &str) -> String {
        self.get(name)
            .map_or_else(|_| name.to_string(), |v| v.label.clone())
    }

    /// The sort key of a result-row name: the variants in their order (the bundled ones in
    /// the paper's), then other planners by name.
    pub fn rank(&self, name: &str) -> (usize, String) {
        match self.variants.iter().position(|v| v.name == name) {
            Some(i) => (i, String::new()),
            None => (self.variants.len(), name.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<VariantDef>, String> {
        parse_file(&SourceText::new("v.toml", text)).map_err(|e| e.to_string())
    }

    const HEAD: &str = "format = \"rulesim-variants\"\nversion = 1\n";

    fn one(body: &str) -> String {
        format!("{HEAD}[[variants]]\n{body}")
    }

    #[test]
    fn the_bundled_six_are_the_papers() {
        let b = VariantSet::bundled();
        let names: Vec<&str> = b.variants().iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "sa",
                "sa-lex",
                "sa-lex-zip",
                "sa-lex-sd",
                "sa-lex-zip-sd",
                "sa-lex-sd-zip"
            ]
        );
        let labels: Vec<&str> = b.variants().iter().map(|v| v.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "SA",
                "SA-Lex",
                "SA-Lex (Zip)",
                "SA-Lex (SD)",
                "SA-Lex (Zip > SD)",
                "SA-Lex (SD > Zip)"
            ]
        );
        use Element::*;
        let rule = |r: &str| Rule(r.into());
        assert_eq!(b.get("sa").unwrap().elements, [CollisionAndBase]);
        assert_eq!(b.get("sa-lex").unwrap().elements, [Collision, Base]);
        assert_eq!(
            b.get("sa-lex-sd-zip").unwrap().elements,
            [Collision, rule("safe_distance"), rule("zipper"), Base]
        );
        assert_eq!(
            b.get("sa-lex-zip-sd").unwrap().elements,
            [Collision, rule("zipper"), rule("safe_distance"), Base]
        );
        for v in b.variants() {
            assert!(v.thresholds.iter().all(Option::is_none), "{}", v.name);
        }
        assert!(b.added_variants().is_empty());
        assert_eq!(b.label("sa-lex-zip-sd"), "SA-Lex (Zip > SD)");
        assert_eq!(b.label("idm"), "idm");
        assert_eq!(b.rank("sa-lex-sd-zip"), (5, String::new()));
        let mut v = vec!["zz", "sa-lex-sd-zip", "aa", "sa", "sa-lex-zip"];
        v.sort_by_key(|v| b.rank(v));
        assert_eq!(v, vec!["sa", "sa-lex-zip", "sa-lex-sd-zip", "aa", "zz"]);
        let e = b.get("sa-lexx").unwrap_err().to_string();
        assert_eq!(
            e,
            "unknown variant 'sa-lexx', expected one of sa, sa-lex, sa-lex-zip, sa-lex-sd, sa-lex-zip-sd, sa-lex-sd-zip"
        );
        assert_eq!(
            b.get("sa").unwrap().locate(0),
            format!("{BUNDLED_NAME}:15:13")
        );
    }

    #[test]
    fn a_variant_with_thresholds() {
        let v = parse(&one(
            "name = \"k\"\nlabel = \"K\"\nelements = [\"collision\", \"keep_lane\", \"base\"]\nthresholds = { keep_lane = -0.5, collision = -0.1 }\n",
        ))
        .unwrap();
        assert_eq!(v[0].thresholds, [Some(-0.1), Some(-0.5), None]);
        assert_eq!(v[0].rules().collect::<Vec<_>>(), [(1, "keep_lane")]);
        assert_eq!(v[0].locate(1), "v.toml:6:26");
    }

    #[test]
    fn every_refusal_names_its_position() {
        let cases: [(&str, &str); 14] = [
            (
                "name = \"k\"\nlabel = \"K\"\nelements = []\n",
                "v.toml:6:12: variant 'k': elements must list at least one",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"base\"]\ncolour = 1\n",
                "v.toml:7:1: unknown field `colour`",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"collision\", \"collision\"]\n",
                "v.toml:6:26: variant 'k': element 'collision' is listed twice",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"collision+base\", \"base\"]\n",
                "v.toml:6:31: variant 'k': \"collision+base\" already holds",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"\"]\n",
                "v.toml:6:13: variant 'k': an element may not be empty",
            ),
            (
                "name = \"k\"\nlabel = \"\"\nelements = [\"base\"]\n",
                "v.toml:5:9: variant 'k': the label may not be empty",
            ),
            (
                "name = \"idm\"\nlabel = \"K\"\nelements = [\"base\"]\n",
                "v.toml:4:8: variant name 'idm' is a planner's",
            ),
            (
                "name = \"a:b\"\nlabel = \"K\"\nelements = [\"base\"]\n",
                "v.toml:4:8: variant name 'a:b': ':' is not allowed",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"collision\", \"base\"]\nthresholds = { zipper = -0.3 }\n",
                "v.toml:7:16: variant 'k': threshold for 'zipper', which is not one of its elements",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"collision\", \"base\"]\nthresholds = { base = 0.0 }\n",
                "v.toml:7:16: variant 'k': 'base' is the last element",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"collision\", \"base\"]\nthresholds = { collision = nan }\n",
                "v.toml:7:28: variant 'k': a threshold must be a number, found NaN",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"a\", \"b\", \"c\", \"d\", \"e\", \"f\", \"g\"]\n",
                "v.toml:6:12: variant 'k': 7 elements, at most 6",
            ),
            (
                "name = \"k\"\nlabel = \"K\"\nelements = [\"base\"]\n[[variants]]\nname = \"k\"\nlabel = \"K\"\nelements = [\"base\"]\n",
                "v.toml:8:8: variant 'k' is defined twice in this file",
            ),
            (
                "name = \"k\"\nelements = [\"base\"]\n",
                "v.toml:3:1: missing field `label`",
            ),
        ];
        for (body, want) in cases {
            let e = parse(&one(body)).unwrap_err();
            assert!(e.starts_with(want), "{body}\n  gave: {e}\n  want: {want}");
        }
        let e = parse("format = \"rulesim-variant\"\nversion = 1\n").unwrap_err();
        assert!(
            e.starts_with("v.toml:1:10: expected format = \"rulesim-variants\""),
            "{e}"
        );
        let e = parse(HEAD).unwrap_err();
        assert!(
            e.starts_with("v.toml:1:10: a variants file defines at least one"),
            "{e}"
        );
    }

    #[test]
    fn added_files_may_not_clash_and_rules_are_checked() {
        let mut set = VariantSet::bundled().clone();
        let clash = SourceText::new(
            "x.toml",
            one(
                "name = \"k\"\nlabel = \"K\"\nelements = [\"base\"]\n[[variants]]\nname   =  \"sa-lex\"\nlabel = \"L\"\nelements = [\"base\"]\n",
            ),
        );
        let e = set
            .add(&clash, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "x.toml:8:11: variant 'sa-lex' is already defined in {BUNDLED_NAME} (variant names must be unique)"
            )
        );
        assert_eq!(
            set.variants().len(),
            6,
            "nothing of a refused file is added"
        );
        let keep = SourceText::new(
            "keep.toml",
            one(
                "name = \"sa-lex-keep\"\nlabel = \"SA-Lex (Keep)\"\nelements = [\"collision\", \"keep_lane\", \"base\"]\n",
            ),
        );
        set.add(&keep, Path::new("keep.toml")).unwrap();
        assert_eq!(set.added_files(), [PathBuf::from("keep.toml")]);
        assert_eq!(set.added_variants().len(), 1);
        assert_eq!(set.rank("sa-lex-keep").0, 6);
        let v = set.get("sa-lex-keep").unwrap();
        let e = v
            .check_rules("merge", &["zipper", "safe_distance", "collision"])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "keep.toml:6:26: variant 'sa-lex-keep': element 'keep_lane' is neither \"collision\", \"base\" nor a rule of rule set 'merge' (rules: zipper, safe_distance, collision)"
        );
        v.check_rules("keep", &["zipper", "keep_lane"]).unwrap();
        let e = VariantSet::load(&[PathBuf::from("/no/such/variants.toml")])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cannot read variants file /no/such/variants.toml"),
            "{e}"
        );
    }
}
