//! Criterion benchmarks of the rule hot paths: compile time, monitor step, instantiation, the
//! offline evaluator; for Spot's operators and for the bounded, past and existential rules.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use rulesim_rules::{
    CompileOptions, Dfa, Evaluator, Formula, Monitor, Quantifier, Rule, RuleInstances, StepSize,
};
use std::hint::black_box;
use std::sync::Arc;

const ZIPPER: &str = "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)";
/// Five typical rule patterns over ten atoms.
const FIVE: &str = "G(a -> X b) & G(c -> F d) & (!e U f) & G(g -> (h W i)) & F j";
/// R_G1's shape (crmonitor's cut-in exception, 3 s back).
const R_G1: &str = "G((front#0 & same#0 & !O[0,3s](cut#0 & Z !cut#0)) -> safe#0)";
/// A bounded response, 3 s ahead.
const RESPONSE: &str = "G(a -> F[0,3s] b)";
/// R_G2's shape (an existential rule).
const R_G2: &str = "G(brakes -> (precedes#0 & (!safe#0 | !brakes_rel#0)))";

/// A recording's step (0.1 s: 3 s is 30 steps).
fn tenth() -> CompileOptions {
    CompileOptions::default().with_step(StepSize::from_seconds(0.1).unwrap())
}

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
    let t = tenth();
    for (name, f) in [
        ("compile R_G1 (O[0,3s] at 0.1 s)", R_G1),
        ("compile G(a -> F[0,3s] b) at 0.1 s", RESPONSE),
    ] {
        let f = Formula::parse(f).unwrap();
        c.bench_function(name, |b| {
            b.iter(|| Dfa::compile(black_box(&f), &t).unwrap())
        });
    }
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
    let steps = |c: &mut Criterion, name: &str, m: Monitor, letters: Vec<u64>| {
        c.bench_function(name, |b| {
            b.iter(|| {
                let mut s = m.initial_state();
                let mut p = 0.0;
                for &l in black_box(&letters) {
                    p += m.step(&mut s, l);
                }
                black_box((p, s))
            })
        });
    };
    steps(c, "monitor 1024 steps (zipper)", m, letters.clone());
    // the same loop over automata with past memory and bounded windows: still one lookup
    for (name, f) in [
        ("monitor 1024 steps (R_G1 at 0.1 s)", R_G1),
        ("monitor 1024 steps (G(a -> F[0,3s] b) at 0.1 s)", RESPONSE),
    ] {
        let rule = Rule::parse("r", f, -1.0, &tenth()).unwrap();
        let mask = rule.dfa().num_letters() - 1;
        let letters = letters.iter().map(|l| l & mask).collect();
        steps(c, name, rule.monitor().clone(), letters);
    }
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
    let exists = Rule::parse("R_G2", R_G2, -1.0, &o)
        .unwrap()
        .with_quantifier(Quantifier::Exists);
    let mut inst = RuleInstances::new(Arc::new(exists));
    inst.sync_agents(&agents);
    let valuation = |name: &str, agent: Option<u32>| -> Option<bool> {
        Some(match (name, agent) {
            ("brakes", None) => true,
            (_, Some(a)) => a % 7 == 0,
            _ => return None,
        })
    };
    c.bench_function(
        "step 20 existential instances (R_G2) from a valuation",
        |b| b.iter(|| black_box(inst.step(&valuation).unwrap())),
    );
}

fn evaluate(c: &mut Criterion) {
    let ev = Evaluator::new(&Formula::parse(R_G1).unwrap(), &tenth()).unwrap();
    let mask = (1u64 << ev.atoms().len()) - 1;
    let trace: Vec<u64> = (0..3000u64)
        .map(|i| ((i * 2654435761) >> 9) & mask)
        .collect();
    c.bench_function(
        "evaluate R_G1 offline over 3000 steps (5 min at 0.1 s)",
        |b| b.iter(|| black_box(ev.failures(black_box(&trace)))),
    );
}

criterion_group!(benches, compile, step, instantiate, evaluate);
criterion_main!(benches);
