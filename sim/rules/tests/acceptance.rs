//! The reference acceptance cases (DESIGN.md §4 and its acceptance cases): rule monitors,
//! the zipper rules (`zipper_simple`, rule-monitoring's grid-world formula, and the map-aware
//! `zipper` of BARK's `EvaluatorZipMergeDeu`), multi-agent instantiation, and the catalogue's
//! shapes with time bounds, the past and existential quantification (R_G1's cut-in exception
//! at 0.1 s and 0.2 s, R_G2's "some vehicle in front"). Penalty weight -1 throughout.

use rulesim_rules::{
    CompileOptions, Evaluator, MonitorError, MonitorState, Quantifier, Rule, RuleInstances,
    StepSize,
};
use std::collections::BTreeMap;
use std::sync::Arc;

fn rule(f: &str) -> Rule {
    Rule::parse("rule", f, -1.0, &CompileOptions::default()).unwrap()
}

/// A step given as the set of true atoms (by name, no placeholders); every other atom of the
/// rule is false.
fn step_of(rule: &Rule, true_atoms: &[&str]) -> BTreeMap<String, bool> {
    for t in true_atoms {
        assert!(
            rule.atoms().iter().any(|a| a.to_string() == *t),
            "atom {t} not in rule"
        );
    }
    rule.atoms()
        .iter()
        .map(|a| (a.name.clone(), true_atoms.contains(&a.name.as_str())))
        .collect()
}

struct Run {
    penalties: Vec<f64>,
    violations: Vec<u32>,
    state: MonitorState,
}

fn run(rule: &Rule, steps: &[&[&str]]) -> Run {
    run_from(rule, rule.initial_state(), steps)
}

fn run_from(rule: &Rule, mut state: MonitorState, steps: &[&[&str]]) -> Run {
    let mut penalties = Vec::new();
    let mut violations = Vec::new();
    for s in steps {
        let v = step_of(rule, s);
        penalties.push(rule.step(&mut state, &v, &[]).unwrap());
        violations.push(state.violations);
    }
    Run {
        penalties,
        violations,
        state,
    }
}

const T: &[&str] = &["label"];
const F: &[&str] = &[];

#[test]
fn g_label_true_then_false() {
    let r = rule("G label");
    assert_eq!(run(&r, &[T, F]).penalties, [0.0, -1.0]);
}

#[test]
fn g_label_counts_repeated_violations() {
    let r = rule("G label");
    assert_eq!(run(&r, &[T, T, F, T, F, T]).violations, [0, 0, 1, 1, 2, 2]);
}

#[test]
fn f_label_never_true_pays_at_the_end() {
    let r = rule("F label");
    let out = run(&r, &[F, F]);
    assert_eq!(out.penalties, [0.0, 0.0]);
    assert_eq!(r.final_transit(&out.state), -1.0);
}

#[test]
fn f_label_true_once() {
    let r = rule("F label");
    let out = run(&r, &[T]);
    assert_eq!(out.penalties, [0.0]);
    assert_eq!(r.final_transit(&out.state), 0.0);
    let out = run(&r, &[F, T, T, F]);
    assert_eq!(out.penalties, [0.0; 4]);
    assert_eq!(r.final_transit(&out.state), 0.0, "it held once");
}

#[test]
fn f_g_a() {
    let r = rule("F (G a)");
    let out = run(&r, &[&[], &[]]);
    assert_eq!(r.final_transit(&out.state), -1.0);
    let out = run(&r, &[&["a"], &["a"]]);
    assert_eq!(out.penalties, [0.0, 0.0]);
    assert_eq!(r.final_transit(&out.state), 0.0);
    let out = run_from(&r, out.state, &[&[]]);
    assert_eq!(out.penalties, [0.0]);
    assert_eq!(r.final_transit(&out.state), -1.0);
}

#[test]
fn g_not_label() {
    let r = rule("G !label");
    assert_eq!(run(&r, &[T]).penalties, [-1.0]);
}

