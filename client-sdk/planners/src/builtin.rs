//! The table of built-in planners ([`BUILTINS`]) and the one parse of a planner's name
//! ([`parse`]), shared by the command line (`--planner`), the batch grids (`variants`), the
//! evaluation daemon's jobs (their grids) and `rules lint --scenarios`.
//!
//! A row names a planner, says what argument it takes and makes it: [`Builtin::make`] reads
//! and checks what the description names once, and gives the policy of each episode (in
//! process, and in the planner process on its copy of the world). Adding a planner is one file
//! (its `rulesim_world::Policy`) and one row here; the test
//! `every_builtin_planner_parses_displays_and_plays` goes through every row.

use std::sync::Arc;

use rulesim_mcts::MctsPlanner;
use rulesim_schemas::{MctsSpec, PlannerSpec, PlannerSpecError, VariantSet};
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner};
use rulesim_world::map::Polygon;
use rulesim_world::{Policy, RuleBook};

use crate::registry::{RegistryError, mcts_config, planner_rules, script_policy, variant_set};

/// What a built-in planner takes after `name:`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arg {
    /// Nothing: `idm`.
    None,
    /// A file, shown as the placeholder (`script:PATH`): a grid resolves a relative one
    /// against its own folder, an evaluation daemon copies it into the job's snapshot.
    File(&'static str),
    /// The MCTS family's `[:VARIANT[:ITERATIONS]]`, typed into an [`MctsSpec`].
    Mcts,
}

/// Makes the policy of one episode from the rule set its evaluators use (`None`: no rules)
/// and the ego's goal.
pub type MakePolicy =
    Box<dyn Fn(Option<Arc<RuleBook>>, &Polygon) -> Result<Box<dyn Policy>, RegistryError>>;

/// A planner made from its description: everything it names read and checked.
pub struct Made {
    /// The name results carry for it (a planner process acknowledges headers with it).
    pub name: String,
    /// The policy of each episode.
    pub policy: MakePolicy,
}

impl Made {
    /// A planner whose episodes each get a fresh `make()`.
    fn each<P: Policy + 'static>(name: impl Into<String>, make: fn() -> P) -> Made {
        Made {
            name: name.into(),
            policy: Box::new(move |_, _| Ok(Box::new(make()))),
        }
    }
}

/// One built-in planner.
pub struct Builtin {
    /// Its name: the `--planner` value, a grid's `variants` entry and result rows' `variant`.
    pub name: &'static str,
    /// What it takes after `name:`.
    pub arg: Arg,
    /// What it does, in a few words (the help text lists it).
    pub about: &'static str,
    /// The planner of a description of this row.
    pub make: fn(&PlannerSpec) -> Result<Made, RegistryError>,
}

/// The built-in planners, in the order help texts list them.
pub static BUILTINS: &[Builtin] = &[
    Builtin {
        name: "idm",
        arg: Arg::None,
        about: "IDM gap keeping at 14 m/s, macro action gap_keeping",
        make: |_| Ok(Made::each("idm", || IdmPlanner)),
    },
    Builtin {
        name: "constant",
        arg: Arg::None,
        about: "keep speed and lane, macro action keep_0",
        make: |_| Ok(Made::each("constant", || ConstantPlanner)),
    },
    Builtin {
        name: "mobil",
        arg: Arg::None,
        about: "drive like the other agents, MOBIL lane changes and IDM, raw controls",
        make: |_| Ok(Made::each("mobil", MobilPlanner::default)),
    },
    Builtin {
        name: "script",
        arg: Arg::File("PATH"),
        about: "replay an action script file, one action per tick",
        make: script,
    },
    Builtin {
        name: "mcts",
        arg: Arg::Mcts,
        about: "the MCTS family, a variant (default sa-lex-zip-sd) with a budget per step",
        make: mcts,
    },
];

