//! The search allocates nothing per iteration once its arena has grown: a counting global
//! allocator (this test binary's only test, so no other test allocates meanwhile) watches
//! whole searches of the SA-Lex (Zip > SD) planner on a dense merge after a warm-up, with
//! seeds the warm-up did not use (the trees, rollouts and predicted states all differ); then
//! the same for the multi-agent search with the three other agents nearest the ego planning in
//! the tree (`agents = 3`).

use std::alloc::System;
use std::path::Path;
use std::sync::Arc;

use rulesim_mcts::{
    DriveModel, JointSearch, MctsConfig, MctsPlanner, Search, VariantDef, VariantSet,
};
use rulesim_schemas::{EgoAction, MacroAction, SourceText};
use rulesim_world::generation::dense_merge;
use rulesim_world::{Policy, RuleBook};
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

#[test]
fn searches_allocate_nothing_per_iteration_in_steady_state() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/rules/merge.toml")).unwrap();
    let book = Arc::new(RuleBook::load(&SourceText::new("merge.toml", text)).unwrap());
    let iterations = 300;
    let cfg = MctsConfig {
        iterations,
        ..MctsConfig::default()
    };
    // a state 2 s into a 15-vehicle merge, with rule history (as `rulesim bench mcts`)
    let mut e = dense_merge(15, 3).with_rules(book.clone()).unwrap();
    for _ in 0..10 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
    }
    let variant = v("sa-lex-zip-sd");
    let mut p =
        MctsPlanner::new(cfg.clone(), variant, Some(book.clone()), e.goal().clone()).unwrap();
    p.decide(e.world(), 0).unwrap();
    let mut model = DriveModel::new(cfg, variant, Some(book), e.goal().clone()).unwrap();
    model.set_instances(p.model().instances().to_vec());
    let params = model.search_params();
    let state = p.search().node_state(0).clone();
    let mut search: Search<DriveModel> = Search::new();
    // warm-up: the arena and its states' buffers grow (four searches)
    for seed in 1..=4 {
        search.run(&mut model, &state, &params, seed);
    }
    // then four searches with other seeds (other trees, other rollouts) allocate nothing
    let region = Region::new(GLOBAL);
    let mut steps = 0;
    for seed in 101..=104 {
        search.run(&mut model, &state, &params, seed);
        steps += search.counts().steps;
    }
    let change = region.change();
    assert!(steps > 1000, "{steps} model steps");
    assert_eq!(
        (change.allocations, change.reallocations),
        (0, 0),
        "{} allocations and {} reallocations in {} iterations ({steps} model steps)",
        change.allocations,
        change.reallocations,
        4 * iterations
    );

    // the joint search of three other planning agents
    let text = "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"ma\"\nlabel = \"MA\"\n\
                elements = [\"collision\", \"zipper\", \"safe_distance\", \"base\"]\nagents = 3\n";
    let ma = rulesim_schemas::variant::parse_file(&SourceText::new("ma.toml", text))
        .unwrap()
        .remove(0);
    let cfg = MctsConfig {
        iterations,
        ..MctsConfig::default()
    };
    let mut p = MctsPlanner::new(cfg, &ma, Some(book_of(&root)), e.goal().clone()).unwrap();
    p.decide(e.world(), 0).unwrap();
    let (mut model, state) = p.joint_root().unwrap();
    assert_eq!(model.ids.len(), 4);
    let mut joint = JointSearch::new();
    for seed in 1..=4 {
        joint.run(&mut model, &state, &params, 0.0, seed);
    }
    let region = Region::new(GLOBAL);
    let mut steps = 0;
    for seed in 101..=104 {
        joint.run(&mut model, &state, &params, 0.0, seed);
        steps += joint.counts().steps;
    }
    let change = region.change();
    assert!(steps > 1000, "{steps} model steps");
    assert_eq!(
        (change.allocations, change.reallocations),
        (0, 0),
        "agents = 3: {} allocations and {} reallocations in {} iterations ({steps} model steps)",
        change.allocations,
        change.reallocations,
        4 * iterations
    );
}

fn book_of(root: &Path) -> Arc<RuleBook> {
    let text = std::fs::read_to_string(root.join("scenarios/rules/merge.toml")).unwrap();
    Arc::new(RuleBook::load(&SourceText::new("merge.toml", text)).unwrap())
}

/// A bundled variant.
#[allow(dead_code)]
fn v(name: &str) -> &'static VariantDef {
    VariantSet::bundled().get(name).expect("a bundled variant")
}
