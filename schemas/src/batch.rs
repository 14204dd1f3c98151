//! Batch evaluation formats: the grid file (`rulesim batch --grid FILE`) and the result rows
//! (one per episode, written to Parquet and a CSV twin with the columns in field order).
//!
//! ```toml
//! format = "rulesim-grid"
//! version = 1
//! name = "paper"
//! scenario_sets = ["scenarios/merge100"]     # folders of *.toml scenarios (relative to the grid file)
//! variants = ["sa", "sa-lex", "sa-lex-zip", "sa-lex-sd", "sa-lex-zip-sd", "sa-lex-sd-zip"]
//! variants_file = "variants.toml"        # optional: a variants file (relative to the grid file)
//!                                        # whose variants are added to the bundled six
//! iterations = [200, 500, 1000]
//! seeds = [0]
//! limit = 20          # optional: only N scenarios of each set (sorted by file name): the first N,
//! spread = true       # or, with spread, N spread evenly over the set (file i * len / N)
//! rules = "scenarios/rules/merge.toml"   # optional; default the bundled merge rules
//! planner_set = ["monitor=edge"]         # optional: MCTS overrides for every MCTS planner, as
//!                                        # `--set` (applied first; the command line's after)
//! behavior = { cut_in_check = true }     # optional: behaviour defaults for every agent of every
//!                                        # scenario, as a scenario's top-level `behavior`
//! ```

use serde::{Deserialize, Serialize};
use serde_spanned::Spanned;

use crate::source::{FormatError, SourceText, check_header};

/// The grid file's format tag.
pub const GRID_FORMAT: &str = "rulesim-grid";
/// The grid format version this build reads.
pub const GRID_VERSION: u32 = 1;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    format: Spanned<String>,
    version: Spanned<u32>,
    name: String,
    scenario_sets: Spanned<Vec<String>>,
    variants: Spanned<Vec<String>>,
    iterations: Spanned<Vec<u32>>,
    #[serde(default)]
    seeds: Option<Spanned<Vec<u64>>>,
    #[serde(default)]
    limit: Option<Spanned<usize>>,
    #[serde(default)]
    spread: bool,
    #[serde(default)]
    rules: Option<String>,
    #[serde(default)]
    variants_file: Option<String>,
    #[serde(default)]
    planner_set: Vec<Spanned<String>>,
    #[serde(default)]
    behavior: Option<Spanned<crate::scenario::BehaviorSpec>>,
}

/// A parsed grid file (paths as written: relative to the grid file's folder).
#[derive(Debug, Clone, PartialEq)]
pub struct GridFile {
    /// The grid's name.
    pub name: String,
    /// Folders of scenario files.
    pub scenario_sets: Vec<String>,
    /// Planner names: MCTS variant names, `idm` or `constant` (checked against the grid's
    /// variants when its jobs are named).
    pub variants: Vec<String>,
    /// A variants file (`rulesim-variants`, relative to the grid file's folder) whose variants
    /// are added to the bundled ones.
    pub variants_file: Option<String>,
    /// Iteration budgets.
    pub iterations: Vec<u32>,
    /// Episode seeds (default `[0]`).
    pub seeds: Vec<u64>,
    /// Only N scenarios of each set: the first N, or with `spread` N spread evenly over it.
    pub limit: Option<usize>,
    /// With `limit`: take scenario `i * len / N` for `i < N` instead of the first N (a
    /// recording's vehicles become egos in time order, so the first ones see the sparse start
    /// of the traffic).
    pub spread: bool,
    /// A rule set file; `None` = the bundled merge rules.
    pub rules: Option<String>,
    /// MCTS parameter overrides (`key=value`, as `rulesim run --set`) for every MCTS planner
    /// of the grid, in order, before those of the command line. Their form is checked here
    /// (`iterations` and `threads` are the batch's own); their values by the planner crate
    /// when the batch starts.
    pub planner_set: Vec<String>,
    /// Behaviour defaults for every agent of every scenario: the inline TOML table as written
    /// (`{ cut_in_check = true }`), sent with each episode request (as if each scenario said
    /// `behavior = TABLE` at its top level; an agent's own keys still win).
    pub behavior: Option<String>,
}

