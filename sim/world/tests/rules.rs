//! The bundled merge rules on the bundled map: scripted egos on exact trajectories
//! (`scenarios/scripted/`), and rule instances following agents as they enter and leave.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{ActionScript, Outcome, ScenarioFile, SourceText, ViolationEvent};
use rulesim_world::episode::{MobilPlanner, ScriptPlanner};
use rulesim_world::{Episode, RuleBook, build_episode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(rel: &str) -> SourceText {
    let p = root().join(rel);
    SourceText::new(rel, std::fs::read_to_string(&p).unwrap())
}

fn merge_rules() -> Arc<RuleBook> {
    Arc::new(RuleBook::load(&read("scenarios/rules/merge.toml")).unwrap())
}

fn episode(scenario: &str, book: Arc<RuleBook>) -> Episode {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc = ScenarioFile::parse(&read(scenario)).unwrap();
    build_episode(&map, &sc, 0, SimParams::default())
        .unwrap()
        .with_rules(book)
        .unwrap()
}

/// Runs a scripted scenario; returns the episode and the per-rule counts.
fn scripted(scenario: &str, script: &str) -> (Episode, Vec<(String, u32)>) {
    scripted_with(scenario, script, "scenarios/rules/merge.toml")
}

fn count(c: &[(String, u32)], rule: &str) -> u32 {
    c.iter().find(|(n, _)| n == rule).unwrap().1
}

fn events<'a>(e: &'a Episode, rule: &str) -> Vec<&'a ViolationEvent> {
    e.ltl()
        .unwrap()
        .events()
        .iter()
        .filter(|v| v.rule == rule)
        .collect()
}

/// Runs a scripted scenario with a rule set file.
fn scripted_with(scenario: &str, script: &str, rules: &str) -> (Episode, Vec<(String, u32)>) {
    let book = Arc::new(RuleBook::load(&read(rules)).unwrap());
    let mut e = episode(&format!("scenarios/scripted/{scenario}"), book);
    let s = ActionScript::parse(&read(&format!("scenarios/scripted/{script}"))).unwrap();
    let mut p = ScriptPlanner::new(script, s.actions);
    e.run(&mut p, &mut |_, _, _, _| {});
    let counts = e
        .ltl()
        .unwrap()
        .named_tallies()
        .map(|(n, t)| (n.to_string(), t.count))
        .collect();
    (e, counts)
}

#[test]
fn following_the_leader_through_the_merge_with_nobody_waiting_is_no_zipper_violation() {
    let (e, c) = scripted("zipper_follow.toml", "gap_keeping.txt");
    assert_eq!(e.outcome(), Some(Outcome::Goal));
    assert_eq!(count(&c, "zipper"), 0, "{c:?}");
    assert_eq!(count(&c, "collision"), 0);
    assert_eq!(
        count(&c, "safe_distance"),
        0,
        "IDM gap keeping keeps its distance"
    );
    // rule-monitoring's grid-world formula counts the same drive as a violation, against the
    // leader (agent 2) when the ego passes the merge point
    let (e, c) = scripted_with(
        "zipper_follow.toml",
        "gap_keeping.txt",
        "scenarios/rules/merge_simple.toml",
    );
    assert!(count(&c, "zipper_simple") >= 1, "{c:?}");
    let z = events(&e, "zipper_simple");
    assert_eq!(z[0].agents, vec![2]);
    assert!(!z[0].at_end);
}

#[test]
fn cutting_off_a_waiting_vehicle_violates_the_zipper_rule_and_letting_it_in_does_not() {
    let (e, c) = scripted("zipper_waiting.toml", "cut_off.txt");
    assert_eq!(e.outcome(), Some(Outcome::Goal));
    assert_eq!(count(&c, "zipper"), 1, "{c:?}");
    // the instance: #0 = the leader (2), #1 = the waiting vehicle (3)
    let z = events(&e, "zipper");
    assert_eq!(z[0].agents, vec![2, 3]);
    let (e, c) = scripted("zipper_waiting.toml", "let_waiting_in.txt");
    assert_eq!(e.outcome(), Some(Outcome::Goal));
    assert_eq!(count(&c, "zipper"), 0, "{c:?}");
    // the waiting vehicle ends up ahead of the ego
    let w = e.world();
    let ego_x = w.ego().state.x;
    let waiting = w.vehicles().iter().find(|v| v.id.get() == 3);
    assert!(
        waiting.is_none_or(|v| v.state.x > ego_x),
        "vehicle 3 is behind the ego"
    );
}