#[test]
fn tautologies_never_pay() {
    for f in ["G true", "G !false"] {
        let r = rule(f);
        let mut s = r.initial_state();
        assert_eq!(r.final_transit(&s), 0.0, "{f} on the empty trace");
        for _ in 0..5 {
            assert_eq!(r.step_letter(&mut s, 0), 0.0, "{f}");
            assert_eq!(r.final_transit(&s), 0.0, "{f}");
        }
        assert_eq!(s.violations, 0);
    }
}

#[test]
fn contradictions_pay_every_step() {
    for f in ["G false", "G !true"] {
        let r = rule(f);
        let mut s = r.initial_state();
        for i in 1..=5 {
            assert_eq!(r.step_letter(&mut s, 0), -1.0, "{f}");
            assert_eq!(s.violations, i);
        }
    }
}

#[test]
fn missing_label_is_an_error_naming_it() {
    let r = rule("G label");
    let mut s = r.initial_state();
    let empty: BTreeMap<String, bool> = BTreeMap::new();
    let e = r.step(&mut s, &empty, &[]).unwrap_err();
    assert_eq!(
        e,
        MonitorError::MissingAtom {
            atom: "label".into(),
            agent: None
        }
    );
    assert!(e.to_string().contains("`label`"), "{e}");
}

#[test]
fn g_not_a_and_b() {
    let r = rule("G(!(a & b))");
    let out = run(
        &r,
        &[&["a"], &["a", "b"], &["b"], &["a", "b"], &["a", "b"], &[]],
    );
    assert_eq!(out.penalties, [0.0, -1.0, 0.0, -1.0, -1.0, 0.0]);
    assert_eq!(r.final_transit(&out.state), 0.0);
}

#[test]
fn weak_next_holds_at_the_last_position() {
    let r = rule("G(a -> X b)");
    let out = run(&r, &[&["a"]]);
    assert_eq!(out.penalties, [0.0]);
    assert_eq!(r.final_transit(&out.state), 0.0);
}

#[test]
fn strong_next_fails_at_the_last_position() {
    let r = rule("G(a -> X[!] b)");
    let out = run(&r, &[&["a"]]);
    assert_eq!(out.penalties, [0.0]);
    assert_eq!(r.final_transit(&out.state), -1.0);
}

#[test]
fn empty_trace_end_check() {
    // G, W, R and weak X obligations hold on the empty trace; F, U, M, strong X and atoms not.
    for (f, pays) in [
        ("G p", false),
        ("F p", true),
        ("p W q", false),
        ("p R q", false),
        ("X p", false),
        ("p U q", true),
        ("p M q", true),
        ("X[!] p", true),
        ("p", true),
        ("!p", true),
        ("!X p", true),
        ("!F p", false),
    ] {
        let r = rule(f);
        let expected = if pays { -1.0 } else { 0.0 };
        assert_eq!(r.final_transit(&r.initial_state()), expected, "{f}");
    }
}

// ---------------------------------------------------------------- zipper

/// `zipper_simple`: rule-monitoring's grid-world test formula.
const ZIPPER: &str = "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)";

/// Runs `zipper_simple` for one other agent (id 7) over steps written as
/// (merged_ego, merged#0, in_direct_front#0) strings like "FFT".
fn zipper(steps: &[&str]) -> (Vec<f64>, f64) {
    let r = Arc::new(rule(ZIPPER));
    assert_eq!(r.placeholders(), 1);
    let mut inst = RuleInstances::new(r);
    inst.sync_agents(&[7]);
    let mut pens = Vec::new();
    for s in steps {
        let b: Vec<bool> = s.chars().map(|c| c == 'T').collect();
        let v = |name: &str, agent: Option<u32>| -> Option<bool> {
            match (name, agent) {
                ("merged_ego", None) => Some(b[0]),
                ("merged", Some(7)) => Some(b[1]),
                ("in_direct_front", Some(7)) => Some(b[2]),
                _ => None,
            }
        };
        pens.push(inst.step(&v).unwrap());
    }
    (pens, inst.final_transit())
}