impl GridFile {
    /// Parses and checks a grid file.
    pub fn parse(src: &SourceText) -> Result<GridFile, FormatError> {
        let raw: RawGrid =
            toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
        check_header(src, &raw.format, &raw.version, GRID_FORMAT, GRID_VERSION)?;
        let nonempty = |n: &str, len: usize, span| {
            if len == 0 {
                Err(FormatError::at_span(
                    src,
                    Some(span),
                    format!("{n} must list at least one entry"),
                ))
            } else {
                Ok(())
            }
        };
        nonempty(
            "scenario_sets",
            raw.scenario_sets.get_ref().len(),
            raw.scenario_sets.span(),
        )?;
        nonempty(
            "variants",
            raw.variants.get_ref().len(),
            raw.variants.span(),
        )?;
        nonempty(
            "iterations",
            raw.iterations.get_ref().len(),
            raw.iterations.span(),
        )?;
        if raw.iterations.get_ref().contains(&0) {
            return Err(FormatError::at_span(
                src,
                Some(raw.iterations.span()),
                "iterations must be at least 1",
            ));
        }
        let seeds = match &raw.seeds {
            Some(s) => {
                nonempty("seeds", s.get_ref().len(), s.span())?;
                s.get_ref().clone()
            }
            None => vec![0],
        };
        if let Some(l) = &raw.limit
            && *l.get_ref() == 0
        {
            return Err(FormatError::at_span(
                src,
                Some(l.span()),
                "limit must be at least 1",
            ));
        }
        for entry in &raw.planner_set {
            let text = entry.get_ref();
            let at = |what: String| {
                FormatError::at_span(
                    src,
                    Some(entry.span()),
                    format!("planner_set '{text}': {what}"),
                )
            };
            let Some((key, _)) = text.split_once('=') else {
                return Err(at("expected KEY=VALUE, e.g. \"monitor=edge\"".into()));
            };
            match key.trim() {
                "" => return Err(at("the key before '=' is empty".into())),
                "iterations" => {
                    return Err(at("the budgets are the grid's `iterations`".into()));
                }
                "threads" => return Err(at("the thread count is `--threads`".into())),
                _ => {}
            }
        }
        let behavior = match &raw.behavior {
            None => None,
            Some(b) => {
                let text = src.text.get(b.span()).unwrap_or_default().trim();
                if !(text.starts_with('{') && text.ends_with('}')) || text.contains('\n') {
                    return Err(FormatError::at_span(
                        src,
                        Some(b.span()),
                        "behavior: expected an inline table on one line, e.g. behavior = { cut_in_check = true }",
                    ));
                }
                if let Some(m) = crate::scenario::check_behavior("", b.get_ref()) {
                    return Err(FormatError::at_span(src, Some(b.span()), m));
                }
                Some(text.to_string())
            }
        };
        Ok(GridFile {
            behavior,
            name: raw.name,
            scenario_sets: raw.scenario_sets.into_inner(),
            variants: raw.variants.into_inner(),
            iterations: raw.iterations.into_inner(),
            seeds,
            limit: raw.limit.map(Spanned::into_inner),
            spread: raw.spread,
            rules: raw.rules,
            variants_file: raw.variants_file,
            planner_set: raw
                .planner_set
                .into_iter()
                .map(Spanned::into_inner)
                .collect(),
        })
    }
}

