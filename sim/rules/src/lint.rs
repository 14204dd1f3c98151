//! What a rule's automaton says about the rule before any scenario runs: rules that every
//! trace violates or none can, ego labels whose obligation a planner can dodge by never making
//! them true (the loophole of the reference zipper rule: never merge), and atoms the automaton
//! never reads.
//!
//! All findings follow from the minimal DFA and the monitor's semantics (DESIGN.md §4): a
//! trace violates the rule iff it does not satisfy the formula (a dead state on the way, or a
//! rejected end). The analysis enumerates letters, so it is meant for rules of a few atoms
//! (each atom doubles the work; [`MAX_LINT_ATOMS`]).

use std::collections::BTreeSet;

use crate::Dfa;

/// Rules with more atoms are not analysed (2^n letters per state).
pub const MAX_LINT_ATOMS: u32 = 16;

/// The kind of a finding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum FindingKind {
    /// Every trace violates the rule.
    AlwaysViolated,
    /// No trace violates the rule.
    NeverViolable,
    /// An ego label carries an obligation a planner discharges by never making it true.
    Postponable,
    /// An atom of the formula that the automaton never reads.
    UnusedAtom,
    /// Too many atoms to analyse.
    NotAnalysed,
}

impl FindingKind {
    /// The kind's name in reports: `always_violated`, `never_violable`, `postponable`,
    /// `unused_atom`, `not_analysed`.
    pub fn name(self) -> &'static str {
        match self {
            FindingKind::AlwaysViolated => "always_violated",
            FindingKind::NeverViolable => "never_violable",
            FindingKind::Postponable => "postponable",
            FindingKind::UnusedAtom => "unused_atom",
            FindingKind::NotAnalysed => "not_analysed",
        }
    }
}

/// One finding about a rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finding {
    /// What was found.
    pub kind: FindingKind,
    /// The labels (atoms, as written) it is about.
    pub labels: Vec<String>,
    /// For people.
    pub message: String,
}

/// The findings of one rule's automaton (`rule`: its name, for the messages).
pub fn lint(rule: &str, dfa: &Dfa) -> Vec<Finding> {
    if dfa.num_atoms() > MAX_LINT_ATOMS {
        return vec![Finding {
            kind: FindingKind::NotAnalysed,
            labels: Vec::new(),
            message: format!(
                "{rule}: {} atoms, more than the {MAX_LINT_ATOMS} the lint enumerates",
                dfa.num_atoms()
            ),
        }];
    }
    let all = |_: u64| true;
    let after_one = reach(dfa, &[dfa.initial()], &all, false);
    let ok = |q: u32| dfa.accepts_end(q) && !dfa.is_dead(q);
    let mut out = Vec::new();
    if after_one.iter().all(|&q| !dfa.accepts_end(q)) {
        out.push(Finding {
            kind: FindingKind::AlwaysViolated,
            labels: Vec::new(),
            message: format!("{rule}: every trace violates it (the formula is unsatisfiable)"),
        });
    } else if after_one.iter().all(|&q| ok(q)) {
        out.push(Finding {
            kind: FindingKind::NeverViolable,
            labels: Vec::new(),
            message: format!(
                "{rule}: no trace violates it (the formula is valid): it constrains nothing"
            ),
        });
    }
    let name = |i: usize| {
        let a = &dfa.atoms()[i];
        match a.placeholder {
            Some(k) => format!("{}#{k}", a.name),
            None => a.name.clone(),
        }
    };
    let starts: BTreeSet<u32> = after_one.iter().copied().chain([dfa.initial()]).collect();
    for i in 0..dfa.num_atoms() as usize {
        let bit = 1u64 << i;
        if !read(dfa, &starts, bit) {
            out.push(Finding {
                kind: FindingKind::UnusedAtom,
                labels: vec![name(i)],
                message: format!(
                    "{rule}: the automaton never reads {}: the formula does not depend on it",
                    name(i)
                ),
            });
            continue;
        }
        if dfa.atoms()[i].placeholder.is_some()
            || !out.is_empty() && out[0].kind != FindingKind::UnusedAtom
        {
            continue;
        }
        if starts
            .iter()
            .any(|&q| postponable_at(dfa, q, bit, after_one.contains(&q)))
        {
            let l = name(i);
            out.push(Finding {
                kind: FindingKind::Postponable,
                labels: vec![l.clone()],
                message: format!(
                    "{rule}: keeping {l} false never violates it (from a reachable state), while \
                     making {l} true can: a planner discharges the rule by never making {l} true. \
                     If {l} must eventually happen (a merge before the lane ends), the rule needs \
                     a liveness part (F {l}) or a bound"
                ),
            });
        }
    }
    out
}

