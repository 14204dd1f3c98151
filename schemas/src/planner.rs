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
//! | `mcts`, `mcts:VARIANT`, `mcts:VARIANT:ITERATIONS` | the MCTS family ([`Variant`]; default `sa-lex-zip-sd`, iterations from the config) |
//!
//! A batch grid names planners by their row name instead ([`PlannerSpec::from_grid`]): `idm`,
//! `constant`, or a variant name (an MCTS planner with the grid's iteration budget).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::variant::{UnknownVariant, Variant};

/// The MCTS planner's options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MctsSpec {
    /// The variant (`None`: [`MctsSpec::DEFAULT_VARIANT`]).
    pub variant: Option<Variant>,
    /// Iterations per planning step (`None`: the config file's, else the default 200).
    pub iterations: Option<u32>,
    /// An MCTS config file (TOML, format `rulesim-mcts`).
    pub config: Option<PathBuf>,
    /// `key=value` overrides of config parameters, in order.
    pub sets: Vec<String>,
}

impl MctsSpec {
    /// The default variant, `sa-lex-zip-sd`, with the config's iterations.
    pub const DEFAULT_VARIANT: Variant = Variant::SaLexZipSd;

    /// A variant with an iteration budget, no config file, no overrides.
    pub fn new(variant: Option<Variant>, iterations: Option<u32>) -> MctsSpec {
        MctsSpec {
            variant,
            iterations,
            config: None,
            sets: Vec::new(),
        }
    }

    /// The variant that runs.
    pub fn variant(&self) -> Variant {
        self.variant.unwrap_or(Self::DEFAULT_VARIANT)
    }