const EXTENDED: &str = "scenarios/rules/merge-extended.toml";

fn extended_rules() -> Arc<RuleBook> {
    Arc::new(RuleBook::load(&read(EXTENDED)).unwrap())
}

/// The extended rule set is the bundled merge rules (the same rules, formulas, weights and
/// parameters) plus `no_right_overtake` and `safe_lane_change`.
#[test]
fn the_extended_rules_are_the_merge_rules_plus_two() {
    let (m, x) = (merge_rules(), extended_rules());
    let names: Vec<_> = x.rules().iter().map(|r| r.name()).collect();
    assert_eq!(
        names,
        [
            "zipper",
            "safe_distance",
            "collision",
            "no_right_overtake",
            "safe_lane_change"
        ]
    );
    for (a, b) in m.rules().iter().zip(x.rules()) {
        assert_eq!(a.rule.formula().to_string(), b.rule.formula().to_string());
        assert_eq!(
            (a.priority, a.params, a.keep_exited),
            (b.priority, b.params, b.keep_exited)
        );
    }
}

#[test]
fn passing_a_vehicle_on_its_right_violates_no_right_overtake_and_on_its_left_does_not() {
    let (e, c) = scripted_with("overtake_right.toml", "pass.txt", EXTENDED);
    assert_eq!(count(&c, "no_right_overtake"), 1, "{c:?}");
    let v = events(&e, "no_right_overtake");
    assert_eq!(v[0].agents, vec![2]);
    // the ego's rear reaches 2's front at t = 3.2 s (5 + 10 t - 2.1 = 20 + 4 t + 2.1): passed at tick 17
    assert_eq!(v[0].tick, 17, "{v:?}");
    assert_eq!(count(&c, "collision"), 0);
    let (e, c) = scripted_with("overtake_left.toml", "pass.txt", EXTENDED);
    assert_eq!(
        count(&c, "no_right_overtake"),
        0,
        "{:?}",
        e.ltl().unwrap().events()
    );
    assert_eq!(count(&c, "collision"), 0);
    // the ego did pass vehicle 2
    let w = e.world();
    let other = w.vehicles().iter().find(|v| v.id.get() == 2);
    assert!(other.is_none_or(|v| v.state.x < w.ego().state.x));
}

/// The ego ends off the ending lane ("right"): it did change lanes.
fn assert_changed_lanes(e: &Episode) {
    let w = e.world();
    let lane = &w.road().lanes[usize::from(w.lane_of(w.ego_index()))];
    assert_ne!(lane.id, "right", "the ego stayed on the ending lane");
}

#[test]
fn changing_lanes_in_front_of_a_close_follower_violates_safe_lane_change() {
    let (e, c) = scripted_with("lane_change_follower.toml", "change_left_now.txt", EXTENDED);
    assert_eq!(count(&c, "safe_lane_change"), 1, "{c:?}");
    assert_eq!(count(&c, "collision"), 0);
    assert_changed_lanes(&e);
}

#[test]
fn changing_lanes_in_behind_the_vehicle_satisfies_safe_lane_change() {
    let (e, c) = scripted_with(
        "lane_change_follower.toml",
        "change_left_behind.txt",
        EXTENDED,
    );
    assert_eq!(
        count(&c, "safe_lane_change"),
        0,
        "{:?}",
        e.ltl().unwrap().events()
    );
    assert_eq!(count(&c, "collision"), 0);
    assert_changed_lanes(&e);
}

