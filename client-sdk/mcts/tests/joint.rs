//! The multi-agent search in the driving model: a dense merge, the zipper-aware variant with
//! the three other agents nearest the ego planning in the tree (`agents = 3`), against the
//! single-agent search of the same variant.

use std::path::Path;
use std::sync::Arc;

use rulesim_mcts::{MctsConfig, MctsPlanner, VariantDef, VariantSet};
use rulesim_schemas::variant::parse_file;
use rulesim_schemas::{EgoAction, MacroAction, SourceText};
use rulesim_world::generation::dense_merge;
use rulesim_world::{Episode, Policy, RuleBook};

fn book() -> Arc<RuleBook> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/rules/merge.toml")).unwrap();
    Arc::new(RuleBook::load(&SourceText::new("merge.toml", text)).unwrap())
}

/// `sa-lex-zip-sd` with `agents` other planning agents and a cooperation factor (written only
/// with agents: a single-agent variant refuses it).
fn multi(agents: u32, cooperation: f64) -> VariantDef {
    let coop = if agents > 0 {
        format!("cooperation = {cooperation}\n")
    } else {
        String::new()
    };
    let text = format!(
        "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"ma\"\nlabel = \"MA\"\n\
         elements = [\"collision\", \"zipper\", \"safe_distance\", \"base\"]\nagents = {agents}\n{coop}"
    );
    parse_file(&SourceText::new("ma.toml", text))
        .unwrap()
        .remove(0)
}

fn single() -> VariantDef {
    VariantSet::bundled().get("sa-lex-zip-sd").unwrap().clone()
}

/// A 15-vehicle merge 2 s in, with the evaluators' history.
fn merge() -> Episode {
    let mut e = dense_merge(15, 3).with_rules(book()).unwrap();
    for _ in 0..10 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
    }
    e
}

/// The planner's decisions over `n` ticks of an episode it drives.
fn drive(variant: &VariantDef, iterations: u32, n: usize) -> Vec<EgoAction> {
    let mut e = merge();
    let cfg = MctsConfig {
        iterations,
        ..MctsConfig::default()
    };
    let mut p = MctsPlanner::new(cfg, variant, Some(book()), e.goal().clone()).unwrap();
    let mut out = Vec::new();
    for t in 0..n {
        let a = p.decide(e.world(), t as u64).unwrap();
        out.push(a);
        if e.step(&a).is_err() {
            break;
        }
    }
    out
}

#[test]
fn three_planning_agents_decide_deterministically_and_unlike_the_single_agent_search() {
    let one = drive(&single(), 200, 25);
    let three = drive(&multi(3, 0.0), 200, 25);
    assert_eq!(
        three,
        drive(&multi(3, 0.0), 200, 25),
        "same seed, same decisions"
    );
    assert_ne!(
        one, three,
        "the others' planning changes the ego's decisions"
    );
    // cooperation changes them again
    assert_ne!(three, drive(&multi(3, 0.5), 200, 25));
}

#[test]
fn agents_zero_is_the_single_agent_search_bit_for_bit() {
    assert_eq!(drive(&multi(0, 0.0), 200, 25), drive(&single(), 200, 25));
}

#[test]
fn the_joint_tree_holds_every_agents_choices_and_the_others_monitors() {
    let e = merge();
    let cfg = MctsConfig {
        iterations: 300,
        ..MctsConfig::default()
    };
    let mut p = MctsPlanner::new(cfg, &multi(3, 0.0), Some(book()), e.goal().clone()).unwrap();
    p.decide(e.world(), 5).unwrap();
    let (model, root) = p.joint_root().expect("a joint search ran");
    // the ego and the three others nearest it, in distance order
    let w = e.world();
    let nearest: Vec<_> = w
        .nearest_others(3)
        .into_iter()
        .map(|i| w.vehicles()[i].id)
        .collect();
    assert_eq!(model.ids[0], w.ego().id);
    assert_eq!(&model.ids[1..], &nearest[..]);
    // each other agent monitors the variant's rules from its own perspective: the zipper
    // rule over ordered pairs of the agents other than itself (the ego among them), safe
    // distance and collision once
    let n = w.vehicles().len();
    for i in 1..4 {
        let instances = model.models[i].instances();
        let zipper = instances.iter().filter(|x| x.tuple.len() == 2).count();
        assert_eq!(zipper, (n - 1) * (n - 2), "agent {i}");
        assert!(
            instances
                .iter()
                .any(|x| x.tuple.contains(&w.ego().id.get())),
            "the ego is one of agent {i}'s others"
        );
        assert!(
            instances
                .iter()
                .all(|x| !x.tuple.contains(&model.ids[i].get())),
            "agent {i} is not its own other"
        );
        assert_eq!(root.monitors[i].len(), instances.len());
    }
    // at the root every agent tried each of its 7 actions, so joint actions vary in every
    // agent's place
    let joints = p.joint_search().unwrap().root_joint_actions(4);
    assert!(joints.len() >= 7, "{} joint actions", joints.len());
    for agent in 0..4 {
        let distinct: std::collections::BTreeSet<usize> = joints.iter().map(|j| j[agent]).collect();
        assert_eq!(distinct.len(), 7, "agent {agent}: {distinct:?}");
    }
}

#[test]
fn multi_agent_variants_refuse_root_parallel_threads() {
    let e = merge();
    let cfg = MctsConfig {
        threads: 2,
        ..MctsConfig::default()
    };
    let err = MctsPlanner::new(cfg, &multi(2, 0.0), Some(book()), e.goal().clone())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("runs one tree, not 2 threads"), "{err}");
}
