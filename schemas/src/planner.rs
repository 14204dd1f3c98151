//! Which planner drives the ego: [`PlannerSpec`], the one description that `rulesim run`,
//! `rulesim plan`, the batch grid and the report share, with its string form and the
//! arguments of a planner process (`rulesim plan ...`) that runs it over the wire.
//!
//! String form (the `--planner` value; [`fmt::Display`] writes it back):
//!
//! | text | planner |
//! |---|---|
//! | `idm` | IDM gap keeping at 14 m/s |
//! | `constant` | keep speed and lane |
//! | `mobil` | drive like the other agents (in-process only) |
//! | `script:PATH` | replay an action script (in-process only) |
//! | `mcts`, `mcts:VARIANT`, `mcts:VARIANT:ITERATIONS` | the MCTS family (a variant of a [`VariantSet`]; default `sa-lex-zip-sd`, iterations from the config) |
//!
//! A variant is named here, not resolved: which variants exist depends on the added variants
//! files ([`MctsSpec::variants`]), which a planner process is given too (`--variants FILE`).
//! A batch grid names planners by their row name instead ([`PlannerSpec::from_grid`]): `idm`,
//! `constant`, or a variant name of its [`VariantSet`] (an MCTS planner with the grid's
//! iteration budget).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::variant::{UnknownVariant, VariantSet, check_name};

/// The MCTS planner's options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MctsSpec {
    /// The variant's name (`None`: [`MctsSpec::DEFAULT_VARIANT`]).
    pub variant: Option<String>,
    /// Iterations per planning step (`None`: the config file's, else the default 200); it
    /// wins over the config file and the overrides.
    pub iterations: Option<u32>,
    /// Search threads (`None`: the config file's, else 1); it wins over the config file and
    /// the overrides.
    pub threads: Option<u32>,
    /// An MCTS config file (TOML, format `rulesim-mcts`).
    pub config: Option<PathBuf>,
    /// `key=value` overrides of config parameters, in order.
    pub sets: Vec<String>,
    /// Variants files (format `rulesim-variants`) whose variants are added to the bundled ones.
    pub variants: Vec<PathBuf>,
    /// The rule set this planner optimises (format `rulesim-rules`); `None`: the episode's,
    /// the one its evaluators count (`rulesim study` plans with one set and evaluates with
    /// another). A variant's rule elements name rules of this set.
    pub rules: Option<PathBuf>,
}

impl MctsSpec {
    /// The default variant, `sa-lex-zip-sd`, with the config's iterations.
    pub const DEFAULT_VARIANT: &'static str = "sa-lex-zip-sd";

    /// A variant with an iteration budget, no config file, no overrides.
    pub fn new(variant: Option<&str>, iterations: Option<u32>) -> MctsSpec {
        MctsSpec {
            variant: variant.map(str::to_string),
            iterations,
            threads: None,
            config: None,
            sets: Vec::new(),
            variants: Vec::new(),
            rules: None,
        }
    }

    /// The name of the variant that runs.
    pub fn variant(&self) -> &str {
        self.variant.as_deref().unwrap_or(Self::DEFAULT_VARIANT)
    }
}

/// A planner for the ego.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlannerSpec {
    /// IDM gap keeping at 14 m/s (macro action `gap_keeping`).
    Idm,
    /// Keep the current speed and lane (macro action `keep_0`).
    Constant,
    /// MOBIL lane changes and IDM gap keeping, like the other agents (raw controls).
    Mobil,
    /// A scripted ego reading an action script file.
    Script(PathBuf),
    /// The MCTS family.
    Mcts(MctsSpec),
}

/// Why a planner description was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlannerSpecError {
    /// Not a planner's name.
    #[error("unknown planner '{0}', expected idm, constant, mobil, mcts or script:PATH")]
    Unknown(String),
    /// `script:` without a path.
    #[error("script: needs a path, as in script:actions.txt")]
    ScriptPath,
    /// A grid's variant that is not one of its variants.
    #[error(transparent)]
    Variant(#[from] UnknownVariant),
    /// `mcts:VARIANT` or `--variant` with a name no variant can have.
    #[error("planner '{spec}': {message}")]
    VariantName {
        /// The planner text.
        spec: String,
        /// What is wrong with the name.
        message: String,
    },
    /// `mcts:VARIANT:N` with a bad budget.
    #[error("planner '{0}': the iterations must be a whole number of at least 1")]
    Iterations(String),
    /// Two variants for one planner.
    #[error("planner '{spec}' and --variant {flag} name different variants")]
    VariantConflict {
        /// The `--planner` text.
        spec: String,
        /// The `--variant` value.
        flag: String,
    },
    /// Two budgets for one planner.
    #[error("planner '{spec}' and --iterations {flag} name different budgets")]
    IterationsConflict {
        /// The `--planner` text.
        spec: String,
        /// The `--iterations` value.
        flag: u32,
    },
    /// A planner that exists only inside the simulator process.
    /// A config path that cannot be made absolute for the planner process.
    #[error("cannot resolve {path}: {message}")]
    Resolve {
        /// The path.
        path: String,
        /// Why.
        message: String,
    },
}