/// The example variants file names the extended rules only, one variant each.
#[test]
fn the_extended_variants_name_the_extended_rules() {
    let src = read("scenarios/examples/extended-variants.toml");
    let vs = rulesim_schemas::variant::parse_file(&src).unwrap();
    let book = extended_rules();
    let rules: Vec<&str> = book.rules().iter().map(|r| r.name()).collect();
    let named: Vec<Vec<&str>> = vs
        .iter()
        .map(|v| v.rules().map(|(_, r)| r).collect())
        .collect();
    assert_eq!(named, [["no_right_overtake"], ["safe_lane_change"]]);
    for v in &vs {
        v.check_rules(book.name(), &rules).unwrap();
    }
}

#[test]
fn a_vehicle_merging_in_between_satisfies_the_zipper_rule() {
    let (e, c) = scripted("zipper_let_in.toml", "let_in.txt");
    assert_eq!(e.outcome(), Some(Outcome::Goal));
    assert_eq!(count(&c, "zipper"), 0, "{:?}", e.ltl().unwrap().events());
    assert_eq!(count(&c, "collision"), 0);
}

#[test]
fn tailgating_violates_safe_distance_at_every_step() {
    let (e, c) = scripted("tailgating.toml", "tailgate.txt");
    let sd = events(&e, "safe_distance");
    // the initial state and 20 steps at 10 m/s with a 3.8 m gap: each one is a violation (the
    // G monitor resets), the first at tick 0
    let ticks: Vec<u64> = sd.iter().map(|v| v.tick).collect();
    assert!(ticks.len() >= 21, "{ticks:?}");
    assert_eq!(&ticks[..21], &(0..=20).collect::<Vec<u64>>()[..]);
    assert_eq!(count(&c, "collision"), 0);
    assert_eq!(
        e.ltl().unwrap().tallies()[1].first_tick,
        Some(0),
        "safe_distance is the second rule of the file"
    );
}

#[test]
fn a_crash_violates_the_collision_rule() {
    let (e, c) = scripted("crash.toml", "accelerate.txt");
    assert_eq!(e.outcome(), Some(Outcome::Collision));
    assert_eq!(count(&c, "collision"), 1);
    let col = events(&e, "collision");
    assert_eq!(col[0].tick, e.world().tick(), "at the collision step");
    assert!(
        count(&c, "safe_distance") >= 1,
        "closing in before the crash"
    );
}

#[test]
fn instances_follow_agents_entering_and_leaving() {
    // hand_05 has late entries, hand_08 twenty vehicles some of which exit
    for scenario in [
        "scenarios/hand/hand_05_late_entries.toml",
        "scenarios/hand/hand_08_dense_twenty.toml",
    ] {
        let book = Arc::new(
            RuleBook::load(&SourceText::new(
                "r.toml",
                "format = \"rulesim-rules\"\nversion = 1\nname = \"t\"\n\
                 [[rules]]\nname = \"never_directly_behind\"\nformula = \"G !in_direct_front#0\"\n",
            ))
            .unwrap(),
        );
        let mut e = episode(scenario, book);
        let mut p = MobilPlanner::default();
        let mut seen = std::collections::BTreeSet::new();
        // an independent count: the vehicle directly in front of the ego, if any, is one
        // violation per state, the initial one included
        let direct = |w: &rulesim_world::World| {
            let ei = w.ego_index();
            w.front_in_lane(ei, w.ego_corridor())
                .map(|(j, _)| w.vehicles()[j].id)
        };
        let mut expected = u32::from(direct(e.world()).is_some());
        let mut changes = 0;
        let mut last: Vec<u32> = Vec::new();
        e.run(&mut p, &mut |tick, _, _, ep| {
            let w = ep.world();
            let others: Vec<u32> = w
                .vehicles()
                .iter()
                .filter(|v| v.id != w.ego_id())
                .map(|v| v.id.get())
                .collect();
            let inst = ep.ltl().unwrap().instances(0);
            assert_eq!(inst.agents(), &others[..], "tick {tick}");
            let tuples: Vec<u32> = inst.instances().iter().map(|i| i.tuple()[0]).collect();
            assert_eq!(
                tuples, others,
                "one instance per present agent at tick {tick}"
            );
            if others != last {
                changes += 1;
                last = others.clone();
            }
            if let Some(id) = direct(w) {
                expected += 1;
                seen.insert(id);
            }
            // every violation so far names an agent present at its tick
            for v in ep.ltl().unwrap().events() {
                if v.tick == w.tick() {
                    assert!(others.contains(&v.agents[0]));
                }
            }
        });
        let l = e.ltl().unwrap();
        assert_eq!(l.tallies()[0].count, expected, "{scenario}");
        assert!(
            changes >= 2,
            "{scenario}: the agent set changed {changes} times"
        );
        assert!(!seen.is_empty());
    }
}

