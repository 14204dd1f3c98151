//! Which planner drives the ego: [`PlannerSpec`], the one description that `rulesim run`,
//! `rulesim plan`, the batch grid, the evaluation daemon's jobs and the report share, with its
//! string form.
//!
//! String form ([`fmt::Display`] writes it; `rulesim_planners::parse` reads it, the one parse
//! of a planner's name, against the table of built-in planners there):
//!
//! | text | description |
//! |---|---|
//! | `idm`, `constant`, `mobil`, `script:PATH`, ... | [`PlannerSpec::Builtin`]: a row of the registry's table, with its argument |
//! | `mcts`, `mcts:VARIANT`, `mcts:VARIANT:ITERATIONS`, or a variant's name | [`PlannerSpec::Mcts`]: the MCTS family (a variant of a [`VariantSet`](crate::VariantSet); default [`MctsSpec::DEFAULT_VARIANT`], iterations from the config) |
//!
//! A variant is named here, not resolved: which variants exist depends on the added variants
//! files ([`MctsSpec::variants`]), which a planner process is given too. A description crosses
//! to a planner process whole, as its serde form (`rulesim_planners::plan_args`): its budget is
//! the same `u32` on both sides, never command-line text parsed again.

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::variant::{UnknownVariant, check_name};

/// The MCTS planner's options.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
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
    /// The variant an MCTS planner runs when none is named, `sa-lex-zip-sd` (the one place it
    /// is written: `rulesim variants --json` marks it, and the Python environment reads it
    /// there).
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

    /// The description of `mcts:ARG` (`text` is the whole planner text, for messages): `ARG`
    /// is `VARIANT` or `VARIANT:ITERATIONS`, `None` for a bare `mcts`.
    pub fn from_arg(text: &str, arg: Option<&str>) -> Result<MctsSpec, PlannerSpecError> {
        let Some(rest) = arg else {
            return Ok(MctsSpec::new(None, None));
        };
        let (variant, iterations) = match rest.split_once(':') {
            Some((v, n)) => {
                let n: u32 = n
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| PlannerSpecError::Iterations(text.to_string()))?;
                (v, Some(n))
            }
            None => (rest, None),
        };
        check_name(variant).map_err(|message| PlannerSpecError::VariantName {
            spec: text.to_string(),
            message,
        })?;
        Ok(MctsSpec::new(Some(variant), iterations))
    }
}

/// A planner for the ego.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlannerSpec {
    /// A built-in planner of the registry's table (`rulesim_planners::BUILTINS`): its name
    /// and, for a row that takes one (`script:PATH`), its argument.
    Builtin {
        /// The row's name (`idm`).
        name: String,
        /// The text after `name:` (`None`: none).
        arg: Option<String>,
    },
    /// The MCTS family, with its typed options.
    Mcts(MctsSpec),
}

/// Why a planner description was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlannerSpecError {
    /// Not a planner's name.
    #[error("unknown planner '{name}', expected {expected}")]
    Unknown {
        /// The text.
        name: String,
        /// The planners there are (the registry's table and the variants' names).
        expected: String,
    },
    /// A planner that takes an argument without one (`script:`), or one that takes none with
    /// one (`idm:x`).
    #[error("planner '{spec}': {message}")]
    Argument {
        /// The planner text.
        spec: String,
        /// What the planner takes.
        message: String,
    },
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
    /// A grid's `mcts:VARIANT:N`: a grid's budgets are its `iterations`.
    #[error(
        "planner '{0}' in a grid: the grid's `iterations` give the budgets, name the variant alone"
    )]
    GridBudget(String),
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
    /// A path that cannot be made absolute for the planner process.
    #[error("cannot resolve {path}: {message}")]
    Resolve {
        /// The path.
        path: String,
        /// Why.
        message: String,
    },
}

impl PlannerSpec {
    /// A built-in planner without an argument (`idm`).
    pub fn builtin(name: &str) -> PlannerSpec {
        PlannerSpec::Builtin {
            name: name.to_string(),
            arg: None,
        }
    }