/// From `q` (reached by at least one letter when `reached`): every continuation keeping the
/// atom `bit` false is never violated, and continuations making it true can end violated and
/// can end well.
fn postponable_at(dfa: &Dfa, q: u32, bit: u64, reached: bool) -> bool {
    if dfa.is_dead(q) || (reached && !dfa.accepts_end(q)) {
        return false;
    }
    let ok = |s: u32| dfa.accepts_end(s) && !dfa.is_dead(s);
    let keeps_false = |l: u64| l & bit == 0;
    if !reach(dfa, &[q], &keeps_false, false).iter().all(|&s| ok(s)) {
        return false;
    }
    // the states after a continuation with the atom true at least once
    let before: Vec<u32> = reach(dfa, &[q], &|_| true, true).into_iter().collect();
    let mut first = BTreeSet::new();
    for &s in &before {
        for l in 0..dfa.num_letters() {
            if l & bit != 0 {
                first.insert(dfa.step(s, l));
            }
        }
    }
    let first: Vec<u32> = first.into_iter().collect();
    let after = reach(dfa, &first, &|_| true, true);
    after.iter().any(|&s| !ok(s)) && after.iter().any(|&s| ok(s))
}

/// The states reached from `from` by at least one letter `keep` admits (with `with_start`:
/// also `from` themselves).
fn reach(dfa: &Dfa, from: &[u32], keep: &dyn Fn(u64) -> bool, with_start: bool) -> BTreeSet<u32> {
    let mut seen = BTreeSet::new();
    let mut todo: Vec<u32> = Vec::new();
    for &q in from {
        if with_start && seen.insert(q) {
            todo.push(q);
        }
        for l in (0..dfa.num_letters()).filter(|&l| keep(l)) {
            let s = dfa.step(q, l);
            if seen.insert(s) {
                todo.push(s);
            }
        }
    }
    while let Some(q) = todo.pop() {
        for l in (0..dfa.num_letters()).filter(|&l| keep(l)) {
            let s = dfa.step(q, l);
            if seen.insert(s) {
                todo.push(s);
            }
        }
    }
    seen
}

