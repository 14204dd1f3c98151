//! Property tests: the compiled DFA against a direct recursive evaluation of the LTLf
//! semantics, minimality, dead states, the monitor against a restarting reference, the parser
//! round trip and instance bookkeeping.

use proptest::prelude::*;
use rulesim_rules::{CompileOptions, Dfa, Formula, Rule, RuleInstances};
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

/// A trace as one `u8` per step: bit i = ATOMS[i].
fn trace(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(0u8..8, 0..max)
}

/// Direct LTLf semantics at position `i` of a non-empty trace (Spot's `from_ltlf`).
fn eval(f: &Formula, t: &[u8], i: usize) -> bool {
    use Formula::*;
    let n = t.len();
    debug_assert!(i < n);
    match f {
        Const(b) => *b,
        Atom(a) => {
            let k = ATOMS.iter().position(|x| *x == a.name).unwrap();
            t[i] >> k & 1 == 1
        }
        Not(x) => !eval(x, t, i),
        And(x, y) => eval(x, t, i) && eval(y, t, i),
        Or(x, y) => eval(x, t, i) || eval(y, t, i),
        Xor(x, y) => eval(x, t, i) != eval(y, t, i),
        Implies(x, y) => !eval(x, t, i) || eval(y, t, i),
        Equiv(x, y) => eval(x, t, i) == eval(y, t, i),
        Next(x) => i + 1 == n || eval(x, t, i + 1),
        StrongNext(x) => i + 1 < n && eval(x, t, i + 1),
        Finally(x) => (i..n).any(|j| eval(x, t, j)),
        Globally(x) => (i..n).all(|j| eval(x, t, j)),
        Until(x, y) => (i..n).any(|j| eval(y, t, j) && (i..j).all(|k| eval(x, t, k))),
        Release(x, y) => (i..n).all(|j| eval(y, t, j) || (i..j).any(|k| eval(x, t, k))),
        WeakUntil(x, y) => {
            (i..n).any(|j| eval(y, t, j) && (i..j).all(|k| eval(x, t, k)))
                || (i..n).all(|j| eval(x, t, j))
        }
        StrongRelease(x, y) => {
            (i..n).any(|j| eval(x, t, j) && eval(y, t, j) && (i..j).all(|k| eval(y, t, k)))
        }
    }
}

/// DESIGN.md §4 end check of the formula itself (the empty trace), in negation normal form:
/// G W R and weak X hold, F U M strong X and (negated) atoms do not.
fn end_check(f: &Formula, neg: bool) -> bool {
    use Formula::*;
    let or = |x: bool, y: bool| x || y;
    let and = |x: bool, y: bool| x && y;
    match f {
        Const(b) => *b != neg,
        Atom(_) => false,
        Not(x) => end_check(x, !neg),
        And(x, y) => {
            let (l, r) = (end_check(x, neg), end_check(y, neg));
            if neg { or(l, r) } else { and(l, r) }
        }
        Or(x, y) => {
            let (l, r) = (end_check(x, neg), end_check(y, neg));
            if neg { and(l, r) } else { or(l, r) }
        }
        Implies(x, y) => {
            let (l, r) = (end_check(x, !neg), end_check(y, neg));
            if neg { and(l, r) } else { or(l, r) }
        }
        Equiv(x, y) | Xor(x, y) => {
            let equiv = matches!(f, Equiv(..)) != neg;
            let (px, nx) = (end_check(x, false), end_check(x, true));
            let (py, ny) = (end_check(y, false), end_check(y, true));
            if equiv {
                (px && py) || (nx && ny)
            } else {
                (px && ny) || (nx && py)
            }
        }
        Next(_) => !neg,
        StrongNext(_) => neg,
        Finally(_) | Until(..) | StrongRelease(..) => neg,
        Globally(_) | Release(..) | WeakUntil(..) => !neg,
    }
}

fn semantics(f: &Formula, t: &[u8]) -> bool {
    if t.is_empty() {
        end_check(f, false)
    } else {
        eval(f, t, 0)
    }
}

/// DFA letter of a trace step (DFA atoms are a sorted subset of ATOMS).
fn letter(d: &Dfa, step: u8) -> u64 {
    d.atoms()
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
    fn dead_states_match_the_semantics(f in formula(), u in trace(5)) {
        let d = compile(&f);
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
    fn display_round_trips(f in formula()) {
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
        And(x, y)
        | Or(x, y)
        | Xor(x, y)
        | Implies(x, y)
        | Equiv(x, y)
        | Until(x, y)
        | Release(x, y)
        | WeakUntil(x, y)
        | StrongRelease(x, y) => {
            let op = match f {
                And(..) => one(&["&", "&&", "/\\"]),
                Or(..) => one(&["|", "||", "\\/"]),
                Xor(..) => one(&["xor", "^"]),
                Implies(..) => one(&["->", "=>"]),
                Equiv(..) => one(&["<->", "<=>"]),
                Until(..) => "U",
                Release(..) => "R",
                WeakUntil(..) => "W",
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
    fn every_spelling_parses_to_the_same_formula(f in formula(), seed in any::<u64>()) {
        let mut s = seed;
        let mut pick = |n: usize| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) % n as u64) as usize
        };
        let text = spell(&f, &mut pick);
        prop_assert_eq!(Formula::parse(&text).unwrap(), f, "{}", text);
    }
}
