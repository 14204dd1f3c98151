//! Property tests: the compiled DFA against the naive semantics (`common`), with Spot's
//! operators and with the bounded and past ones; minimality (of the language without past
//! operators, of the monitor with them); dead states; the monitor against a restarting
//! reference, with the past memory kept across resets; the offline evaluator against the
//! naive semantics at every position; the parser round trip; universal and existential
//! instance bookkeeping.

mod common;

use common::Sem;
use proptest::prelude::*;
use rulesim_rules::{
    CompileError, CompileOptions, Dfa, Evaluator, Formula, Interval, Quantifier, Rule,
    RuleInstances, Strength,
};
use std::sync::Arc;

const ATOMS: [&str; 3] = ["a", "b", "c"];

fn formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        8 => (0..ATOMS.len()).prop_map(|i| Formula::atom(ATOMS[i])),
        1 => any::<bool>().prop_map(Formula::Const),
    ];
    leaf.prop_recursive(5, 32, 2, |inner| {
        let b = |x: Formula| Box::new(x);
        prop_oneof![
            inner.clone().prop_map(move |x| Formula::Not(b(x))),
            inner.clone().prop_map(move |x| Formula::Next(b(x))),
            inner.clone().prop_map(move |x| Formula::StrongNext(b(x))),
            inner.clone().prop_map(move |x| Formula::Finally(b(x))),
            inner.clone().prop_map(move |x| Formula::Globally(b(x))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::And(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Or(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Xor(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Implies(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Equiv(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Until(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Release(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::WeakUntil(b(x), b(y))),
            (inner.clone(), inner).prop_map(move |(x, y)| Formula::StrongRelease(b(x), b(y))),
        ]
    })
}

fn atom_leaf() -> impl Strategy<Value = Formula> {
    prop_oneof![
        8 => (0..ATOMS.len()).prop_map(|i| Formula::atom(ATOMS[i])),
        1 => any::<bool>().prop_map(Formula::Const),
    ]
}

/// Intervals `[a,b]` with `a <= b <= 3`.
fn small_interval() -> impl Strategy<Value = Interval> {
    (0u32..=3, 0u32..=3).prop_map(|(a, b)| Interval::steps(a.min(b), a.max(b)))
}

fn strength() -> impl Strategy<Value = Strength> {
    prop_oneof![Just(Strength::Weak), Just(Strength::Strong)]
}

/// Pure past formulas: atoms, booleans and `Y Z O H S T`, bounded `O H`.
fn past_formula() -> impl Strategy<Value = Formula> {
    atom_leaf().prop_recursive(3, 12, 2, |inner| {
        let b = |x: Formula| Box::new(x);
        prop_oneof![
            inner.clone().prop_map(move |x| Formula::Not(b(x))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::And(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Or(b(x), b(y))),
            inner.clone().prop_map(move |x| Formula::Yesterday(b(x))),
            inner
                .clone()
                .prop_map(move |x| Formula::WeakYesterday(b(x))),
            inner.clone().prop_map(move |x| Formula::Once(None, b(x))),
            inner
                .clone()
                .prop_map(move |x| Formula::Historically(None, b(x))),
            (small_interval(), inner.clone()).prop_map(move |(i, x)| Formula::Once(Some(i), b(x))),
            (small_interval(), inner.clone())
                .prop_map(move |(i, x)| Formula::Historically(Some(i), b(x))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Since(b(x), b(y))),
            (inner.clone(), inner).prop_map(move |(x, y)| Formula::Trigger(b(x), b(y))),
        ]
    })
}

/// Formulas with every operator: Spot's, the bounded future ones (bounds up to 3) and past
/// sub-formulas.
fn rich_formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![6 => atom_leaf(), 3 => past_formula()];
    leaf.prop_recursive(4, 24, 2, |inner| {
        let b = |x: Formula| Box::new(x);
        prop_oneof![
            inner.clone().prop_map(move |x| Formula::Not(b(x))),
            inner.clone().prop_map(move |x| Formula::Next(b(x))),
            inner.clone().prop_map(move |x| Formula::StrongNext(b(x))),
            inner.clone().prop_map(move |x| Formula::Finally(b(x))),
            inner.clone().prop_map(move |x| Formula::Globally(b(x))),
            (small_interval(), strength(), inner.clone())
                .prop_map(move |(i, s, x)| Formula::FinallyIn(i, s, b(x))),
            (small_interval(), strength(), inner.clone())
                .prop_map(move |(i, s, x)| Formula::GloballyIn(i, s, b(x))),
            (0u32..=3, strength(), inner.clone()).prop_map(move |(n, s, x)| Formula::NextN(
                rulesim_rules::Bound::steps(n),
                s,
                b(x)
            )),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::And(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Or(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Implies(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Equiv(b(x), b(y))),
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| Formula::Until(b(x), b(y))),
            (inner.clone(), inner).prop_map(move |(x, y)| Formula::Release(b(x), b(y))),
        ]
    })
}

/// Formulas that surely have a past operator: a rich formula combined with a past one.
fn formula_with_past() -> impl Strategy<Value = Formula> {
    let b = |x: Formula| Box::new(x);
    let past_top = prop_oneof![
        past_formula().prop_map(move |x| Formula::Yesterday(b(x))),
        past_formula().prop_map(move |x| Formula::WeakYesterday(b(x))),
        (small_interval(), past_formula()).prop_map(move |(i, x)| Formula::Once(Some(i), b(x))),
        (small_interval(), past_formula())
            .prop_map(move |(i, x)| Formula::Historically(Some(i), b(x))),
        (past_formula(), past_formula()).prop_map(move |(x, y)| Formula::Since(b(x), b(y))),
    ];
    (rich_formula(), past_top, 0..4).prop_map(move |(f, p, k)| match k {
        0 => Formula::Globally(b(Formula::Implies(b(p), b(f)))),
        1 => Formula::Globally(b(Formula::Implies(b(f), b(p)))),
        2 => Formula::Or(b(f), b(p)),
        _ => Formula::And(b(p), b(f)),
    })
}

/// A trace as one `u8` per step: bit i = ATOMS[i].
fn trace(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(0u8..8, 0..max)
}

fn atoms_bit(a: &rulesim_rules::Atom) -> u32 {
    ATOMS.iter().position(|x| *x == a.name).unwrap() as u32
}

/// The naive semantics over traces of `u8` steps (bit i = ATOMS[i]).
const SEM: Sem<'static> = Sem {
    bit: &atoms_bit,
    step_ns: 1,
};

fn wide(t: &[u8]) -> Vec<u64> {
    t.iter().map(|&x| u64::from(x)).collect()
}

fn semantics(f: &Formula, t: &[u8]) -> bool {
    SEM.holds(f, &wide(t))
}

/// DFA letter of a trace step (DFA atoms are a sorted subset of ATOMS).
fn letter(d: &Dfa, step: u8) -> u64 {
    letter_over(d.atoms(), step)
}

/// The letter over `atoms` (a sorted subset of ATOMS) of a trace step.
fn letter_over(atoms: &[rulesim_rules::Atom], step: u8) -> u64 {
    atoms
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let k = ATOMS.iter().position(|x| *x == a.name).unwrap();
            ((step >> k & 1) as u64) << i
        })
        .sum()
}

fn compile(f: &Formula) -> Dfa {
    Dfa::compile(f, &CompileOptions::default()).unwrap()
}

/// The automaton of a formula with every operator, `None` when it exceeds the compiler's
/// resource limits (random nestings of bounded past windows can need thousands of states:
/// `O[3,3] H[3,3] a` remembers 6 steps); any other error fails the test.
fn compile_within_limits(f: &Formula) -> Option<Dfa> {
    match Dfa::compile(f, &CompileOptions::default()) {
        Ok(d) => Some(d),
        Err(CompileError::StateLimit { .. } | CompileError::TermLimit { .. }) => None,
        Err(e) => panic!("{f}: {e}"),
    }
}

/// Steps (as u8 over ATOMS) for every DFA letter.
fn steps_of_letters(d: &Dfa) -> Vec<u8> {
    (0..d.num_letters())
        .map(|l| {
            let mut s = 0u8;
            for (i, a) in d.atoms().iter().enumerate() {
                if l >> i & 1 == 1 {
                    s |= 1 << ATOMS.iter().position(|x| *x == a.name).unwrap();
                }
            }
            s
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn dfa_verdict_equals_direct_semantics(f in formula(), traces in prop::collection::vec(trace(7), 8)) {
        let d = compile(&f);
        for t in &traces {
            let word: Vec<u64> = t.iter().map(|&s| letter(&d, s)).collect();
            prop_assert_eq!(d.accepts(&word), semantics(&f, t), "formula {} trace {:?}", f, t);
        }
    }

    #[test]
    fn dfa_is_minimal_and_reachable(f in formula()) {
        let d = compile(&f);
        let n = d.num_states() as usize;
        let letters = d.num_letters();
        // reachable
        let mut seen = vec![false; n];
        seen[0] = true;
        let mut stack = vec![0u32];
        while let Some(q) = stack.pop() {
            for l in 0..letters {
                let t = d.step(q, l);
                if !seen[t as usize] { seen[t as usize] = true; stack.push(t); }
            }
        }
        prop_assert!(seen.iter().all(|&s| s), "unreachable state in {}", f);
        // pairwise distinguishable
        for p in 0..n as u32 {
            for q in p + 1..n as u32 {
                let mut visited = std::collections::BTreeSet::new();
                let mut todo = vec![(p, q)];
                let mut distinguished = false;
                while let Some((x, y)) = todo.pop() {
                    if !visited.insert((x, y)) { continue; }
                    if d.accepts_end(x) != d.accepts_end(y) { distinguished = true; break; }
                    for l in 0..letters { todo.push((d.step(x, l), d.step(y, l))); }
                }
                prop_assert!(distinguished, "states {} and {} equivalent in {}", p, q, f);
            }
        }
        prop_assert!(d.dead_states().len() <= 1);
        // safety = prefix-closed: no reachable non-dead rejecting state
        let prefix_closed = (0..n as u32).all(|q| d.is_dead(q) || d.accepts_end(q));
        prop_assert_eq!(d.is_safety(), prefix_closed);
    }

    #[test]
    fn dead_states_match_the_semantics(f in rich_formula(), u in trace(5)) {
        let d = compile_within_limits(&f);
        prop_assume!(d.is_some());
        let d = d.unwrap();
        let word: Vec<u64> = u.iter().map(|&s| letter(&d, s)).collect();
        let q = d.run(&word);
        let steps = steps_of_letters(&d);
        if d.is_dead(q) {
            // no extension of length <= 3 satisfies the formula (exhaustive)
            let mut frontier = vec![u.clone()];
            for _ in 0..=3 {
                let mut next = Vec::new();
                for w in &frontier {
                    prop_assert!(!semantics(&f, w), "{} is dead after {:?} but {:?} satisfies it", f, u, w);
                    for &s in &steps { let mut x = w.clone(); x.push(s); next.push(x); }
                }
                frontier = next;
            }
        } else {
            // a witness extension found in the DFA really satisfies the formula
            let n = d.num_states() as usize;
            let mut prev: Vec<Option<(u32, u64)>> = vec![None; n];
            let mut seen = vec![false; n];
            seen[q as usize] = true;
            let mut queue = std::collections::VecDeque::from([q]);
            let mut target = None;
            while let Some(x) = queue.pop_front() {
                if d.accepts_end(x) { target = Some(x); break; }
                for l in 0..d.num_letters() {
                    let y = d.step(x, l);
                    if !seen[y as usize] { seen[y as usize] = true; prev[y as usize] = Some((x, l)); queue.push_back(y); }
                }
            }
            let mut t = target.expect("non-dead state reaches acceptance");
            let mut ext = Vec::new();
            while t != q { let (x, l) = prev[t as usize].unwrap(); ext.push(steps[l as usize]); t = x; }
            ext.reverse();
            let mut w = u.clone();
            w.extend(ext);
            prop_assert!(semantics(&f, &w), "{} not dead after {:?}, but witness {:?} fails", f, u, w);
        }
    }

    #[test]
    fn monitor_equals_restarting_reference(f in formula(), t in trace(16), w in -5.0f64..-0.1) {
        let rule = Rule::new("r", f.clone(), w, &CompileOptions::default()).unwrap();
        let d = rule.dfa().clone();
        let mut state = rule.initial_state();
        let mut segment: Vec<u8> = Vec::new();
        let mut violations = 0;
        for &s in &t {
            let got = rule.step_letter(&mut state, letter(&d, s));
            segment.push(s);
            let seg_word: Vec<u64> = segment.iter().map(|&x| letter(&d, x)).collect();
            let expected = if d.is_dead(d.run(&seg_word)) {
                segment.clear();
                violations += 1;
                w
            } else { 0.0 };
            prop_assert_eq!(got, expected, "formula {} trace {:?}", f, t);
        }
        prop_assert_eq!(state.violations, violations);
        let expected_final = if semantics(&f, &segment) { 0.0 } else { w };
        prop_assert_eq!(rule.final_transit(&state), expected_final, "final, formula {}, remainder {:?}", f, segment);
    }

    #[test]
    fn display_round_trips(f in rich_formula()) {
        let text = f.to_string();
        prop_assert_eq!(Formula::parse(&text).unwrap(), f, "{}", text);
    }

    #[test]
    fn instances_track_agent_sets(sets in prop::collection::vec(prop::collection::btree_set(0u32..6, 0..5), 1..6)) {
        let rule = Arc::new(Rule::parse("r", "G(a#0 -> b#1)", -1.0, &CompileOptions::default()).unwrap());
        let mut inst = RuleInstances::new(rule);
        for (tick, set) in (1u32..).zip(sets) {
            let before: Vec<(Vec<u32>, u32)> = inst.instances().iter().map(|i| (i.tuple().to_vec(), i.state().q)).collect();
            let ids: Vec<u32> = set.iter().copied().collect();
            inst.sync_agents(&ids);
            let mut expected = Vec::new();
            for &x in &ids { for &y in &ids { if x != y { expected.push(vec![x, y]); } } }
            let got: Vec<Vec<u32>> = inst.instances().iter().map(|i| i.tuple().to_vec()).collect();
            prop_assert_eq!(&got, &expected);
            for i in inst.instances() {
                if let Some((_, q)) = before.iter().find(|(t, _)| t == i.tuple()) {
                    prop_assert_eq!(i.state().q, *q, "kept state");
                }
            }
            let v = move |_: &str, agent: Option<u32>| agent.map(|a| (a + tick).is_multiple_of(2));
            inst.step(&v).unwrap();
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn dfa_verdict_equals_direct_semantics_with_every_operator(
        f in rich_formula(),
        traces in prop::collection::vec(trace(8), 8),
    ) {
        let d = compile_within_limits(&f);
        prop_assume!(d.is_some());
        let d = d.unwrap();
        prop_assert_eq!(d.has_memory(), f.has_past());
        for t in &traces {
            let word: Vec<u64> = t.iter().map(|&s| letter(&d, s)).collect();
            prop_assert_eq!(d.accepts(&word), semantics(&f, t), "formula {} trace {:?}", f, t);
        }
    }

    #[test]
    fn evaluator_equals_direct_semantics_at_every_position(
        f in rich_formula(),
        traces in prop::collection::vec(trace(9), 6),
    ) {
        let ev = Evaluator::new(&f, &CompileOptions::default()).unwrap();
        for t in &traces {
            let word: Vec<u64> = t.iter().map(|&s| letter_over(ev.atoms(), s)).collect();
            let truth = ev.truth(&word);
            prop_assert_eq!(truth.len(), t.len());
            for (i, &v) in truth.iter().enumerate() {
                prop_assert_eq!(v, SEM.eval(&f, &wide(t), i), "formula {} trace {:?} at {}", f, t, i);
            }
            prop_assert_eq!(ev.holds(&word), semantics(&f, t), "formula {} trace {:?}", f, t);
        }
    }

    /// The monitor with past memory: after a violation the future obligations restart but the
    /// past is kept. Every step's verdict is checked against the naive semantics read from the
    /// segment's start with the whole trace as its past: a violation has no continuation of
    /// up to 2 letters satisfying the formula; a step without one has a continuation (found
    /// in the automaton) that does; the final transit pays iff the last segment fails.
    #[test]
    fn monitor_keeps_the_past_across_resets(
        f in prop_oneof![rich_formula(), formula_with_past()],
        t in trace(12),
    ) {
        let d = compile_within_limits(&f);
        prop_assume!(d.is_some());
        let rule = Rule::from_dfa("r", f.clone(), -1.0, Arc::new(d.unwrap())).unwrap();
        let d = rule.dfa().clone();
        let steps = steps_of_letters(&d);
        let exts: Vec<Vec<u8>> = (0..=2).flat_map(|k| common::traces(steps.len() as u64, k))
            .map(|w| w.iter().map(|&l| steps[l as usize]).collect())
            .collect();
        let mut state = rule.initial_state();
        let mut s = 0;
        for (i, &x) in t.iter().enumerate() {
            let v = rule.monitor().step_violation(&mut state, letter(&d, x));
            let upto = &t[..=i];
            if v == 1 {
                for w in &exts {
                    let u = wide(&[upto, &w[..]].concat());
                    prop_assert!(!SEM.eval(&f, &u, s),
                        "{} violated at {} (segment from {}) of {:?}, but {:?} continues it", f, i, s, t, w);
                }
                s = i + 1;
            } else {
                let w = witness(&d, state.q, &steps);
                prop_assert!(w.is_some(), "{}: no violation at {} of {:?} but a dead state", f, i, t);
                let u = wide(&[upto, &w.unwrap()[..]].concat());
                prop_assert!(SEM.eval(&f, &u, s),
                    "{}: no violation at {} (segment from {}) of {:?}, but the witness fails", f, i, s, t);
            }
        }
        let ok = SEM.holds_from(&f, &wide(&t), s);
        prop_assert_eq!(rule.final_transit(&state), if ok { 0.0 } else { -1.0 },
            "final, formula {}, trace {:?}, last segment from {}", f, t, s);
    }

    /// The automaton of a formula with past operators is minimal for the monitor: any two
    /// states the monitor can rest in are told apart by some continuation's violations or
    /// final transit, and every dead state is a marker the monitor restarts from.
    #[test]
    fn monitor_automaton_is_minimal(f in formula_with_past()) {
        let d = compile_within_limits(&f);
        prop_assume!(d.is_some());
        let d = d.unwrap();
        prop_assert!(d.has_memory());
        let mstep = |q: u32, l: u64| {
            let t = d.step(q, l);
            if d.is_dead(t) { (d.reset_target(t), true) } else { (t, false) }
        };
        let mut resting = std::collections::BTreeSet::from([0u32]);
        let mut todo = vec![0u32];
        while let Some(q) = todo.pop() {
            for l in 0..d.num_letters() {
                let (t, _) = mstep(q, l);
                if resting.insert(t) { todo.push(t); }
            }
        }
        let resting: Vec<u32> = resting.into_iter().collect();
        for (i, &p) in resting.iter().enumerate() {
            for &q in &resting[i + 1..] {
                let mut seen = std::collections::BTreeSet::new();
                let mut todo = vec![(p, q)];
                let mut told = false;
                while let Some((x, y)) = todo.pop() {
                    if !seen.insert((x, y)) { continue; }
                    if d.accepts_end(x) != d.accepts_end(y) { told = true; break; }
                    for l in 0..d.num_letters() {
                        let ((tx, vx), (ty, vy)) = (mstep(x, l), mstep(y, l));
                        if vx != vy { told = true; break; }
                        todo.push((tx, ty));
                    }
                    if told { break; }
                }
                prop_assert!(told, "states {} and {} behave alike in {}", p, q, f);
            }
        }
        // every state is resting or a dead marker (a sink restarting at a resting state)
        for q in 0..d.num_states() {
            if resting.contains(&q) { continue; }
            prop_assert!(d.is_dead(q), "{}: state {} is neither resting nor dead", f, q);
            prop_assert!((0..d.num_letters()).all(|l| d.step(q, l) == q));
            prop_assert!(resting.contains(&d.reset_target(q)));
        }
    }

    /// Existential rules: a step violates when every instance does (the absent agent when
    /// there is none), one penalty per step, against universal instances of the same rule and
    /// a plain monitor of the absent agent's letters, over changing agent sets.
    #[test]
    fn exists_rules_violate_when_every_instance_does(
        f in rich_formula(),
        sets in prop::collection::vec(prop::collection::btree_set(0u32..4, 0..4), 1..8),
        seed in any::<u64>(),
    ) {
        // a rule over the ego's a and the other agent's b#0, c#0
        let g = with_placeholders(&f);
        prop_assume!(g.placeholders() == 1);
        let d = compile_within_limits(&g);
        prop_assume!(d.is_some());
        let d = Arc::new(d.unwrap());
        let forall = Arc::new(Rule::from_dfa("r", g.clone(), -2.0, d.clone()).unwrap());
        let exists = Arc::new(Rule::from_dfa("r", g, -2.0, d).unwrap().with_quantifier(Quantifier::Exists));
        let mut all = RuleInstances::new(forall.clone());
        let mut some = RuleInstances::new(exists);
        prop_assert_eq!(some.quantifier(), Quantifier::Exists);
        let mut absent = forall.initial_state();
        let mut x = seed;
        let mut counted = 0u64;
        for set in sets {
            let ids: Vec<u32> = set.into_iter().collect();
            all.sync_agents(&ids);
            some.sync_agents(&ids);
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let bits = x >> 20;
            let v = move |name: &str, agent: Option<u32>| -> Option<bool> {
                let k = match (name, agent) {
                    ("a", None) => 0,
                    ("b", Some(id)) => 1 + 2 * id,
                    ("c", Some(id)) => 2 + 2 * id,
                    _ => return None,
                };
                Some(bits >> k & 1 == 1)
            };
            all.step(&v).unwrap();
            let pen = some.step(&v).unwrap();
            let a = forall.absent_letter(&v).unwrap();
            let absent_v = forall.monitor().step_violation(&mut absent, a) == 1;
            let n = all.len();
            let hits = all.instances().iter().filter(|i| i.last_penalty() != 0.0).count();
            let want = if n == 0 { absent_v } else { hits == n };
            prop_assert_eq!(pen, if want { -2.0 } else { 0.0 });
            prop_assert_eq!(some.last_violations(), u32::from(want));
            counted += u64::from(want);
            prop_assert_eq!(some.total_violations(), counted);
            prop_assert_eq!(some.states().len(), some.len() + 1);
        }
        let failing = all.instances().iter().filter(|i| forall.final_transit(&i.state()) != 0.0).count();
        let want = if all.is_empty() { forall.final_transit(&absent) != 0.0 } else { failing == all.len() };
        prop_assert_eq!(some.final_transit(), if want { -2.0 } else { 0.0 });
    }
}

/// The formula with `b` and `c` read from the instance's agent (`b#0`, `c#0`).
fn with_placeholders(f: &Formula) -> Formula {
    let text = f.to_string();
    let mut out = String::new();
    let chars: Vec<char> = text.chars().collect();
    for (i, &ch) in chars.iter().enumerate() {
        out.push(ch);
        let word = |j: usize| {
            chars
                .get(j)
                .is_some_and(|c| c.is_ascii_lowercase() || *c == '_')
        };
        if (ch == 'b' || ch == 'c') && !word(i + 1) && (i == 0 || !word(i - 1)) {
            out.push_str("#0");
        }
    }
    Formula::parse(&out).unwrap()
}

/// A shortest continuation from `q` to an accepting state, as steps.
fn witness(d: &Dfa, q: u32, steps: &[u8]) -> Option<Vec<u8>> {
    let n = d.num_states() as usize;
    let mut prev: Vec<Option<(u32, u64)>> = vec![None; n];
    let mut seen = vec![false; n];
    seen[q as usize] = true;
    let mut queue = std::collections::VecDeque::from([q]);
    while let Some(x) = queue.pop_front() {
        if d.accepts_end(x) {
            let mut t = x;
            let mut ext = Vec::new();
            while t != q {
                let (p, l) = prev[t as usize].unwrap();
                ext.push(steps[l as usize]);
                t = p;
            }
            ext.reverse();
            return Some(ext);
        }
        for l in 0..d.num_letters() {
            let y = d.step(x, l);
            if !seen[y as usize] {
                seen[y as usize] = true;
                prev[y as usize] = Some((x, l));
                queue.push_back(y);
            }
        }
    }
    None
}

/// Prints `f` fully parenthesised with a random spelling for every operator.
fn spell(f: &Formula, pick: &mut impl FnMut(usize) -> usize) -> String {
    use Formula::*;
    let mut one = |opts: &[&'static str]| opts[pick(opts.len())];
    match f {
        Const(true) => one(&["true", "1"]).to_string(),
        Const(false) => one(&["false", "0"]).to_string(),
        Atom(a) => a.to_string(),
        Not(x) => format!("{}({})", one(&["!", "~", "! "]), spell(x, pick)),
        Next(x) => format!("{}({})", one(&["X", "X "]), spell(x, pick)),
        StrongNext(x) => format!("X[!]({})", spell(x, pick)),
        Finally(x) => format!("{}({})", one(&["F", "<>", "F "]), spell(x, pick)),
        Globally(x) => format!("{}({})", one(&["G", "[]", "G "]), spell(x, pick)),
        FinallyIn(i, st, x) | GloballyIn(i, st, x) => {
            let (a, b) = (i.lo, i.hi);
            let op = if matches!(f, FinallyIn(..)) { "F" } else { "G" };
            // the rtamt form where it means the same, else Spot's
            let comma = (op == "F") == (*st == Strength::Strong);
            let bang = if *st == Strength::Strong { "!" } else { "" };
            let br = if comma && one(&["comma", "dots"]) == "comma" {
                format!("[{a}, {b}]")
            } else {
                format!("[{a}..{b}{bang}]")
            };
            format!("{op}{}{br}({})", one(&["", " "]), spell(x, pick))
        }
        NextN(k, st, x) => {
            let bang = if *st == Strength::Strong { "!" } else { "" };
            format!("X[{k}{bang}]({})", spell(x, pick))
        }
        Yesterday(x) => format!("{}({})", one(&["Y", "Y "]), spell(x, pick)),
        WeakYesterday(x) => format!("{}({})", one(&["Z", "Z "]), spell(x, pick)),
        Once(None, x) => format!("O({})", spell(x, pick)),
        Historically(None, x) => format!("H({})", spell(x, pick)),
        Once(Some(i), x) => format!("O[{} ,{}]({})", i.lo, i.hi, spell(x, pick)),
        Historically(Some(i), x) => format!("H[ {},{} ]({})", i.lo, i.hi, spell(x, pick)),
        And(x, y)
        | Or(x, y)
        | Xor(x, y)
        | Implies(x, y)
        | Equiv(x, y)
        | Until(x, y)
        | Release(x, y)
        | WeakUntil(x, y)
        | StrongRelease(x, y)
        | Since(x, y)
        | Trigger(x, y) => {
            let op = match f {
                And(..) => one(&["&", "&&", "/\\"]),
                Or(..) => one(&["|", "||", "\\/"]),
                Xor(..) => one(&["xor", "^"]),
                Implies(..) => one(&["->", "=>"]),
                Equiv(..) => one(&["<->", "<=>"]),
                Until(..) => "U",
                Release(..) => "R",
                WeakUntil(..) => "W",
                Since(..) => "S",
                Trigger(..) => "T",
                _ => "M",
            };
            let l = spell(x, pick);
            let r = spell(y, pick);
            format!("({l}){op}({r})")
        }
    }
}

proptest! {
    #[test]
    fn every_spelling_parses_to_the_same_formula(f in rich_formula(), seed in any::<u64>()) {
        let mut s = seed;
        let mut pick = |n: usize| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) % n as u64) as usize
        };
        let text = spell(&f, &mut pick);
        prop_assert_eq!(Formula::parse(&text).unwrap(), f, "{}", text);
    }
}

/// The resource limits are rare for the generated formulas: the properties above skip at most
/// a few in a hundred of them, so they test what they say.
#[test]
#[allow(clippy::print_stderr)]
fn few_generated_formulas_exceed_the_limits() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(proptest::test_runner::RngAlgorithm::ChaCha),
    );
    let (mut over, mut total) = (0, 0);
    for strategy in [rich_formula().boxed(), formula_with_past().boxed()] {
        for _ in 0..500 {
            let f = strategy.new_tree(&mut runner).unwrap().current();
            total += 1;
            if compile_within_limits(&f).is_none() {
                over += 1;
            }
        }
    }
    eprintln!("{over} of {total} generated formulas exceed the limits");
    assert!(
        over * 50 <= total,
        "{over} of {total} formulas exceed the limits"
    );
}
