//! The lint's findings against a brute-force enumeration of traces run through the reference
//! monitor of `common` (the naive semantics, with resets that keep the past): for Spot's
//! operators as before, and for the bounded and past operators, whose automata carry past
//! memory in their states (the states after a violation are analysed too).

mod common;

use common::{Sem, dfa_bit, reference_monitor, traces};
use rulesim_rules::lint::{FindingKind, lint};
use rulesim_rules::{CompileOptions, Dfa, Formula};

fn dfa(f: &str) -> Dfa {
    Dfa::compile(&Formula::parse(f).unwrap(), &CompileOptions::default()).unwrap()
}

fn kinds(f: &str) -> Vec<(FindingKind, Vec<String>)> {
    lint("r", &dfa(f))
        .into_iter()
        .map(|x| (x.kind, x.labels))
        .collect()
}

/// The findings by brute force over traces of up to `n` letters, with the monitor's
/// verdicts from the reference monitor (continuations of up to `horizon` letters decide a
/// violation).
fn brute(f: &str, n: usize, horizon: usize) -> Vec<(FindingKind, Vec<String>)> {
    let formula = Formula::parse(f).unwrap();
    let d = dfa(f);
    let atoms = d.atoms().to_vec();
    let letters = d.num_letters();
    let bit = dfa_bit(&d);
    let sem = Sem {
        bit: &bit,
        step_ns: 1,
    };
    let run = |t: &[u64]| reference_monitor(&sem, &formula, t, letters, horizon);
    let violates = |t: &[u64]| {
        let (v, ok) = run(t);
        v.iter().any(|&x| x) || !ok
    };
    let all: Vec<Vec<u64>> = (1..=n).flat_map(|k| traces(letters, k)).collect();
    let mut out = Vec::new();
    if all.iter().all(|t| violates(t)) {
        out.push((FindingKind::AlwaysViolated, vec![]));
    } else if all.iter().all(|t| !violates(t)) {
        out.push((FindingKind::NeverViolable, vec![]));
    }
    let upto: Vec<Vec<u64>> = (0..=n).flat_map(|k| traces(letters, k)).collect();
    for (i, a) in atoms.iter().enumerate() {
        let b = 1u64 << i;
        let name = a.to_string();
        // unused: flipping the atom anywhere never changes what the monitor says
        let unused = all.iter().all(|t| {
            let base = run(t);
            (0..t.len()).all(|j| {
                let mut u = t.clone();
                u[j] ^= b;
                run(&u) == base
            })
        });
        if unused {
            out.push((FindingKind::UnusedAtom, vec![name]));
            continue;
        }
        if a.placeholder.is_some() || out.first().is_some_and(|x| x.0 != FindingKind::UnusedAtom) {
            continue;
        }
        // postponable: after some prefix, the continuations keeping the atom false never
        // violate, while those making it true can end violated and can end well
        let post = upto.iter().any(|p| {
            let outcome = |c: &Vec<u64>| {
                let (v, ok) = run(&[p.clone(), c.clone()].concat());
                !v[p.len()..].iter().any(|&x| x) && ok
            };
            let conts = upto.iter().filter(|c| !(p.is_empty() && c.is_empty()));
            let (falses, trues): (Vec<&Vec<u64>>, Vec<&Vec<u64>>) =
                conts.partition(|c| c.iter().all(|l| l & b == 0));
            falses.iter().all(|c| outcome(c))
                && trues.iter().any(|c| !outcome(c))
                && trues.iter().any(|c| outcome(c))
        });
        if post {
            out.push((FindingKind::Postponable, vec![name]));
        }
    }
    out
}

#[test]
fn the_issues_examples_and_the_merge_rules() {
    assert_eq!(
        kinds("G(sd_front & !sd_front)")[0].0,
        FindingKind::AlwaysViolated
    );
    assert_eq!(
        kinds("G((merged_ego & !merged_ego) -> collide)")[0].0,
        FindingKind::NeverViolable
    );
    assert_eq!(kinds("G !collide"), vec![]);
    assert_eq!(kinds("G sd_front"), vec![]);
    let zipper = "G(((right#1 & behind#1 & near#1 & at_lane_end#1) & in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0))";
    assert_eq!(
        kinds(zipper),
        vec![(FindingKind::Postponable, vec!["merged_ego".to_string()])]
    );
    assert_eq!(
        kinds("G(a | !a) & G b"),
        vec![(FindingKind::UnusedAtom, vec!["a".to_string()])]
    );
}

#[test]
fn the_findings_agree_with_a_brute_force_enumeration_of_traces() {
    for f in [
        "G(m -> G !f#0)",
        "G(m -> f#0)",
        "G !m",
        "G m",
        "F m",
        "m U f#0",
        "G(m -> X f#0)",
        "false",
        "true",
        "G(m | !m)",
        "(m & !m) | G f#0",
        "G(f#0 -> F m)",
        "X[!] m",
        "m W f#0",
        "m R f#0",
        "m M f#0",
        "G(a -> (b U m))",
    ] {
        let d = dfa(f);
        let n = if d.num_atoms() > 2 { 3 } else { 4 };
        assert_eq!(kinds(f), brute(f, n, 3), "{f} ({} states)", d.num_states());
    }
}

#[test]
fn the_findings_with_bounded_and_past_operators_agree_with_the_brute_force() {
    for f in [
        "G(m -> O[0,1] f#0)",
        "G(m -> Y f#0)",
        "G(Z m -> f#0)",
        "G(f#0 S m)",
        "G(m -> H[0,1] f#0)",
        "G(m -> F[0,1] f#0)",
        "G(f#0 -> F[0,1] m)",
        "F[1,2] m",
        "G[0,1] m",
        "G(m -> X[1!] f#0)",
        "Y m | G !f#0",
        "G(O m -> f#0)",
        "(G !f#0) & (m -> O f#0)",
        "G(m -> !O[0,1](f#0 & Z !f#0))",
        "Y m",
        "H !m",
        "G(m -> (f#0 T m))",
        "O[1,1] m",
    ] {
        let d = dfa(f);
        assert!(d.has_memory() || !f.contains(['Y', 'Z', 'O', 'H', 'S', 'T']));
        assert_eq!(kinds(f), brute(f, 4, 3), "{f} ({} states)", d.num_states());
    }
}

#[test]
fn a_loophole_that_only_exists_after_a_violation_is_found() {
    // From the start `Y m` is false, so `Y m | G !f#0` is `G !f#0` there; after a violation the
    // monitor restarts with the past kept, and `Y m` (m at the violating step) excuses f#0:
    // the automaton reads m, although the language from the start does not depend on it.
    let f = "Y m | G !f#0";
    assert!(
        !kinds(f).contains(&(FindingKind::UnusedAtom, vec!["m".to_string()])),
        "{:?}",
        kinds(f)
    );
    let d = dfa(f);
    // the language from the start ignores m: flipping it never changes acceptance
    for t in traces(d.num_letters(), 3) {
        let m = 1 << d.atom_index("m", None).unwrap();
        for j in 0..t.len() {
            let mut u = t.clone();
            u[j] ^= m;
            assert_eq!(d.accepts(&t), d.accepts(&u));
        }
    }
}
