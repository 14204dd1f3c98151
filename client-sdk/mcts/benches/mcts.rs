//! Criterion benchmarks of the planner: one planning step (a whole search) at 200, 500 and
//! 1000 iterations on a dense merge with 15 vehicles, for the largest variant (Zip > SD), and
//! one model step (world prediction, labels and monitors) for the overhead share.
//! Goal: 1000 iterations with a 20-step horizon within 100 ms on one core.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use rulesim_mcts::search::Model;
use rulesim_mcts::{DriveModel, DriveState, MctsConfig, MctsPlanner, VariantDef, VariantSet};
use rulesim_schemas::{EgoAction, MacroAction, SourceText};
use rulesim_world::generation::dense_merge;
use rulesim_world::{Policy, RuleBook};

const MERGE_RULES: &str = include_str!("../../../scenarios/rules/merge.toml");

fn book() -> Arc<RuleBook> {
    Arc::new(RuleBook::load(&SourceText::new("merge.toml", MERGE_RULES)).unwrap())
}

fn planning_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("mcts_planning_step");
    g.sample_size(10);
    // a state 2 s into the merge, with the evaluators' history
    let mut e = dense_merge(15, 3).with_rules(book()).unwrap();
    for _ in 0..10 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
    }
    for iterations in [200u32, 500, 1000] {
        let cfg = MctsConfig {
            iterations,
            ..MctsConfig::default()
        };
        let mut p =
            MctsPlanner::new(cfg, v("sa-lex-zip-sd"), Some(book()), e.goal().clone()).unwrap();
        p.decide(e.world(), 1).unwrap();
        let mut seed = 0;
        g.bench_function(
            format!("sa-lex-zip-sd/{iterations}_iterations/15_vehicles"),
            |b| {
                b.iter(|| {
                    seed += 1;
                    black_box(p.decide(black_box(e.world()), seed).unwrap())
                })
            },
        );
    }
    g.finish();
}

fn model_step(c: &mut Criterion) {
    let e = dense_merge(15, 3).with_rules(book()).unwrap();
    let mut model = DriveModel::new(
        MctsConfig::default(),
        v("sa-lex-zip-sd"),
        Some(book()),
        e.goal().clone(),
    )
    .unwrap();
    let root = DriveState {
        world: e.world().clone(),
        monitors: Vec::new(),
    };
    c.bench_function("mcts_model_step/15_vehicles", |b| {
        b.iter_batched_ref(
            || root.clone(),
            |s| {
                let mut r = [0.0; rulesim_mcts::search::MAX_ELEMENTS];
                model.step(s, 6, &mut r)
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, planning_step, model_step);
criterion_main!(benches);

/// A bundled variant.
#[allow(dead_code)]
fn v(name: &str) -> &'static VariantDef {
    VariantSet::bundled().get(name).expect("a bundled variant")
}