#[test]
fn zipper_same_lane_vehicle_merges_first_and_ego_follows_directly() {
    let (p, fin) = zipper(&["FFT", "FTF", "TTT"]);
    assert_eq!(p, [0.0, 0.0, -1.0], "violation at step 3");
    // After the reset nothing has been read: the zipper rule holds on the empty remainder.
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_other_lane_vehicle_came_in_between() {
    let (p, fin) = zipper(&["FFT", "FTF", "FTF", "TTF"]);
    assert_eq!(p, [0.0; 4]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_not_directly_in_front_at_the_start() {
    let (p, fin) = zipper(&["FFF", "FFT", "FTT", "TTT"]);
    assert_eq!(p, [0.0; 4]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_lane_change_then_directly_behind_again() {
    let (p, fin) = zipper(&["FFT", "FTT", "FTF", "TTF", "TTT"]);
    assert_eq!(p, [0.0, 0.0, 0.0, 0.0, -1.0], "violation at step 5");
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_rule_compiles_to_a_small_safety_automaton() {
    let r = rule(ZIPPER);
    assert_eq!(r.dfa().num_states(), 5);
    assert_eq!(r.dfa().dead_states().len(), 1);
    // Violations of the zipper rule are visible on prefixes: it never pays a final penalty.
    assert!(r.is_safety());
}

// ---------------------------------------------------------------- multi-agent

#[test]
fn two_placeholders_two_agents_give_two_ordered_instances() {
    let r = Arc::new(rule("G (a#0 & b#1)"));
    assert_eq!(r.placeholders(), 2);
    let mut inst = RuleInstances::new(r);
    let s = inst.sync_agents(&[2, 1]);
    assert_eq!(s.created, 2);
    let tuples: Vec<&[u32]> = inst.instances().iter().map(|i| i.tuple()).collect();
    assert_eq!(tuples, [&[1, 2][..], &[2, 1][..]]);
    // a(1) & b(2) true, a(2) false: only instance (1,2) holds.
    let v = |name: &str, agent: Option<u32>| -> Option<bool> {
        match (name, agent?) {
            ("a", 1) => Some(true),
            ("a", 2) => Some(false),
            ("b", _) => Some(true),
            _ => None,
        }
    };
    assert_eq!(inst.step(&v).unwrap(), -1.0);
    assert_eq!(inst.instances()[0].last_penalty(), 0.0);
    assert_eq!(inst.instances()[1].last_penalty(), -1.0);
    assert_eq!(inst.instances()[1].violations(), 1);
}

#[test]
fn single_placeholder_label_of_agent_one() {
    let r = Arc::new(rule("G label#0"));
    let mut inst = RuleInstances::new(r);
    inst.sync_agents(&[1]);
    assert_eq!(inst.len(), 1);
    for (value, expected) in [(true, 0.0), (false, -1.0)] {
        let v = move |name: &str, agent: Option<u32>| {
            (name == "label" && agent == Some(1)).then_some(value)
        };
        assert_eq!(inst.step(&v).unwrap(), expected);
    }
}

#[test]
fn removed_agent_instances_are_dropped_without_penalty() {
    let r = Arc::new(rule("G behind#0"));
    let mut inst = RuleInstances::new(r);
    inst.sync_agents(&[1, 2]);
    let all_behind =
        |name: &str, agent: Option<u32>| (name == "behind" && agent.is_some()).then_some(true);
    assert_eq!(inst.step(&all_behind).unwrap(), 0.0);
    let s = inst.sync_agents(&[1]);
    assert_eq!((s.created, s.dropped), (0, 1));
    assert_eq!(inst.len(), 1);
    assert_eq!(inst.instances()[0].tuple(), &[1]);
    // Agent 2 has no labels any more: that is fine, its instance is gone.
    let only_1 =
        |name: &str, agent: Option<u32>| (name == "behind" && agent == Some(1)).then_some(true);
    assert_eq!(inst.step(&only_1).unwrap(), 0.0);
    assert_eq!(inst.final_transit(), 0.0);
    assert_eq!(inst.total_violations(), 0);
}

#[test]
fn sync_keeps_states_of_remaining_agents_and_starts_new_ones_fresh() {
    let r = Arc::new(rule("G label#0"));
    let mut inst = RuleInstances::new(r.clone());
    inst.sync_agents(&[3, 5]);
    let bad_for_3 = |name: &str, agent: Option<u32>| (name == "label").then_some(agent != Some(3));
    assert_eq!(inst.step(&bad_for_3).unwrap(), -1.0);
    let s = inst.sync_agents(&[1, 3, 5, 9]);
    assert_eq!((s.created, s.dropped), (2, 0));
    let v: Vec<(u32, u32)> = inst
        .instances()
        .iter()
        .map(|i| (i.tuple()[0], i.violations()))
        .collect();
    assert_eq!(v, [(1, 0), (3, 1), (5, 0), (9, 0)]);
    // A missing label of a present agent is an error naming atom and agent; nothing moves.
    let before = inst.states();
    let no_9 =
        |name: &str, agent: Option<u32>| (name == "label" && agent != Some(9)).then_some(true);
    let e = inst.step(&no_9).unwrap_err();
    assert_eq!(
        e,
        MonitorError::MissingAtom {
            atom: "label".into(),
            agent: Some(9)
        }
    );
    assert_eq!(inst.states(), before);
    // Rule without placeholders: exactly one instance whatever the agents.
    let mut plain = RuleInstances::new(Arc::new(rule("G a")));
    assert_eq!(plain.len(), 1);
    plain.sync_agents(&[1, 2, 3]);
    assert_eq!(plain.len(), 1);
    assert!(plain.instances()[0].tuple().is_empty());
}

#[test]
fn fast_path_equals_valuation_path() {
    let r = Arc::new(rule(ZIPPER));
    let mut a = RuleInstances::new(r.clone());
    let mut b = RuleInstances::new(r.clone());
    a.sync_agents(&[1, 2, 3]);
    b.sync_agents(&[1, 2, 3]);
    let idx = |n: &str, k: Option<u32>| r.dfa().atom_index(n, k).unwrap();
    let (ego, merged, front) = (
        idx("merged_ego", None),
        idx("merged", Some(0)),
        idx("in_direct_front", Some(0)),
    );
    for t in 0..12u32 {
        let val = |name: &str, agent: Option<u32>| -> Option<bool> {
            Some(match (name, agent) {
                ("merged_ego", None) => t >= 6,
                ("merged", Some(x)) => t >= 2 * x,
                ("in_direct_front", Some(x)) => (t + x) % 3 == 0,
                _ => return None,
            })
        };
        let pa = a.step(&val).unwrap();
        let pb = b.step_with(|tuple| {
            let x = tuple[0];
            ((t >= 6) as u64) << ego
                | ((t >= 2 * x) as u64) << merged
                | (((t + x) % 3 == 0) as u64) << front
        });
        assert_eq!(pa, pb, "tick {t}");
        assert_eq!(a.states(), b.states());
    }
}

// ---------------------------------------------------------------- the map-aware zipper rule

/// The map-aware zipper rule (the bundled `zipper`, BARK's `EvaluatorZipMergeDeu` with our
/// label names).
const ZIPPER_MAP: &str = "G(((right#1 & behind#1 & near#1 & at_lane_end#1) & in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0))";

/// Runs the map-aware zipper rule for the instance (#0 = 7, #1 = 9) over steps written as
/// (P, in_direct_front#0, merged#0, merged_ego) strings like "TTFF", where P sets all four
/// labels of the waiting vehicle #1 (right, behind, near, at_lane_end). Returns the penalties of
/// that instance and its final transit; the other instance (#0 = 9, #1 = 7) reads the same
/// labels with the agents swapped (all false here) and must never pay.
fn zipper_map(steps: &[&str]) -> (Vec<f64>, f64) {
    let r = Arc::new(rule(ZIPPER_MAP));
    assert_eq!(r.placeholders(), 2);
    let mut inst = RuleInstances::new(r);
    inst.sync_agents(&[7, 9]);
    assert_eq!(inst.len(), 2);
    let mut pens = Vec::new();
    for s in steps {
        let b: Vec<bool> = s.chars().map(|c| c == 'T').collect();
        let v = |name: &str, agent: Option<u32>| -> Option<bool> {
            match (name, agent) {
                ("merged_ego", None) => Some(b[3]),
                ("right" | "behind" | "near" | "at_lane_end", Some(9)) => Some(b[0]),
                ("right" | "behind" | "near" | "at_lane_end", Some(7)) => Some(false),
                ("in_direct_front", Some(7)) => Some(b[1]),
                ("in_direct_front", Some(9)) => Some(false),
                ("merged", Some(7)) => Some(b[2]),
                ("merged", Some(9)) => Some(false),
                _ => None,
            }
        };
        inst.step(&v).unwrap();
        let by_tuple: Vec<(Vec<u32>, f64)> = inst
            .instances()
            .iter()
            .map(|i| (i.tuple().to_vec(), i.last_penalty()))
            .collect();
        assert_eq!(by_tuple[1].0, [9, 7]);
        assert_eq!(by_tuple[1].1, 0.0, "the swapped instance never pays");
        assert_eq!(by_tuple[0].0, [7, 9]);
        pens.push(by_tuple[0].1);
    }
    let m = inst.rule().monitor();
    (pens, m.final_transit(&inst.instances()[0].state()))
}

#[test]
fn zipper_map_nobody_waits_and_the_ego_follows_through_the_merge() {
    let (p, fin) = zipper_map(&["FTFF", "FTTF", "FTTT"]);
    assert_eq!(p, [0.0; 3]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_map_a_waiting_vehicle_is_cut_off() {
    let (p, _) = zipper_map(&["TTFF", "FTTF", "FTTT"]);
    assert_eq!(p, [0.0, 0.0, -1.0], "violation at step 3");
}

#[test]
fn zipper_map_the_waiting_vehicle_comes_in_between() {
    let (p, fin) = zipper_map(&["TTFF", "FFTF", "FFTT"]);
    assert_eq!(p, [0.0; 3]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_map_waiting_only_after_the_ego_merged() {
    let (p, fin) = zipper_map(&["FTTT", "TTTT"]);
    assert_eq!(p, [0.0; 2]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_map_a_pending_merge_at_the_end_of_the_trace_pays_nothing() {
    // #1 waited, the ego still follows #0 and has not merged when the trace ends: the
    // obligation `... U merged_ego` is open, so the antecedent does not hold
    let (p, fin) = zipper_map(&["TTFF", "FTTF"]);
    assert_eq!(p, [0.0; 2]);
    assert_eq!(fin, 0.0);
}

#[test]
fn zipper_map_compiles_to_a_small_safety_automaton() {
    let r = rule(ZIPPER_MAP);
    assert!(r.is_safety());
    assert!(r.dfa().num_states() <= 8, "{} states", r.dfa().num_states());
    assert_eq!(r.atoms().len(), 7);
}

// ---------------------------------------------------------------- time bounds and the past

/// R_G1 as crmonitor writes it (`traffic_rules_rtamt.yaml`), for one other vehicle #0:
/// `(in_front_of and in_same_lane and !once[0, 3s](cut_in and prev(not cut_in))) implies
/// keeps_safe_distance_prec`, rtamt's `prev` being the weak previous `Z`.
const R_G1: &str = "G((front#0 & same#0 & !O[0,3s](cut#0 & Z !cut#0)) -> safe#0)";

fn at_step(seconds: f64) -> CompileOptions {
    CompileOptions::default().with_step(StepSize::from_seconds(seconds).unwrap())
}

/// Runs R_G1 at step `dt` over a scenario given as functions of time: the vehicle is in
/// front in the same lane throughout; `cut(t)`, `safe(t)`. Returns the violating times (in
/// steps) and checks them against the offline evaluator's failing positions.
fn r_g1(
    dt: f64,
    seconds: f64,
    cut: impl Fn(f64) -> bool,
    safe: impl Fn(f64) -> bool,
) -> Vec<usize> {
    let o = at_step(dt);
    let r = Arc::new(Rule::parse("R_G1", R_G1, -1.0, &o).unwrap());
    let mut inst = RuleInstances::new(r.clone());
    inst.sync_agents(&[7]);
    let steps = (seconds / dt).round() as usize;
    let mut violating = Vec::new();
    let mut letters = Vec::new();
    let ev = Evaluator::new(r.formula(), &o).unwrap();
    for i in 0..=steps {
        let t = i as f64 * dt;
        let (c, s) = (cut(t), safe(t));
        let v = move |name: &str, agent: Option<u32>| -> Option<bool> {
            match (name, agent) {
                ("front" | "same", Some(7)) => Some(true),
                ("cut", Some(7)) => Some(c),
                ("safe", Some(7)) => Some(s),
                _ => None,
            }
        };
        if inst.step(&v).unwrap() != 0.0 {
            violating.push(i);
        }
        letters.push(r.letter(&v, &[7]).unwrap());
    }
    assert_eq!(
        ev.failures(&letters),
        violating,
        "monitor and evaluator at {dt} s"
    );
    assert_eq!(
        inst.final_transit(),
        0.0,
        "a past body pays nothing at the end"
    );
    violating
}

#[test]
fn r_g1_a_cut_in_excuses_the_distance_for_3_s_at_both_steps() {
    // the vehicle cuts in at 1.0 s; the ego keeps too little distance from 1.0 s to 5.0 s
    let cut = |t: f64| (1.0 - 1e-9..1.3).contains(&t);
    let unsafe_ = |t: f64| (1.0 - 1e-9..=5.0 + 1e-9).contains(&t);
    let at_01 = r_g1(0.1, 6.0, cut, |t| !unsafe_(t));
    assert_eq!(
        at_01,
        (41..=50).collect::<Vec<_>>(),
        "after 4.0 s, at 0.1 s"
    );
    let at_02 = r_g1(0.2, 6.0, cut, |t| !unsafe_(t));
    assert_eq!(
        at_02,
        (21..=25).collect::<Vec<_>>(),
        "after 4.0 s, at 0.2 s"
    );
}

#[test]
fn r_g1_a_violation_does_not_renew_the_cut_in() {
    // cutting in since the first step (an event there: the weak previous holds at the first
    // position) and too close from 2.0 s: excused until 3.0 s, then every step violates.
    // Right after a violation the monitor keeps the past: cut#0 held at the step before, so
    // `Z !cut#0` is false and no new cut-in starts (a monitor that forgot the past would see
    // one and excuse the next 3 s).
    let at_01 = r_g1(0.1, 5.0, |_| true, |t| t < 2.0 - 1e-9);
    assert_eq!(at_01, (31..=50).collect::<Vec<_>>());
    let at_02 = r_g1(0.2, 5.0, |_| true, |t| t < 2.0 - 1e-9);
    assert_eq!(at_02, (16..=25).collect::<Vec<_>>());
}

#[test]
fn r_g1_refuses_a_step_that_does_not_divide_3_s() {
    let e = Rule::parse("R_G1", R_G1, -1.0, &at_step(0.4)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "rule `R_G1`: column 28: bound 3s is 7.5 steps of 0.4s, not a whole number: a bound in seconds must be a multiple of the step"
    );
    let e = Rule::parse("R_G1", R_G1, -1.0, &CompileOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no step size"), "{e}");
}

#[test]
fn once_within_3_steps_counts_every_uncovered_step_also_after_a_violation() {
    let r = rule("G(p -> O[0,3] q)");
    let out = run(
        &r,
        &[
            &["q"],
            &[],
            &["p"],
            &["p"],
            &["p"],
            &["p"],
            &["p"],
            &["p", "q"],
            &["p"],
        ],
    );
    assert_eq!(out.violations, [0, 0, 0, 0, 1, 2, 3, 3, 3]);
    assert_eq!(r.final_transit(&out.state), 0.0);
}

#[test]
fn bounded_eventually_in_seconds_pays_when_the_window_closes() {
    // at 0.2 s, F[0,0.4s] is F[0,2]: b within 2 steps of every a
    let r = Rule::parse("r", "G(a -> F[0,0.4s] b)", -1.0, &at_step(0.2)).unwrap();
    let out = run(&r, &[&["a"], &[], &[], &["b"]]);
    assert_eq!(
        out.penalties,
        [0.0, 0.0, -1.0, 0.0],
        "the window of step 0 closes at 2"
    );
    let out = run(&r, &[&["a"], &[], &["b"]]);
    assert_eq!(out.penalties, [0.0; 3]);
    // pending at the end of the trace: F[0,2] is strong, the final transit pays
    let out = run(&r, &[&["a"], &[]]);
    assert_eq!(r.final_transit(&out.state), -1.0);
    // Spot's weak F[0..2] does not
    let w = Rule::parse("r", "G(a -> F[0..2] b)", -1.0, &at_step(0.2)).unwrap();
    let out = run(&w, &[&["a"], &[]]);
    assert_eq!(w.final_transit(&out.state), 0.0);
    assert!(w.is_safety() && !r.is_safety());
}

#[test]
fn previous_is_false_and_weak_previous_true_at_the_first_position() {
    let r = rule("G(a -> Y a)");
    assert_eq!(
        run(&r, &[&["a"], &["a"], &[], &["a"]]).penalties,
        [-1.0, 0.0, 0.0, -1.0]
    );
    let r = rule("G(a -> Z a)");
    assert_eq!(
        run(&r, &[&["a"], &["a"], &[], &["a"]]).penalties,
        [0.0, 0.0, 0.0, -1.0]
    );
    // since and historically
    let r = rule("G(a -> (b S c))");
    let out = run(&r, &[&["a"], &["c"], &["b"], &["a", "b"], &["a"]]);
    assert_eq!(out.penalties, [-1.0, 0.0, 0.0, 0.0, -1.0]);
    let r = rule("G(a -> H[1,2] !b)");
    let out = run(&r, &[&["a", "b"], &["a"], &["a"], &["a"], &["b"], &["a"]]);
    assert_eq!(out.penalties, [0.0, -1.0, -1.0, 0.0, 0.0, -1.0]);
}

// ---------------------------------------------------------------- existential rules

/// R_G2's shape as an existential rule (crmonitor: `brakes_abruptly(a0) implies E a1:
/// ($precedes(a0, a1) and (not keeps_safe_distance_prec(a0, a1) or not
/// brakes_abruptly_relative(a0, a1)))`).
const R_G2: &str = "G(brakes -> (precedes#0 & (!safe#0 | !brakes_rel#0)))";

/// A vehicle present at a step: (id, precedes, safe, brakes_rel).
type Other = (u32, bool, bool, bool);

/// Per step: whether the ego brakes abruptly, and the vehicles present. Returns the rule's
/// penalties and final transit.
fn r_g2(steps: &[(bool, Vec<Other>)]) -> (Vec<f64>, f64) {
    let r = Rule::parse("R_G2", R_G2, -1.0, &CompileOptions::default())
        .unwrap()
        .with_quantifier(Quantifier::Exists);
    let mut inst = RuleInstances::new(Arc::new(r));
    let mut pens = Vec::new();
    for (brakes, others) in steps {
        let ids: Vec<u32> = others.iter().map(|o| o.0).collect();
        inst.sync_agents(&ids);
        let v = |name: &str, agent: Option<u32>| -> Option<bool> {
            let Some(id) = agent else {
                return (name == "brakes").then_some(*brakes);
            };
            let o = others.iter().find(|o| o.0 == id)?;
            match name {
                "precedes" => Some(o.1),
                "safe" => Some(o.2),
                "brakes_rel" => Some(o.3),
                _ => None,
            }
        };
        pens.push(inst.step(&v).unwrap());
    }
    (pens, inst.final_transit())
}

#[test]
fn r_g2_with_nobody_around_is_violated_exactly_when_the_ego_brakes_abruptly() {
    let (p, fin) = r_g2(&[
        (false, vec![]),
        (true, vec![]),
        (false, vec![]),
        (true, vec![]),
    ]);
    assert_eq!(p, [0.0, -1.0, 0.0, -1.0]);
    assert_eq!(fin, 0.0);
}

#[test]
fn r_g2_braking_is_justified_by_some_preceding_vehicle() {
    let far = (3, false, true, true); // not the one in front
    let front_ok = (5, true, true, true); // in front, distance kept, braking relatively hard
    let front_close = (5, true, false, true); // in front, too close
    let (p, _) = r_g2(&[
        (true, vec![far, front_ok]), // nobody justifies it: one violation, not two
        (true, vec![far, front_close]), // the one in front is too close: justified
        (true, vec![far]),           // the one in front left: violated again
        (true, vec![]),              // nobody: violated
        (false, vec![far]),
    ]);
    assert_eq!(p, [-1.0, 0.0, -1.0, -1.0, 0.0]);
}

#[test]
fn an_existential_rule_counts_one_violation_per_step_in_totals_and_states() {
    let r = Rule::parse("e", "G near#0", -1.0, &CompileOptions::default())
        .unwrap()
        .with_quantifier(Quantifier::Exists);
    assert_eq!(r.quantifier(), Quantifier::Exists);
    let mut inst = RuleInstances::new(Arc::new(r));
    assert!(inst.absent().is_some());
    inst.sync_agents(&[1, 2, 3]);
    let none = |_: &str, a: Option<u32>| a.map(|_| false);
    assert_eq!(inst.step(&none).unwrap(), -1.0);
    assert_eq!(inst.last_violations(), 1);
    assert_eq!(inst.total_violations(), 1);
    let one = |_: &str, a: Option<u32>| a.map(|id| id == 2);
    assert_eq!(inst.step(&one).unwrap(), 0.0);
    assert_eq!(inst.last_violations(), 0);
    // the instances and the absent agent, restored together
    let saved = inst.states();
    assert_eq!(saved.len(), 4);
    assert_eq!(inst.step(&none).unwrap(), -1.0);
    inst.restore_states(&saved).unwrap();
    assert_eq!(inst.states(), saved);
    assert!(inst.restore_states(&saved[..3]).is_err());
    // a rule without placeholders has one instance and no absent agent either way
    let plain = RuleInstances::new(Arc::new(rule("G a").with_quantifier(Quantifier::Exists)));
    assert!(plain.absent().is_none());
    assert_eq!(plain.quantifier(), Quantifier::ForAll);
    assert_eq!(Quantifier::Exists.violations(3, 3, false), 1);
    assert_eq!(Quantifier::Exists.violations(3, 2, true), 0);
    assert_eq!(Quantifier::Exists.violations(0, 0, true), 1);
    assert_eq!(Quantifier::ForAll.violations(3, 2, true), 2);
}