/// One episode of a batch: every metric, flat (one CSV/Parquet column per field, in this
/// order). Failed episodes (a scenario that does not load, a planner that crashed) are rows
/// with `status = "failed"` and the reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchRow {
    /// Unique job key: `set/scenario-file-stem/variant/iterations/seed`; finished keys are
    /// skipped when a batch resumes.
    pub key: String,
    /// The scenario set (its folder as written in the grid).
    pub scenario_set: String,
    /// The scenario file's stem.
    pub scenario: String,
    /// The ego's agent id.
    pub ego: u32,
    /// The MCTS variant name.
    pub variant: String,
    /// Iterations per planning step.
    pub iterations: u32,
    /// Episode seed.
    pub seed: u64,
    /// `ok` or `failed`.
    pub status: String,
    /// `goal`, `collision`, `off_road`, `timeout`, `aborted` (empty when failed).
    pub outcome: String,
    /// Why it was aborted or failed (empty otherwise).
    pub reason: String,
    /// The ego collided.
    pub collided: bool,
    /// The ego reached its goal within the time limit.
    pub reached_goal: bool,
    /// World steps.
    pub steps: u64,
    /// Simulated seconds.
    pub sim_time_s: f64,
    /// Zipper rule violations (0 when the rule set has none).
    pub violations_zipper: u32,
    /// Safe-distance rule violations.
    pub violations_safe_distance: u32,
    /// Collision rule violations.
    pub violations_collision: u32,
    /// Every rule's count as JSON (`{"rule": n, ...}`).
    pub violations_json: String,
    /// Mean planning time per step (ms).
    pub planning_ms_mean: f64,
    /// Longest planning step (ms).
    pub planning_ms_max: f64,
    /// Search iterations per second.
    pub iterations_per_s: f64,
    /// Final state digest (16 hex digits).
    pub final_digest: String,
    /// The recording's path (empty without one).
    pub recording: String,
    /// The rule set's name.
    pub rule_set: String,
    /// rulesim's version.
    pub tool_version: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_parses_with_defaults_and_positions() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [200, 500]\n";
        let g = GridFile::parse(&SourceText::new("g.toml", t)).unwrap();
        assert_eq!(g.seeds, vec![0]);
        assert_eq!(g.iterations, vec![200, 500]);
        let bad = t.replace("[200, 500]", "[0]");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert_eq!(e.to_string(), "g.toml:6:14: iterations must be at least 1");
        let bad = t.replace("variants = [\"sa\"]", "variants = []");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(
            e.to_string().contains("variants must list at least one"),
            "{e}"
        );
        let bad = t.replace("name", "nme");
        assert!(GridFile::parse(&SourceText::new("g.toml", bad)).is_err());
    }

    #[test]
    fn planner_overrides_are_checked_for_form_with_positions() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [5]\n";
        assert!(
            GridFile::parse(&SourceText::new("g.toml", t))
                .unwrap()
                .planner_set
                .is_empty()
        );
        let ok = format!("{t}planner_set = [\"monitor=edge\", \"horizon = 3\"]\n");
        let g = GridFile::parse(&SourceText::new("g.toml", ok)).unwrap();
        assert_eq!(g.planner_set, ["monitor=edge", "horizon = 3"]);
        for (entry, says) in [
            (
                "monitor",
                "g.toml:7:29: planner_set 'monitor': expected KEY=VALUE",
            ),
            (
                "=edge",
                "g.toml:7:29: planner_set '=edge': the key before '=' is empty",
            ),
            (
                "iterations=9",
                "g.toml:7:29: planner_set 'iterations=9': the budgets are the grid's",
            ),
            (
                "threads=2",
                "g.toml:7:29: planner_set 'threads=2': the thread count is `--threads`",
            ),
        ] {
            let bad = format!("{t}planner_set = [\"horizon=2\", \"{entry}\"]\n");
            let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
            assert!(e.to_string().starts_with(says), "{entry}: {e}");
        }
    }

    #[test]
    fn behaviour_defaults_are_kept_as_written_and_checked() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [5]\n";
        assert_eq!(
            GridFile::parse(&SourceText::new("g.toml", t))
                .unwrap()
                .behavior,
            None
        );
        let ok = format!("{t}behavior = {{ cut_in_check = true, v0 = 9.5 }}\n");
        let g = GridFile::parse(&SourceText::new("g.toml", ok)).unwrap();
        assert_eq!(
            g.behavior.as_deref(),
            Some("{ cut_in_check = true, v0 = 9.5 }")
        );
        let bad = format!("{t}behavior = {{ cut_in_chek = true }}\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(e.to_string().starts_with("g.toml:7:"), "{e}");
        assert!(e.to_string().contains("unknown field `cut_in_chek`"), "{e}");
        // the values are checked here too, not once per episode
        let bad = format!("{t}behavior = {{ b_safe = -1.0 }}\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("g.toml:7:12: behavior.b_safe: expected"),
            "{e}"
        );
        let bad = format!("{t}[behavior]\ncut_in_check = true\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(e.to_string().contains("expected an inline table"), "{e}");
    }
}