impl PlannerSpec {
    /// The planner a batch grid names by its row name: `idm`, `constant`, or a variant of
    /// `variants` (MCTS with `iterations`, and the set's added files for its planner process).
    pub fn from_grid(
        name: &str,
        iterations: u32,
        variants: &VariantSet,
    ) -> Result<PlannerSpec, PlannerSpecError> {
        Ok(match name {
            "idm" => PlannerSpec::Idm,
            "constant" => PlannerSpec::Constant,
            v => {
                variants.get(v)?;
                let mut m = MctsSpec::new(Some(v), Some(iterations));
                m.variants = variants.added_files().to_vec();
                PlannerSpec::Mcts(m)
            }
        })
    }

    /// The variant's name, for an MCTS planner.
    pub fn variant(&self) -> Option<&str> {
        match self {
            PlannerSpec::Mcts(m) => Some(m.variant()),
            _ => None,
        }
    }

    /// Adds the MCTS options of the command line (`--variant`, `--iterations`, `--config`,
    /// `--set`, `--variants`) to an `mcts` planner; other planners ignore them. A variant or
    /// budget that contradicts the `mcts:VARIANT:N` text is an error.
    pub fn with_mcts_options(
        self,
        variant: Option<String>,
        iterations: Option<u32>,
        config: Option<PathBuf>,
        sets: Vec<String>,
        variants: Vec<PathBuf>,
    ) -> Result<PlannerSpec, PlannerSpecError> {
        let PlannerSpec::Mcts(mut m) = self else {
            return Ok(self);
        };
        let spec = PlannerSpec::Mcts(m.clone()).to_string();
        match (&m.variant, variant) {
            (Some(a), Some(b)) if *a != b => {
                return Err(PlannerSpecError::VariantConflict { spec, flag: b });
            }
            (_, Some(b)) => {
                check_name(&b).map_err(|message| PlannerSpecError::VariantName {
                    spec: format!("--variant {b}"),
                    message,
                })?;
                m.variant = Some(b);
            }
            _ => {}
        }
        match (m.iterations, iterations) {
            (Some(a), Some(b)) if a != b => {
                return Err(PlannerSpecError::IterationsConflict { spec, flag: b });
            }
            (_, Some(b)) => m.iterations = Some(b),
            _ => {}
        }
        m.config = config.or(m.config);
        m.sets.extend(sets);
        m.variants.extend(variants);
        Ok(PlannerSpec::Mcts(m))
    }

    /// The arguments of `rulesim plan` (after `--instance NAME`) that run this planner in a
    /// planner process (every planner can); config and variants paths are made absolute (the
    /// process may run elsewhere), a script path is kept as given (it names the planner in
    /// results).
    pub fn plan_args(&self) -> Result<Vec<String>, PlannerSpecError> {
        let mut v: Vec<String> = vec!["--planner".into()];
        match self {
            PlannerSpec::Idm => v.push("idm".into()),
            PlannerSpec::Constant => v.push("constant".into()),
            PlannerSpec::Mobil => v.push("mobil".into()),
            // as given, so results name it alike in both modes: the planner processes of `run`
            // and `batch` start in their working folder
            PlannerSpec::Script(p) => v.push(format!("script:{}", p.display())),
            PlannerSpec::Mcts(m) => {
                v.extend(["mcts".into(), "--variant".into(), m.variant().into()]);
                for f in &m.variants {
                    v.extend(["--variants".into(), absolute(f)?]);
                }
                if let Some(n) = m.iterations {
                    v.extend(["--iterations".into(), n.to_string()]);
                }
                if let Some(n) = m.threads {
                    v.extend(["--threads".into(), n.to_string()]);
                }
                if let Some(c) = &m.config {
                    v.extend(["--config".into(), absolute(c)?]);
                }
                for s in &m.sets {
                    v.extend(["--set".into(), s.clone()]);
                }
                if let Some(r) = &m.rules {
                    v.extend(["--planner-rules".into(), absolute(r)?]);
                }
            }
        }
        Ok(v)
    }
}

fn absolute(p: &Path) -> Result<String, PlannerSpecError> {
    std::path::absolute(p)
        .map(|a| a.display().to_string())
        .map_err(|e| PlannerSpecError::Resolve {
            path: p.display().to_string(),
            message: e.to_string(),
        })
}