    /// The `--set` list a config loader applies: the overrides, then `iterations=N` if a
    /// budget is given (it wins over the file and the overrides).
    pub fn config_sets(&self) -> Vec<String> {
        let mut sets = self.sets.clone();
        if let Some(n) = self.iterations {
            sets.push(format!("iterations={n}"));
        }
        sets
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
    /// `mcts:VARIANT` with an unknown variant.
    #[error(transparent)]
    Variant(#[from] UnknownVariant),
    /// `mcts:VARIANT:N` with a bad budget.
    #[error("planner '{0}': the iterations must be a whole number of at least 1")]
    Iterations(String),
    /// Two variants for one planner.
    #[error("planner '{spec}' and --variant {flag} name different variants")]
    VariantConflict {
        /// The `--planner` text.
        spec: String,
        /// The `--variant` value.
        flag: Variant,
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
    /// The planner a batch grid names by its row name: `idm`, `constant`, or a variant name
    /// (MCTS with `iterations`).
    pub fn from_grid(name: &str, iterations: u32) -> Result<PlannerSpec, PlannerSpecError> {
        Ok(match name {
            "idm" => PlannerSpec::Idm,
            "constant" => PlannerSpec::Constant,
            v => PlannerSpec::Mcts(MctsSpec::new(Some(Variant::parse(v)?), Some(iterations))),
        })
    }

    /// The variant, for an MCTS planner.
    pub fn variant(&self) -> Option<Variant> {
        match self {
            PlannerSpec::Mcts(m) => Some(m.variant()),
            _ => None,
        }
    }

    /// The label of a result-row name (`variant` column): the paper's label of a variant,
    /// else the name itself.
    pub fn row_label(name: &str) -> String {
        Variant::parse(name).map_or_else(|_| name.to_string(), |v| v.label().to_string())
    }

    /// The sort key of a result-row name: the variants in the paper's order, then other
    /// planners by name.
    pub fn row_rank(name: &str) -> (usize, String) {
        match Variant::parse(name) {
            Ok(v) => (v.rank(), String::new()),
            Err(_) => (Variant::ALL.len(), name.to_string()),
        }
    }

    /// Adds the MCTS options of the command line (`--variant`, `--iterations`, `--config`,
    /// `--set`) to an `mcts` planner; other planners ignore them. A variant or budget that
    /// contradicts the `mcts:VARIANT:N` text is an error.
    pub fn with_mcts_options(
        self,
        variant: Option<Variant>,
        iterations: Option<u32>,
        config: Option<PathBuf>,
        sets: Vec<String>,
    ) -> Result<PlannerSpec, PlannerSpecError> {
        let PlannerSpec::Mcts(mut m) = self else {
            return Ok(self);
        };
        let spec = PlannerSpec::Mcts(m.clone()).to_string();
        match (m.variant, variant) {
            (Some(a), Some(b)) if a != b => {
                return Err(PlannerSpecError::VariantConflict { spec, flag: b });
            }
            (_, Some(b)) => m.variant = Some(b),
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
        Ok(PlannerSpec::Mcts(m))
    }

    /// The arguments of `rulesim plan` (after `--instance NAME`) that run this planner in a
    /// planner process (every planner can); a config path is made absolute (the process may run
    /// elsewhere), a script path is kept as given (it names the planner in results).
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
                v.extend(["mcts".into(), "--variant".into(), m.variant().name().into()]);
                if let Some(n) = m.iterations {
                    v.extend(["--iterations".into(), n.to_string()]);
                }
                if let Some(c) = &m.config {
                    v.extend(["--config".into(), absolute(c)?]);
                }
                for s in &m.sets {
                    v.extend(["--set".into(), s.clone()]);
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
            return Ok(PlannerSpec::Mcts(MctsSpec::new(
                Some(Variant::parse(variant)?),
                iterations,
            )));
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
                match (m.variant, m.iterations) {
                    (None, None) => Ok(()),
                    (v, None) => write!(f, ":{}", v.unwrap_or(MctsSpec::DEFAULT_VARIANT)),
                    (v, Some(n)) => write!(f, ":{}:{n}", v.unwrap_or(MctsSpec::DEFAULT_VARIANT)),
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
        assert_eq!(p("mcts").variant(), Some(Variant::SaLexZipSd));
        let e = "magic".parse::<PlannerSpec>().unwrap_err().to_string();
        assert_eq!(
            e,
            "unknown planner 'magic', expected idm, constant, mobil, mcts or script:PATH"
        );
        assert!("script:".parse::<PlannerSpec>().is_err());
        assert!("mcts:sa:0".parse::<PlannerSpec>().is_err());
        assert!("mcts:nope".parse::<PlannerSpec>().is_err());
    }

    #[test]
    fn plan_args_are_those_of_rulesim_plan() {
        assert_eq!(p("idm").plan_args().unwrap(), ["--planner", "idm"]);
        let m = p("mcts")
            .with_mcts_options(Some(Variant::Sa), Some(50), None, vec!["horizon=10".into()])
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
                .with_mcts_options(None, Some(300), None, Vec::new())
                .is_err()
        );
        assert!(
            p("mcts:sa")
                .with_mcts_options(Some(Variant::SaLex), None, None, Vec::new())
                .is_err()
        );
    }

    #[test]
    fn grid_names_and_labels() {
        assert_eq!(
            PlannerSpec::from_grid("idm", 200).unwrap(),
            PlannerSpec::Idm
        );
        assert_eq!(
            PlannerSpec::from_grid("sa-lex", 500).unwrap().to_string(),
            "mcts:sa-lex:500"
        );
        let e = PlannerSpec::from_grid("sa-lexx", 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown variant 'sa-lexx'"), "{e}");
        assert_eq!(PlannerSpec::row_label("sa-lex-zip-sd"), "SA-Lex (Zip > SD)");
        assert_eq!(PlannerSpec::row_label("mine"), "mine");
        let mut v = vec!["zz", "sa-lex-sd-zip", "aa", "sa", "sa-lex-zip"];
        v.sort_by_key(|v| PlannerSpec::row_rank(v));
        assert_eq!(v, vec!["sa", "sa-lex-zip", "sa-lex-sd-zip", "aa", "zz"]);
    }
}