/// The row of a description.
pub fn row(spec: &PlannerSpec) -> Result<&'static Builtin, PlannerSpecError> {
    let name = match spec {
        PlannerSpec::Builtin { name, .. } => name.as_str(),
        PlannerSpec::Mcts(_) => "mcts",
    };
    BUILTINS
        .iter()
        .find(|b| b.name == name)
        .ok_or_else(|| PlannerSpecError::Unknown {
            name: name.to_string(),
            expected: expected(None),
        })
}

/// A row's text form: `idm`, `script:PATH`, `mcts[:VARIANT[:ITERATIONS]]`.
pub fn form(b: &Builtin) -> String {
    match b.arg {
        Arg::None => b.name.to_string(),
        Arg::File(p) => format!("{}:{p}", b.name),
        Arg::Mcts => format!("{}[:VARIANT[:ITERATIONS]]", b.name),
    }
}

/// The help text of `--planner`: every row's form and what it does.
pub fn help() -> String {
    let rows: Vec<String> = BUILTINS
        .iter()
        .map(|b| format!("{}: {}", form(b), b.about))
        .collect();
    format!(
        "The ego's planner. {}; or a variant's name, as a grid names planners (`rulesim variants` lists them)",
        rows.join("; ")
    )
}

/// The planners there are, for messages: every row's form, then the variants' names.
fn expected(variants: Option<&VariantSet>) -> String {
    let mut v: Vec<String> = BUILTINS.iter().map(form).collect();
    if let Some(set) = variants {
        let names: Vec<&str> = set.variants().iter().map(|d| d.name.as_str()).collect();
        v.push(format!("a variant's name ({})", names.join(", ")));
    }
    let last = v.pop().unwrap_or_default();
    format!("{} or {last}", v.join(", "))
}

/// The one parse of a planner's name: a row of [`BUILTINS`] (with its argument after `:`),
/// else the name of a variant of `variants` (an MCTS planner of that variant, its budget
/// from the config or the caller). Every caller accepts the same planners.
pub fn parse(text: &str, variants: &VariantSet) -> Result<PlannerSpec, PlannerSpecError> {
    let (name, arg) = match text.split_once(':') {
        Some((n, a)) => (n, Some(a)),
        None => (text, None),
    };
    if let Some(b) = BUILTINS.iter().find(|b| b.name == name) {
        let argument = |message: String| PlannerSpecError::Argument {
            spec: text.to_string(),
            message,
        };
        return match (b.arg, arg) {
            (Arg::Mcts, a) => Ok(PlannerSpec::Mcts(MctsSpec::from_arg(text, a)?)),
            (Arg::None, None) => Ok(PlannerSpec::builtin(name)),
            (Arg::None, Some(_)) => Err(argument(format!("{name} takes no argument"))),
            (Arg::File(_), Some(a)) if !a.is_empty() => Ok(PlannerSpec::Builtin {
                name: name.to_string(),
                arg: Some(a.to_string()),
            }),
            (Arg::File(p), _) => Err(argument(format!(
                "{name} needs a {p}, as in {name}:actions.txt"
            ))),
        };
    }
    if arg.is_none() && variants.get(text).is_ok() {
        return Ok(PlannerSpec::Mcts(MctsSpec::new(Some(text), None)));
    }
    Err(PlannerSpecError::Unknown {
        name: text.to_string(),
        expected: expected(Some(variants)),
    })
}

/// The file a description names as its argument (a row of [`Arg::File`]), if any.
pub fn file_arg(spec: &PlannerSpec) -> Option<&str> {
    match (spec, row(spec).map(|b| b.arg)) {
        (PlannerSpec::Builtin { arg: Some(a), .. }, Ok(Arg::File(_))) => Some(a),
        _ => None,
    }
}

/// The planner of a description (its row's [`Builtin::make`]).
pub fn make(spec: &PlannerSpec) -> Result<Made, RegistryError> {
    (row(spec)?.make)(spec)
}

fn script(spec: &PlannerSpec) -> Result<Made, RegistryError> {
    let path = file_arg(spec).unwrap_or_default();
    // read and checked once; every episode plays it from tick 0
    let s = script_policy(std::path::Path::new(path))?;
    Ok(Made {
        name: s.name(),
        policy: Box::new(move |_, _| Ok(Box::new(s.clone()))),
    })
}

