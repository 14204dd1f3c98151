//! `rulesim variants`: the MCTS variants there are (the bundled six and those of `--variants`
//! files), checked against a rule set as `rulesim run` checks them, printed as text or JSON.
//! The Python environment (`rulesim_client.env.RulesimEnv`) reads its reward vector's
//! elements from here, so that a variant is defined in its file only, and which variant is the
//! default (`--default`, the JSON's `default`: `MctsSpec::DEFAULT_VARIANT`, written once).

use std::path::PathBuf;

use anyhow::Result;
use rulesim_schemas::variant::Element;
use rulesim_schemas::{MctsSpec, VariantDef, VariantSet};
use rulesim_world::RuleBook;
use serde_json::{Value, json};

use crate::out;

/// `rulesim variants`.
#[derive(clap::Args)]
pub struct Args {
    /// Add the MCTS variants of this file (TOML, format "rulesim-variants") to the bundled
    /// six (repeatable; a name may not clash, a rule element must be a rule of the rule set).
    #[arg(long = "variants", value_name = "FILE")]
    variants: Vec<PathBuf>,
    /// The rule set the variants' rule elements must name rules of (`--rules FILE`, default
    /// the bundled merge rules; `--no-rules`: none, so a variant with a rule element is
    /// refused).
    #[command(flatten)]
    rules: crate::rule_args::RuleArgs,
    /// Print only this variant, after checking that it exists and that the rule set has the
    /// rules it names (what a planner of it would refuse).
    #[arg(long)]
    variant: Option<String>,
    /// Print only the default variant (the one an MCTS planner runs when none is named), after
    /// the checks of --variant.
    #[arg(long, conflicts_with = "variant")]
    default: bool,
    /// Print JSON: `{"rule_set": {"name", "rules": [{"name", "weight", "priority"}]} or null,
    /// "default": NAME, "variants": [{"name", "label", "elements": [{"name", "kind",
    /// "threshold"}], "file", "bundled", "default", ...}]}`.
    #[arg(long)]
    json: bool,
}

pub fn command(a: Args) -> Result<()> {
    let set = VariantSet::load(&a.variants)?;
    let book = a.rules.book()?;
    let book = book.as_deref();
    // what `rulesim run` and a planner process refuse: every added variant, and the one asked
    // for, names only rules of the rule set
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, book)?;
    }
    let default = MctsSpec::DEFAULT_VARIANT;
    let asked = a.variant.as_deref().or(a.default.then_some(default));
    let shown: Vec<&VariantDef> = match asked {
        Some(name) => {
            let v = set.get(name)?;
            rulesim_mcts::drive::element_rules(v, book)?;
            vec![v]
        }
        None => set.variants().iter().collect(),
    };
    let is_bundled = |v: &VariantDef| !set.added_variants().iter().any(|w| w.name == v.name);
    if a.json {
        let variants: Vec<Value> = shown
            .iter()
            .map(|v| variant_json(v, is_bundled(v), v.name == default))
            .collect();
        return out(&serde_json::to_string(&json!({
            "rule_set": book.map(rule_set_json),
            "default": default,
            "variants": variants,
        }))?);
    }
    for v in shown {
        let elements: Vec<String> = v
            .elements
            .iter()
            .zip(&v.thresholds)
            .map(|(e, t)| match t {
                Some(t) => format!("{} (threshold {t})", e.name()),
                None => e.name().to_string(),
            })
            .collect();
        let multi = if v.agents > 0 {
            let others: Vec<&str> = v.others_elements().iter().map(Element::name).collect();
            format!(
                "; {} other planning agents (their elements {}, cooperation {})",
                v.agents,
                others.join(" > "),
                v.cooperation
            )
        } else {
            String::new()
        };
        let mark = if v.name == default { " (default)" } else { "" };
        out(&format!(
            "{}{mark}: {} = {}{multi} ({})",
            v.name,
            v.label,
            elements.join(" > "),
            v.file
        ))?;
    }
    Ok(())
}

/// What an element is: the reward it stands for.
fn kind(e: &Element) -> &'static str {
    match e {
        Element::CollisionAndBase => "collision+base",
        Element::Collision => "collision",
        Element::Rule(_) => "rule",
        Element::Base => "base",
    }
}

fn variant_json(v: &VariantDef, bundled: bool, default: bool) -> Value {
    let elements: Vec<Value> = v
        .elements
        .iter()
        .zip(&v.thresholds)
        .map(|(e, t)| json!({"name": e.name(), "kind": kind(e), "threshold": t}))
        .collect();
    json!({
        "name": v.name,
        "label": v.label,
        "elements": elements,
        "file": v.file,
        "bundled": bundled,
        "default": default,
        "agents": v.agents,
        "cooperation": v.cooperation,
        "others": v.others_elements().iter().map(Element::name).collect::<Vec<_>>(),
    })
}

fn rule_set_json(book: &RuleBook) -> Value {
    let rules: Vec<Value> = book
        .rules()
        .iter()
        .map(|r| json!({"name": r.name(), "weight": r.rule.weight(), "priority": r.priority}))
        .collect();
    json!({"name": book.name(), "rules": rules})
}
