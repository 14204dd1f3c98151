//! Criterion benchmarks of the rule hot paths: compile time, monitor step, instantiation.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use rulesim_rules::{CompileOptions, Dfa, Formula, Rule, RuleInstances};
use std::hint::black_box;
use std::sync::Arc;

const ZIPPER: &str = "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)";
/// Five typical rule patterns over ten atoms.
const FIVE: &str = "G(a -> X b) & G(c -> F d) & (!e U f) & G(g -> (h W i)) & F j";

fn compile(c: &mut Criterion) {
    let o = CompileOptions::default();
    let zipper = Formula::parse(ZIPPER).unwrap();
    c.bench_function("compile zipper", |b| {
        b.iter(|| Dfa::compile(black_box(&zipper), &o).unwrap())
    });
    let five = Formula::parse(FIVE).unwrap();
    c.bench_function("compile 5 conjuncts / 10 atoms", |b| {
        b.iter(|| Dfa::compile(black_box(&five), &o).unwrap())
    });
}

fn step(c: &mut Criterion) {
    let rule = Rule::parse("zip", ZIPPER, -1.0, &CompileOptions::default()).unwrap();
    let m = rule.monitor().clone();
    let mut s = m.initial_state();
    let mut l = 0u64;
    c.bench_function("monitor step (zipper)", |b| {
        b.iter(|| {
            l = (l + 3) & 7;
            black_box(m.step(&mut s, black_box(l)))
        })
    });
    let letters: Vec<u64> = (0..1024u64).map(|i| ((i * 2654435761) >> 7) & 7).collect();
    c.bench_function("monitor 1024 steps (zipper)", |b| {
        b.iter(|| {
            let mut s = m.initial_state();
            let mut p = 0.0;
            for &l in black_box(&letters) {
                p += m.step(&mut s, l);
            }
            black_box((p, s))
        })
    });
}

fn instantiate(c: &mut Criterion) {
    let o = CompileOptions::default();
    let zipper = Arc::new(Rule::parse("zip", ZIPPER, -1.0, &o).unwrap());
    let pair = Arc::new(Rule::parse("pair", "G(a#0 & b#1 -> X !c#0)", -1.0, &o).unwrap());
    let agents: Vec<u32> = (1..=20).collect();
    c.bench_function("instantiate zipper for 20 agents", |b| {
        b.iter(|| {
            let mut inst = RuleInstances::new(zipper.clone());
            inst.sync_agents(black_box(&agents));
            black_box(inst.len())
        })
    });
    c.bench_function("instantiate 2-placeholder rule for 20 agents (380)", |b| {
        b.iter(|| {
            let mut inst = RuleInstances::new(pair.clone());
            inst.sync_agents(black_box(&agents));
            black_box(inst.len())
        })
    });
    let mut inst = RuleInstances::new(zipper.clone());
    inst.sync_agents(&agents);
    let valuation = |name: &str, agent: Option<u32>| -> Option<bool> {
        Some(match (name, agent) {
            ("merged_ego", None) => false,
            (_, Some(a)) => a % 3 == 0,
            _ => return None,
        })
    };
    c.bench_function("step 20 zipper instances from a valuation", |b| {
        b.iter(|| black_box(inst.step(&valuation).unwrap()))
    });
}

criterion_group!(benches, compile, step, instantiate);
criterion_main!(benches);