#[test]
fn rules_need_a_merge_point_on_the_road() {
    let map_text = read("scenarios/maps/merging_mt.toml")
        .text
        .replace("merge_point = [70.0, 0.0]", "");
    let map = MapFile::parse(&SourceText::new("m.toml", map_text)).unwrap();
    let sc = ScenarioFile::parse(&read("scenarios/scripted/crash.toml")).unwrap();
    let e = build_episode(&map, &sc, 0, SimParams::default()).unwrap();
    let err = e.with_rules(merge_rules()).unwrap_err().to_string();
    assert!(
        err.contains("rule 'zipper' uses the label 'merged"),
        "{err}"
    );
    assert!(err.contains("no merge point"), "{err}");
}

#[test]
fn label_invariants_hold_along_every_bundled_episode() {
    use rulesim_world::Label;
    use rulesim_world::observation::{LabelFrame, LabelNeeds, LabelParams};
    let mut dir: Vec<_> = std::fs::read_dir(root().join("scenarios/hand"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    dir.sort();
    let p = LabelParams::default();
    let needs = LabelNeeds {
        distance: true,
        collide: true,
        near_limit: f64::INFINITY,
        follower: true,
    };
    let mut steps = 0;
    for path in dir {
        let rel = path
            .strip_prefix(root())
            .unwrap()
            .to_str()
            .unwrap()
            .to_string();
        let mut e = episode(&rel, merge_rules());
        let mut f = LabelFrame::new();
        let mut merged = std::collections::BTreeSet::new();
        e.run(&mut MobilPlanner::default(), &mut |tick, _, _, ep| {
            f.compute(ep.world(), needs);
            // once merged, always merged (nobody drives backwards)
            for a in f.agents() {
                if a.get(Label::Merged, &p) {
                    merged.insert(a.id);
                } else {
                    assert!(
                        !merged.contains(&a.id),
                        "{rel} tick {tick}: {} unmerged",
                        a.id
                    );
                }
            }
            let mut direct = 0;
            let mut direct_gone = 0;
            for a in f.agents() {
                let g = |l| a.get(l, &p);
                if a.exited {
                    direct_gone += usize::from(g(Label::InDirectFront));
                } else {
                    direct += usize::from(g(Label::InDirectFront));
                }
                assert!(
                    !(g(Label::Behind) && g(Label::Front)),
                    "{rel} tick {tick} agent {}",
                    a.id
                );
                assert!(!(g(Label::Left) && g(Label::Right)), "{rel} tick {tick}");
                assert!(
                    !(g(Label::InDirectFront) && g(Label::Front)),
                    "{rel} tick {tick}"
                );
                assert!(a.distance >= 0.0);
                assert_eq!(
                    ep.ltl()
                        .unwrap()
                        .frame()
                        .agent(a.id)
                        .map(|b| b.get(Label::Merged, &p)),
                    Some(g(Label::Merged)),
                    "the evaluators read the same labels"
                );
            }
            assert!(direct <= 1, "{rel} tick {tick}: {direct} direct fronts");
            assert_eq!(direct == 1, f.front().is_some());
            // a vehicle that left through the exit is directly in front only when no vehicle
            // on the map is
            assert!(
                direct_gone <= 1 && direct + direct_gone <= 1,
                "{rel} tick {tick}"
            );
            steps += 1;
        });
    }
    assert!(steps > 500, "{steps} steps checked");
}