/// Whether the automaton reads the atom `bit` in a reachable state: some letter's successor
/// changes when the bit flips.
fn read(dfa: &Dfa, reachable: &BTreeSet<u32>, bit: u64) -> bool {
    reachable
        .iter()
        .any(|&q| (0..dfa.num_letters()).any(|l| dfa.step(q, l) != dfa.step(q, l ^ bit)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CompileOptions, Formula};

    fn dfa(f: &str) -> Dfa {
        Dfa::compile(&Formula::parse(f).unwrap(), &CompileOptions::default()).unwrap()
    }

    fn kinds(f: &str) -> Vec<(FindingKind, Vec<String>)> {
        lint("r", &dfa(f))
            .into_iter()
            .map(|x| (x.kind, x.labels))
            .collect()
    }

    /// A direct finite-trace evaluator (no automaton): the oracle.
    fn sat(f: &Formula, t: &[u64], atoms: &[crate::Atom], i: usize) -> bool {
        use Formula::*;
        let last = t.len() - 1;
        match f {
            Const(b) => *b,
            Atom(a) => {
                let k = atoms.iter().position(|x| x == a).unwrap();
                t[i] >> k & 1 == 1
            }
            Not(a) => !sat(a, t, atoms, i),
            And(a, b) => sat(a, t, atoms, i) && sat(b, t, atoms, i),
            Or(a, b) => sat(a, t, atoms, i) || sat(b, t, atoms, i),
            Xor(a, b) => sat(a, t, atoms, i) != sat(b, t, atoms, i),
            Implies(a, b) => !sat(a, t, atoms, i) || sat(b, t, atoms, i),
            Equiv(a, b) => sat(a, t, atoms, i) == sat(b, t, atoms, i),
            Next(a) => i == last || sat(a, t, atoms, i + 1),
            StrongNext(a) => i < last && sat(a, t, atoms, i + 1),
            Finally(a) => (i..=last).any(|j| sat(a, t, atoms, j)),
            Globally(a) => (i..=last).all(|j| sat(a, t, atoms, j)),
            Until(a, b) => {
                (i..=last).any(|j| sat(b, t, atoms, j) && (i..j).all(|k| sat(a, t, atoms, k)))
            }
            Release(a, b) => {
                !(i..=last).any(|j| !sat(b, t, atoms, j) && (i..j).all(|k| !sat(a, t, atoms, k)))
            }
            WeakUntil(a, b) => {
                (i..=last).any(|j| sat(b, t, atoms, j) && (i..j).all(|k| sat(a, t, atoms, k)))
                    || (i..=last).all(|j| sat(a, t, atoms, j))
            }
            StrongRelease(a, b) => (i..=last).any(|j| {
                sat(a, t, atoms, j) && sat(b, t, atoms, j) && (i..j).all(|k| sat(b, t, atoms, k))
            }),
        }
    }

    fn traces(letters: u64, len: usize) -> Vec<Vec<u64>> {
        let mut out = vec![Vec::new()];
        for _ in 0..len {
            out = out
                .into_iter()
                .flat_map(|t| (0..letters).map(move |l| [t.clone(), vec![l]].concat()))
                .collect();
        }
        out
    }

    /// The findings by brute force over traces up to `n` letters (enough when `n` is at
    /// least the automaton's number of states).
    fn brute(f: &str, n: usize) -> Vec<(FindingKind, Vec<String>)> {
        let formula = Formula::parse(f).unwrap();
        let d = dfa(f);
        let atoms = d.atoms().to_vec();
        let letters = d.num_letters();
        let good = |t: &[u64]| sat(&formula, t, &atoms, 0);
        let all: Vec<Vec<u64>> = (1..=n).flat_map(|k| traces(letters, k)).collect();
        let mut out = Vec::new();
        if all.iter().all(|t| !good(t)) {
            out.push((FindingKind::AlwaysViolated, vec![]));
        } else if all.iter().all(|t| good(t)) {
            out.push((FindingKind::NeverViolable, vec![]));
        }
        let upto: Vec<Vec<u64>> = (0..=n).flat_map(|k| traces(letters, k)).collect();
        for (i, a) in atoms.iter().enumerate() {
            let bit = 1u64 << i;
            let name = match a.placeholder {
                Some(k) => format!("{}#{k}", a.name),
                None => a.name.clone(),
            };
            // unused: flipping the atom anywhere never changes satisfaction
            let unused = all.iter().all(|t| {
                (0..t.len()).all(|j| {
                    let mut u = t.clone();
                    u[j] ^= bit;
                    good(t) == good(&u)
                })
            });
            if unused {
                out.push((FindingKind::UnusedAtom, vec![name]));
                continue;
            }
            if a.placeholder.is_some()
                || out.first().is_some_and(|x| x.0 != FindingKind::UnusedAtom)
            {
                continue;
            }
            let post = upto.iter().any(|p| {
                let cont = |c: &Vec<u64>| [p.clone(), c.clone()].concat();
                let falses = upto.iter().filter(|c| c.iter().all(|l| l & bit == 0));
                let trues: Vec<&Vec<u64>> = upto
                    .iter()
                    .filter(|c| c.iter().any(|l| l & bit != 0))
                    .collect();
                falses.map(cont).filter(|t| !t.is_empty()).all(|t| good(&t))
                    && trues.iter().any(|c| !good(&cont(c)))
                    && trues.iter().any(|c| good(&cont(c)))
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
            let n = (d.num_states() as usize + 1).min(5);
            assert_eq!(kinds(f), brute(f, n), "{f} ({} states)", d.num_states());
        }
    }
}