fn mcts(spec: &PlannerSpec) -> Result<Made, RegistryError> {
    let PlannerSpec::Mcts(m) = spec else {
        return Err(RegistryError::NotMcts(spec.to_string()));
    };
    let cfg = mcts_config(m)?;
    let variant = variant_set(m)?.get(m.variant())?.clone();
    let own = planner_rules(m)?;
    let name = match &own {
        None => format!("mcts:{}:{}", variant.name, cfg.iterations),
        Some(b) => format!(
            "mcts:{}:{} rules={}",
            variant.name,
            cfg.iterations,
            b.name()
        ),
    };
    Ok(Made {
        name,
        policy: Box::new(move |rules, goal| {
            Ok(Box::new(MctsPlanner::new(
                cfg.clone(),
                &variant,
                own.clone().or(rules),
                goal.clone(),
            )?))
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_world::map::Vec2;

    fn p(s: &str) -> PlannerSpec {
        parse(s, VariantSet::bundled()).unwrap()
    }

    #[test]
    fn every_builtin_planner_parses_displays_and_plays() {
        let dir = std::env::temp_dir().join(format!("rulesim-builtins-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let script = dir.join("s.txt");
        std::fs::write(&script, "keep_0\n").unwrap();
        let goal = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ])
        .unwrap();
        for b in BUILTINS {
            let text = match b.arg {
                Arg::None => b.name.to_string(),
                Arg::File(_) => format!("{}:{}", b.name, script.display()),
                // SA monitors no rule: it plays without a rule set
                Arg::Mcts => format!("{}:sa", b.name),
            };
            let spec = p(&text);
            assert_eq!(spec.to_string(), text, "{} displays as it parses", b.name);
            assert_eq!(row(&spec).unwrap().name, b.name);
            let made = make(&spec).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert!(made.name.starts_with(b.name), "{}: {}", b.name, made.name);
            let policy = (made.policy)(None, &goal).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert!(policy.name().starts_with(b.name), "{}", policy.name());
            // its form and what it does are in the list every refusal and help text shows
            let e = parse("magic", VariantSet::bundled())
                .unwrap_err()
                .to_string();
            assert!(e.contains(&form(b)), "{e}");
            assert!(help().contains(&format!("{}: {}", form(b), b.about)));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn names_are_parsed_once_for_every_caller() {
        assert_eq!(p("idm"), PlannerSpec::builtin("idm"));
        assert_eq!(p("mobil"), PlannerSpec::builtin("mobil"));
        assert_eq!(p("mcts").variant(), Some("sa-lex-zip-sd"));
        assert_eq!(p("mcts:sa:500").to_string(), "mcts:sa:500");
        // a variant's name is an MCTS planner of it
        assert_eq!(
            p("sa-lex"),
            PlannerSpec::Mcts(MctsSpec::new(Some("sa-lex"), None))
        );
        assert_eq!(
            p("script:a/b.txt"),
            PlannerSpec::Builtin {
                name: "script".into(),
                arg: Some("a/b.txt".into())
            }
        );
        let e = |s: &str| parse(s, VariantSet::bundled()).unwrap_err().to_string();
        assert_eq!(
            e("magic"),
            "unknown planner 'magic', expected idm, constant, mobil, script:PATH, \
             mcts[:VARIANT[:ITERATIONS]] or a variant's name (sa, sa-lex, sa-lex-zip, \
             sa-lex-sd, sa-lex-zip-sd, sa-lex-sd-zip)"
        );
        assert_eq!(
            e("script:"),
            "planner 'script:': script needs a PATH, as in script:actions.txt"
        );
        assert_eq!(e("idm:3"), "planner 'idm:3': idm takes no argument");
        assert!(e("mcts:sa:0").contains("at least 1"));
        assert!(e("sa-lexx").starts_with("unknown planner 'sa-lexx'"));
        assert_eq!(file_arg(&p("script:x.txt")), Some("x.txt"));
        assert_eq!(file_arg(&p("idm")), None);
    }
}