    /// The variant's name, for an MCTS planner.
    pub fn variant(&self) -> Option<&str> {
        match self {
            PlannerSpec::Mcts(m) => Some(m.variant()),
            PlannerSpec::Builtin { .. } => None,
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

    /// The same description with its MCTS files (config, variants files, rule set) made
    /// absolute, for a planner process that may run in another folder. A built-in's argument
    /// is kept as given (a script's path names the planner in results, alike in both modes:
    /// the planner processes of `run` and `batch` start in their working folder).
    pub fn resolved(&self) -> Result<PlannerSpec, PlannerSpecError> {
        let PlannerSpec::Mcts(m) = self else {
            return Ok(self.clone());
        };
        let abs = |p: &PathBuf| {
            std::path::absolute(p).map_err(|e| PlannerSpecError::Resolve {
                path: p.display().to_string(),
                message: e.to_string(),
            })
        };
        let mut m = m.clone();
        m.config = m.config.as_ref().map(abs).transpose()?;
        m.variants = m.variants.iter().map(abs).collect::<Result<_, _>>()?;
        m.rules = m.rules.as_ref().map(abs).transpose()?;
        Ok(PlannerSpec::Mcts(m))
    }
}

impl fmt::Display for PlannerSpec {
    /// The string form; an MCTS planner's config file and overrides are not part of it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlannerSpec::Builtin { name, arg: None } => f.write_str(name),
            PlannerSpec::Builtin { name, arg: Some(a) } => write!(f, "{name}:{a}"),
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

    fn mcts(arg: Option<&str>) -> PlannerSpec {
        let text = arg.map_or("mcts".to_string(), |a| format!("mcts:{a}"));
        PlannerSpec::Mcts(MctsSpec::from_arg(&text, arg).unwrap())
    }

    #[test]
    fn the_string_form_of_mcts_arguments_round_trips() {
        for a in ["sa", "sa-lex-sd-zip:500"] {
            assert_eq!(mcts(Some(a)).to_string(), format!("mcts:{a}"));
        }
        assert_eq!(mcts(None).to_string(), "mcts");
        assert_eq!(mcts(None).variant(), Some("sa-lex-zip-sd"));
        let script = PlannerSpec::Builtin {
            name: "script".into(),
            arg: Some("a/b.txt".into()),
        };
        assert_eq!(script.to_string(), "script:a/b.txt");
        assert_eq!(PlannerSpec::builtin("idm").to_string(), "idm");
        assert!(MctsSpec::from_arg("mcts:sa:0", Some("sa:0")).is_err());
        // a name is resolved against a variant set later; only its form is checked here
        assert!(MctsSpec::from_arg("mcts:nope", Some("nope")).is_ok());
        let e = MctsSpec::from_arg("mcts:a b", Some("a b"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("planner 'mcts:a b': variant name 'a b': ' '"),
            "{e}"
        );
        assert!(MctsSpec::from_arg("mcts:", Some("")).is_err());
    }

    #[test]
    fn command_line_options_join_the_mcts_description() {
        let m = mcts(None)
            .with_mcts_options(
                Some("sa".into()),
                Some(50),
                None,
                vec!["horizon=10".into()],
                vec![PathBuf::from("v.toml")],
            )
            .unwrap();
        let PlannerSpec::Mcts(s) = &m else {
            panic!("{m:?}")
        };
        assert_eq!(
            (s.variant(), s.iterations, s.sets.as_slice()),
            ("sa", Some(50), ["horizon=10".to_string()].as_slice())
        );
        // made absolute for a planner process elsewhere
        let PlannerSpec::Mcts(r) = m.resolved().unwrap() else {
            panic!()
        };
        assert!(r.variants[0].is_absolute() && r.variants[0].ends_with("v.toml"));
        assert!(
            mcts(Some("sa:200"))
                .with_mcts_options(None, Some(300), None, Vec::new(), Vec::new())
                .is_err()
        );
        assert!(
            mcts(Some("sa"))
                .with_mcts_options(Some("sa-lex".into()), None, None, Vec::new(), Vec::new())
                .is_err()
        );
        // other planners ignore them
        let idm = PlannerSpec::builtin("idm");
        assert_eq!(
            idm.clone()
                .with_mcts_options(None, Some(5), None, Vec::new(), Vec::new())
                .unwrap(),
            idm
        );
    }
}