impl std::str::FromStr for PlannerSpec {
    type Err = PlannerSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(path) = s.strip_prefix("script:") {
            if path.is_empty() {
                return Err(PlannerSpecError::ScriptPath);
            }
            return Ok(PlannerSpec::Script(PathBuf::from(path)));
        }
        if let Some(rest) = s.strip_prefix("mcts:") {
            let (variant, iterations) = match rest.split_once(':') {
                Some((v, n)) => {
                    let n: u32 = n
                        .parse()
                        .ok()
                        .filter(|&n| n > 0)
                        .ok_or_else(|| PlannerSpecError::Iterations(s.to_string()))?;
                    (v, Some(n))
                }
                None => (rest, None),
            };
            check_name(variant).map_err(|message| PlannerSpecError::VariantName {
                spec: s.to_string(),
                message,
            })?;
            return Ok(PlannerSpec::Mcts(MctsSpec::new(Some(variant), iterations)));
        }
        Ok(match s {
            "idm" => PlannerSpec::Idm,
            "constant" => PlannerSpec::Constant,
            "mobil" => PlannerSpec::Mobil,
            "mcts" => PlannerSpec::Mcts(MctsSpec::new(None, None)),
            _ => return Err(PlannerSpecError::Unknown(s.to_string())),
        })
    }
}

impl fmt::Display for PlannerSpec {
    /// The string form; an MCTS planner's config file and overrides are not part of it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlannerSpec::Idm => f.write_str("idm"),
            PlannerSpec::Constant => f.write_str("constant"),
            PlannerSpec::Mobil => f.write_str("mobil"),
            PlannerSpec::Script(p) => write!(f, "script:{}", p.display()),
            PlannerSpec::Mcts(m) => {
                f.write_str("mcts")?;
                match (&m.variant, m.iterations) {
                    (None, None) => Ok(()),
                    (_, None) => write!(f, ":{}", m.variant()),
                    (_, Some(n)) => write!(f, ":{}:{n}", m.variant()),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> PlannerSpec {
        s.parse().unwrap()
    }

    #[test]
    fn the_string_form_round_trips() {
        for s in [
            "idm",
            "mcts",
            "constant",
            "mobil",
            "script:a/b.txt",
            "mcts:sa",
            "mcts:sa-lex-sd-zip:500",
        ] {
            assert_eq!(p(s).to_string(), s);
        }
        assert_eq!(p("mcts").to_string(), "mcts");
        assert_eq!(p("mcts").variant(), Some("sa-lex-zip-sd"));
        let e = "magic".parse::<PlannerSpec>().unwrap_err().to_string();
        assert_eq!(
            e,
            "unknown planner 'magic', expected idm, constant, mobil, mcts or script:PATH"
        );
        assert!("script:".parse::<PlannerSpec>().is_err());
        assert!("mcts:sa:0".parse::<PlannerSpec>().is_err());
        // a name is resolved against a variant set later; only its form is checked here
        assert!("mcts:nope".parse::<PlannerSpec>().is_ok());
        let e = "mcts:a b".parse::<PlannerSpec>().unwrap_err().to_string();
        assert!(
            e.starts_with("planner 'mcts:a b': variant name 'a b': ' '"),
            "{e}"
        );
        assert!("mcts:".parse::<PlannerSpec>().is_err());
    }

    #[test]
    fn plan_args_are_those_of_rulesim_plan() {
        assert_eq!(p("idm").plan_args().unwrap(), ["--planner", "idm"]);
        let m = p("mcts")
            .with_mcts_options(
                Some("sa".into()),
                Some(50),
                None,
                vec!["horizon=10".into()],
                Vec::new(),
            )
            .unwrap();
        assert_eq!(
            m.plan_args().unwrap(),
            [
                "--planner",
                "mcts",
                "--variant",
                "sa",
                "--iterations",
                "50",
                "--set",
                "horizon=10"
            ]
        );
        assert_eq!(p("mobil").plan_args().unwrap(), ["--planner", "mobil"]);
        assert_eq!(
            p("script:dir/x.txt").plan_args().unwrap(),
            ["--planner", "script:dir/x.txt"]
        );
        assert!(
            p("mcts:sa:200")
                .with_mcts_options(None, Some(300), None, Vec::new(), Vec::new())
                .is_err()
        );
        assert!(
            p("mcts:sa")
                .with_mcts_options(Some("sa-lex".into()), None, None, Vec::new(), Vec::new())
                .is_err()
        );
    }

    #[test]
    fn grid_names() {
        let set = VariantSet::bundled();
        assert_eq!(
            PlannerSpec::from_grid("idm", 200, set).unwrap(),
            PlannerSpec::Idm
        );
        assert_eq!(
            PlannerSpec::from_grid("sa-lex", 500, set)
                .unwrap()
                .to_string(),
            "mcts:sa-lex:500"
        );
        let e = PlannerSpec::from_grid("sa-lexx", 1, set)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown variant 'sa-lexx'"), "{e}");
    }

    #[test]
    fn added_variants_files_reach_the_planner_process() {
        let m = p("mcts:mine:300")
            .with_mcts_options(
                None,
                None,
                None,
                Vec::new(),
                vec![PathBuf::from("/abs/v.toml")],
            )
            .unwrap();
        assert_eq!(
            m.plan_args().unwrap(),
            [
                "--planner",
                "mcts",
                "--variant",
                "mine",
                "--variants",
                "/abs/v.toml",
                "--iterations",
                "300"
            ]
        );
    }
}
