//! Integration tests of the world model on the bundled map and hand-made scenarios.

use std::path::{Path, PathBuf};

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{BehaviorSpec, EgoAction, MacroAction, Outcome, ScenarioFile, SourceText};
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner};
use rulesim_world::episode::{ErrorSource, ScenarioError};
use rulesim_world::{AgentId, Episode, Policy, build_episode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn map() -> MapFile {
    let p = root().join("scenarios/maps/merging_mt.toml");
    MapFile::parse(&SourceText::new(
        "merging_mt.toml",
        std::fs::read_to_string(p).unwrap(),
    ))
    .unwrap()
}

fn scenario_text(name: &str) -> String {
    std::fs::read_to_string(root().join("scenarios/hand").join(name)).unwrap()
}

fn build(text: &str, seed: u64) -> Result<Episode, ScenarioError> {
    let sc = ScenarioFile::parse(&SourceText::new("s.toml", text)).unwrap();
    build_episode(&map(), &sc, seed, SimParams::default())
}

fn hand_scenarios() -> Vec<(String, String)> {
    let mut v: Vec<_> = std::fs::read_dir(root().join("scenarios/hand"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn digests(mut e: Episode, planner: &mut dyn Policy) -> Vec<u64> {
    let mut d = vec![e.world().digest()];
    e.run(planner, &mut |_, _, r, _| d.push(r.digest));
    d
}

#[test]
fn the_bundled_set_has_about_ten_valid_scenarios() {
    let all = hand_scenarios();
    assert!(all.len() >= 10, "{} scenarios", all.len());
    for (name, text) in all {
        build(&text, 0).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn same_scenario_and_seed_give_the_same_digests() {
    for (name, text) in hand_scenarios() {
        let a = digests(build(&text, 5).unwrap(), &mut MobilPlanner::default());
        let b = digests(build(&text, 5).unwrap(), &mut MobilPlanner::default());
        assert_eq!(a, b, "{name}");
        assert!(a.len() > 10, "{name}: only {} ticks", a.len());
    }
}

#[test]
fn the_seed_matters_only_where_drivers_are_noisy() {
    let noisy = scenario_text("hand_10_noisy_drivers.toml");
    let a = digests(build(&noisy, 1).unwrap(), &mut IdmPlanner);
    let b = digests(build(&noisy, 2).unwrap(), &mut IdmPlanner);
    assert_eq!(a[0], b[0], "the initial state does not depend on the seed");
    assert_ne!(a, b, "noisy drivers follow the seed");
    let plain = scenario_text("hand_03_zipper.toml");
    assert_eq!(
        digests(build(&plain, 1).unwrap(), &mut IdmPlanner),
        digests(build(&plain, 2).unwrap(), &mut IdmPlanner)
    );
}

/// rulesim's first traffic rules (the rulesim profile's `behavior`, `grids/paper-rulesim.toml`).
const RULESIM_TRAFFIC: &str = "{ cut_in_check = true, lane_end = \"bumper\", idm_leader = \"overlap\", lane_change_targets = \"longer\", tracking = \"pursuit\" }";

fn build_with(text: &str, seed: u64, defaults: &str) -> Episode {
    let mut sc = ScenarioFile::parse(&SourceText::new("s.toml", text)).unwrap();
    let d: BehaviorSpec = toml::from_str(&format!("b = {defaults}"))
        .map(|t: std::collections::BTreeMap<String, BehaviorSpec>| t["b"].clone())
        .unwrap();
    // the scenario's own keys (its top-level defaults already merged in) win
    for a in &mut sc.agents {
        let a = a.get_mut();
        a.behavior = std::mem::take(&mut a.behavior).or(&d);
    }
    build_episode(&map(), &sc, seed, SimParams::default()).unwrap()
}

/// What the other vehicles that start on the ending lane did over the bundled set, with the ego
/// driven like the others.
#[derive(Debug, Default)]
struct RampStats {
    on_ramp: usize,
    merged: usize,
    /// Vehicles whose front passed the usable lane end while tracking the ending lane.
    passed_end: usize,
    collisions: usize,
}

fn ramp_stats(defaults: &str) -> RampStats {
    let mut st = RampStats::default();
    for (_, text) in hand_scenarios() {
        let mut e = build_with(&text, 0, defaults);
        let road = e.world().road_arc().clone();
        let ramp = road.corridor_of(road.lane_by_id("right").unwrap());
        let main = road.corridor_of(road.lane_by_id("left").unwrap());
        let lane_end = road.corridors[usize::from(ramp)].lane_end().unwrap();
        let starters: Vec<u32> = e
            .world()
            .vehicles()
            .iter()
            .chain(e.world().pending())
            .filter(|v| v.corridor == ramp && v.id != e.world().ego_id())
            .map(|v| v.id.get())
            .collect();
        let mut changed = std::collections::BTreeSet::new();
        let mut passed = std::collections::BTreeSet::new();
        let mut planner = MobilPlanner::default();
        e.run(&mut planner, &mut |_, _, _, ep| {
            let w = ep.world();
            for (i, v) in w.vehicles().iter().enumerate() {
                if !starters.contains(&v.id.get()) {
                    continue;
                }
                if v.corridor == main {
                    changed.insert(v.id);
                } else if w.frame(i, ramp).s + v.length / 2.0 > lane_end + 0.05 {
                    passed.insert(v.id);
                }
            }
        });
        st.merged += changed.len();
        st.passed_end += passed.len();
        st.on_ramp += starters.len();
        st.collisions += e.evaluators().others_collisions.len();
    }
    st
}

/// Across the bundled set with rulesim's first traffic rules: every other vehicle that started
/// on the ending lane either changed into the continuing lane or is still waiting before the
/// lane end, none passed the lane end, and the others never collide.
#[test]
fn others_merge_before_the_lane_end_without_collisions_with_rulesims_traffic_rules() {
    let st = ramp_stats(RULESIM_TRAFFIC);
    // a few may still wait at the lane end when the episode ends (the ego reached its goal)
    assert!(st.on_ramp >= 20, "{st:?}");
    // BARK's lane-change decision measures centre distances, so in hand_08's crawling queue
    // (4.8 m bumper gaps on the continuing lane) a 4.2 m vehicle waits for a larger gap: four
    // of its six ramp vehicles are still queued when the 30 s are up
    assert!(st.merged * 4 >= st.on_ramp * 3, "{st:?}");
    assert_eq!((st.passed_end, st.collisions), (0, 0), "{st:?}");
}

/// With BARK's traffic rules (the defaults) most ramp vehicles still merge, but BARK's drivers
/// cut in without a physical check, follow a merging vehicle only once its centre is in their
/// lane and abort a change when no lane passes the filter, so some collide or overrun the lane
/// end. Measured on this version: 14 of 21 merge, 1 overruns the end, 5 collisions (rulesim's
/// rules: 16, 0, 0; BARK's with the overlap leader alone: 19 merge, 4 collisions).
#[test]
fn barks_traffic_rules_merge_most_ramp_vehicles_but_do_collide() {
    let bark = ramp_stats("{}");
    let ours = ramp_stats(RULESIM_TRAFFIC);
    assert_eq!(bark.on_ramp, ours.on_ramp);
    assert!(bark.merged * 3 >= bark.on_ramp * 2, "{bark:?}");
    assert!(
        bark.collisions > ours.collisions,
        "BARK's drivers collide more: {bark:?} vs {ours:?}"
    );
}

#[test]
fn a_vehicle_brakes_for_the_end_of_its_lane_when_it_cannot_merge() {
    // the left lane is blocked by a standing queue; the right-lane vehicle must stop in time
    let mut text = String::from(
        r#"format = "rulesim-scenario"
version = 1
name = "blocked"
map = "m.toml"
ego = 10
[goal]
polygon = [[107.0, -6.0], [119.0, -6.0], [119.0, 6.0], [107.0, 6.0]]
[[agents]]
id = 2
length = 4.0
width = 1.8
start = { lane = "right", s = 5.0, v = 10.0 }
"#,
    );
    for k in 0..12 {
        text.push_str(&format!("[[agents]]\nid = {}\nlength = 4.0\nwidth = 1.8\nstart = {{ lane = \"left\", s = {}.0, v = 0.0 }}\nbehavior = {{ v0 = 0.01 }}\n", 10 + k, 3 + 5 * k));
    }
    let mut e = build(&text, 0).unwrap();
    let road = e.world().road_arc().clone();
    let ramp = road.corridor_of(road.lane_by_id("right").unwrap());
    let lane_end = road.corridors[usize::from(ramp)].lane_end().unwrap();
    let mut last = (0.0, 0.0);
    // the ego is the first vehicle of the standing queue and keeps standing
    let mut hold = ConstantPlanner;
    e.run(&mut hold, &mut |_, _, _, ep| {
        let w = ep.world();
        let i = w.index_of(AgentId(2)).unwrap();
        let v = &w.vehicles()[i];
        assert_eq!(v.corridor, ramp, "it cannot merge into the standing queue");
        let front = w.frame(i, ramp).s + v.length / 2.0;
        assert!(
            front <= lane_end,
            "front bumper at {front} beyond the lane end {lane_end}"
        );
        last = (front, v.state.v);
    });
    assert_eq!(e.outcome(), Some(Outcome::Timeout));
    assert!(last.1 < 0.3, "still moving at {} m/s", last.1);
    assert!(
        lane_end - last.0 < 3.0,
        "stopped {} m before the lane end",
        lane_end - last.0
    );
}

#[test]
fn outcomes_goal_collision_off_road_timeout() {
    let free = scenario_text("hand_09_side_by_side.toml");
    let mut e = build(&free, 0).unwrap();
    e.run(&mut IdmPlanner, &mut |_, _, _, _| {});
    assert_eq!(e.outcome(), Some(Outcome::Goal));
    assert!(e.evaluators().goal_tick.is_some());

    let slow = scenario_text("hand_06_slow_leader.toml");
    let mut e = build(&slow, 0).unwrap();
    e.run(&mut ConstantPlanner, &mut |_, _, _, _| {});
    assert_eq!(e.outcome(), Some(Outcome::Collision));
    assert_eq!(e.evaluators().collision.map(|c| c.0), Some(2));

    let ramp = scenario_text("hand_01_single_merge.toml");
    let mut e = build(&ramp, 0).unwrap();
    e.run(&mut ConstantPlanner, &mut |_, _, _, _| {});
    assert_eq!(
        e.outcome(),
        Some(Outcome::OffRoad),
        "keeping the ending lane leaves the road"
    );

    let mut e = build(&ramp, 0).unwrap();
    e.run(&mut IdmPlanner, &mut |_, _, _, _| {});
    assert_eq!(
        e.outcome(),
        Some(Outcome::Timeout),
        "gap keeping waits at the lane end"
    );
    assert_eq!(e.world().tick(), 150);
    assert!((e.world().time() - 30.0).abs() < 1e-9);
}

#[test]
fn agents_enter_at_their_tick_and_leave_at_the_exit() {
    let text = scenario_text("hand_05_late_entries.toml");
    let mut e = build(&text, 0).unwrap();
    assert_eq!(e.world().vehicles().len(), 2);
    assert_eq!(e.world().pending().len(), 4);
    let mut counts = Vec::new();
    e.run(&mut MobilPlanner::default(), &mut |tick, _, _, ep| {
        let w = ep.world();
        counts.push((tick + 1, w.vehicles().len() + w.exited() as usize))
    });
    assert!(counts.iter().any(|&(t, n)| t == 10 && n == 3), "{counts:?}");
    assert!(counts.iter().any(|&(t, n)| t == 40 && n == 6), "{counts:?}");
    assert!(
        e.evaluators().others_exited >= 1,
        "vehicle 2 reaches the exit within the episode"
    );
}

#[test]
fn a_finished_episode_refuses_more_steps_and_bad_raw_controls_are_errors() {
    let text = scenario_text("hand_09_side_by_side.toml");
    let mut e = build(&text, 0).unwrap();
    let bad = EgoAction::Raw {
        accel: f64::NAN,
        steer: 0.0,
    };
    assert!(e.step(&bad).is_err());
    assert_eq!(
        e.world().tick(),
        0,
        "a refused action does not advance the world"
    );
    e.run(&mut IdmPlanner, &mut |_, _, _, _| {});
    assert!(e.step(&EgoAction::Macro(MacroAction::KeepAccel0)).is_err());
}

fn err_of(text: &str) -> ScenarioError {
    build(text, 0).expect_err("expected an error")
}

#[test]
fn scenario_errors_name_the_agent_and_what_was_expected() {
    let base = scenario_text("hand_09_side_by_side.toml");
    let e = err_of(&base.replace("lane = \"right\"", "lane = \"rigth\""));
    assert_eq!(e.file, ErrorSource::Scenario);
    assert!(
        e.message
            .contains("start.lane 'rigth' is not a lane of the map (known: left, right, down)"),
        "{e}"
    );
    assert!(e.span.is_some());
    let e = err_of(&base.replace("lane = \"right\", s = 20.0", "lane = \"left\", s = 22.0"));
    assert!(e.message.contains("overlaps agent 1"), "{e}");
    let e = err_of(&base.replace("lane = \"right\", s = 20.0", "lane = \"right\", s = 95.0"));
    assert!(e.message.contains("outside lane 'right'"), "{e}");
    let e = err_of(&base.replace(
        "lane = \"right\", s = 20.0",
        "lane = \"right\", s = 20.0, d = -1.2",
    ));
    assert!(
        e.message.contains("does not lie on the drivable area"),
        "{e}"
    );
    let e = err_of(&base.replace("id = 1\n", "id = 1\nentry_tick = 3\n"));
    assert!(e.message.contains("must enter at tick 0"), "{e}");
}

#[test]
fn the_cut_in_check_is_off_by_default_as_barks_decision_and_can_be_switched_on() {
    // a slow vehicle on the ending lane with a fast follower close behind on the other lane:
    // the follower could not stop for a cut-in
    let scenario = |behavior: &str| {
        format!(
            r#"format = "rulesim-scenario"
version = 1
name = "cut-in"
map = "m.toml"
ego = 3
[goal]
polygon = [[107.0, -6.0], [119.0, -6.0], [119.0, 6.0], [107.0, 6.0]]
[[agents]]
id = 2
length = 4.0
width = 1.8
start = {{ lane = "right", s = 40.0, v = 5.0 }}
{behavior}
[[agents]]
id = 3
length = 4.0
width = 1.8
start = {{ lane = "left", s = 34.0, v = 12.0 }}
"#
        )
    };
    let check = |behavior: &str| {
        let e = build(&scenario(behavior), 0).unwrap();
        let w = e.world();
        let main = w.road().corridor_of(w.road().lane_by_id("left").unwrap());
        w.change_safe(w.index_of(AgentId(2)).unwrap(), main)
    };
    assert!(
        check(""),
        "by default only BARK's filter and MOBIL decide, as in the reference"
    );
    assert!(
        !check("behavior = { cut_in_check = true }"),
        "switched on, a cut-in the follower cannot stop for is refused"
    );
    assert!(check("behavior = { cut_in_check = false }"));
    // far enough ahead the check passes either way
    let far = scenario("behavior = { cut_in_check = true }")
        .replace("s = 34.0, v = 12.0", "s = 5.0, v = 12.0");
    let e = build(&far, 0).unwrap();
    let w = e.world();
    let main = w.road().corridor_of(w.road().lane_by_id("left").unwrap());
    assert!(w.change_safe(w.index_of(AgentId(2)).unwrap(), main));
}

/// A lone ego on the ending lane (or a second vehicle there), the rest of the scenario fixed.
fn lone(ego_behavior: &str, other: &str) -> String {
    format!(
        r#"format = "rulesim-scenario"
version = 1
name = "lone"
map = "m.toml"
ego = 1
[goal]
polygon = [[107.0, -6.0], [119.0, -6.0], [119.0, 6.0], [107.0, 6.0]]
[[agents]]
id = 1
length = 4.0
width = 1.8
start = {{ lane = "right", s = 10.0, v = 8.0 }}
{ego_behavior}
{other}"#
    )
}

#[test]
fn a_chosen_lane_change_holds_under_keep_lane_actions_as_barks_macro_actions() {
    // one edge of ChangeLeft, then keep-lane actions: BARK's macro actions keep the target
    // lane (the change completes); "revert" tracks the lane of the centre (it steers back)
    let lane_after = |behavior: &str| {
        let mut e = build(&lone(behavior, ""), 0).unwrap();
        let left = MacroAction::ChangeLeft;
        for _ in 0..3 {
            e.step(&EgoAction::Macro(left)).unwrap();
        }
        for _ in 0..20 {
            e.step(&EgoAction::Macro(MacroAction::KeepAccel0)).unwrap();
        }
        let w = e.world();
        w.road().lanes[usize::from(w.lane_of(w.ego_index()))]
            .id
            .clone()
    };
    assert_eq!(lane_after(""), "left", "the default holds the change");
    assert_eq!(
        lane_after("behavior = { ego_lane_change = \"hold\" }"),
        "left"
    );
    assert_eq!(
        lane_after("behavior = { ego_lane_change = \"revert\" }"),
        "right",
        "revert steers back into the lane of the centre"
    );
    // gap keeping returns the target to the centre's lane
    let mut e = build(&lone("", ""), 0).unwrap();
    e.step(&EgoAction::Macro(MacroAction::ChangeLeft)).unwrap();
    for _ in 0..20 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
    }
    let w = e.world();
    assert_eq!(
        w.road().lanes[usize::from(w.lane_of(w.ego_index()))].id,
        "right"
    );
}

#[test]
fn the_lane_end_stop_is_barks_point_before_the_end_or_the_bumper_rule() {
    use rulesim_world::behavior::{Lead, idm_accel};
    // agent 2 on the ending lane (70.04 m long, usable until about 47.8 m) at s = 40, 8 m/s
    let accel = |behavior: &str| {
        let other = format!(
            "[[agents]]\nid = 2\nlength = 4.0\nwidth = 1.8\nstart = {{ lane = \"right\", s = 40.0, v = 8.0 }}\n{behavior}\n"
        );
        let sc =
            lone("", &other).replace("lane = \"right\", s = 10.0", "lane = \"left\", s = 10.0");
        let e = build(&sc, 0).unwrap();
        let w = e.world();
        let i = w.index_of(AgentId(2)).unwrap();
        let c = w.vehicles()[i].corridor;
        let cor = &w.road().corridors[usize::from(c)];
        let s = w.frame(i, c).s;
        let bumper_gap = cor.lane_end().unwrap() - (s + 2.0);
        (
            w.idm_accel_on(i, c),
            w.vehicles()[i].params,
            cor.length() - s,
            bumper_gap,
        )
    };
    // BARK's rule: a standing obstacle `stop` m before the corridor's end (70 m), the gap from
    // the centre, seen within `within` m
    let (a, p, rem, _) =
        accel("behavior = { lane_end_stop_m = 5.0, lane_end_brake_within_m = 60.0 }");
    let want = idm_accel(
        &p.idm,
        8.0,
        Some(Lead {
            gap: rem - 5.0,
            v: 0.0,
        }),
    );
    assert_eq!(a, want);
    let (far, p, _, _) =
        accel("behavior = { lane_end_stop_m = 5.0, lane_end_brake_within_m = 10.0 }");
    assert_eq!(
        far,
        idm_accel(&p.idm, 8.0, None),
        "beyond `within` the end is not seen"
    );
    // the default: 25 m before the end, within 60 m
    let (a, p, rem, _) = accel("");
    assert_eq!(
        a,
        idm_accel(
            &p.idm,
            8.0,
            Some(Lead {
                gap: rem - 25.0,
                v: 0.0
            })
        )
    );
    // rulesim's first rule: the usable end from the front bumper, always seen
    let (bumper, p, _, gap) = accel("behavior = { lane_end = \"bumper\" }");
    assert_eq!(bumper, idm_accel(&p.idm, 8.0, Some(Lead { gap, v: 0.0 })));
    assert!(gap < 6.0, "the usable end is a few metres ahead: {gap}");
}

/// The ego out of the way (on the lane after the merge) and agents 2 (with `behavior`) and 3 at
/// the given starts.
fn two_others(start2: &str, behavior: &str, start3: &str) -> String {
    lone(
        "",
        &format!(
            "[[agents]]\nid = 2\nlength = 4.0\nwidth = 1.8\nstart = {{ {start2} }}\n{behavior}\n\
             [[agents]]\nid = 3\nlength = 4.0\nwidth = 1.8\nstart = {{ {start3} }}\n"
        ),
    )
    .replace("lane = \"right\", s = 10.0", "lane = \"down\", s = 30.0")
}

#[test]
fn the_idm_follows_barks_agent_in_front_or_any_occupant() {
    // agent 2 on the continuing lane at s = 20; agent 3 ahead at s = 30 on the ending lane, its
    // centre 1.2 m towards the continuing lane (2.8 m lanes): its box reaches 0.7 m into agent
    // 2's lane, its centre stays outside it
    let sc = |behavior: &str| {
        two_others(
            "lane = \"left\", s = 20.0, v = 8.0",
            behavior,
            "lane = \"right\", s = 30.0, d = 1.2, v = 8.0",
        )
    };
    let accel = |behavior: &str| {
        let e = build(&sc(behavior), 0).unwrap();
        let w = e.world();
        let i = w.index_of(AgentId(2)).unwrap();
        let c = w.vehicles()[i].corridor;
        let j = w.index_of(AgentId(3)).unwrap();
        assert!(w.occupies(j, c), "agent 3 overlaps agent 2's lane");
        assert!(
            w.front_in_lane(i, c).is_none_or(|(k, _)| k != j),
            "agent 3's centre is not in the lane"
        );
        w.idm_accel_on(i, c)
    };
    let centre = accel("");
    let overlap = accel("behavior = { idm_leader = \"overlap\" }");
    assert!(centre > 0.0, "BARK's leader: a free road ({centre})");
    assert!(
        overlap < centre - 0.5,
        "the overlap rule brakes for the straddling vehicle ({overlap} vs {centre})"
    );
    assert_eq!(accel("behavior = { idm_leader = \"centre\" }"), centre);
}

#[test]
fn barks_lane_change_targets_need_the_minimum_remaining_corridor() {
    // agent 2 on the ending lane at s = 20 behind a standing vehicle, the continuing lane free:
    // MOBIL wants to change. The continuing corridor is 120 m long, so from s = 20 it goes on
    // for about 100 m
    let sc = |behavior: &str| {
        two_others(
            "lane = \"right\", s = 20.0, v = 8.0",
            behavior,
            "lane = \"right\", s = 32.0, v = 0.0",
        )
    };
    let wants = |behavior: &str| {
        let e = build(&sc(behavior), 0).unwrap();
        let w = e.world();
        let i = w.index_of(AgentId(2)).unwrap();
        let own = w.vehicles()[i].corridor;
        let target = w.road().corridor_of(w.road().lane_by_id("left").unwrap());
        let remaining = w.road().corridors[usize::from(target)].length() - w.frame(i, target).s;
        (w.mobil(i).filter(|c| *c != own).is_some(), remaining)
    };
    let (bark, remaining) = wants("");
    assert!(remaining > 60.0 && remaining < 120.0, "{remaining}");
    assert!(bark, "60 m (BARK's default) is available");
    assert!(wants("behavior = { lane_change_targets = \"longer\" }").0);
    let over = format!(
        "behavior = {{ lane_change_min_remaining_m = {} }}",
        remaining + 1.0
    );
    assert!(
        !wants(&over).0,
        "more than the corridor's remaining length: no candidate"
    );
    let under = format!(
        "behavior = {{ lane_change_min_remaining_m = {} }}",
        remaining - 1.0
    );
    assert!(wants(&under).0);
}

#[test]
fn a_joint_step_drives_the_chosen_agents_by_macro_actions_and_no_others_is_a_step() {
    let text = scenario_text("hand_03_zipper.toml");
    let mut a = build(&text, 0).unwrap().world().clone();
    let mut b = a.clone();
    let keep = EgoAction::Macro(MacroAction::KeepAccel0);
    for _ in 0..20 {
        a.step(&keep).unwrap();
        b.step_joint(&keep, &[]).unwrap();
        assert_eq!(a.digest(), b.digest(), "no others: World::step bit for bit");
    }
    // an agent told to brake hard brakes; the others drive as before
    let other = a
        .vehicles()
        .iter()
        .find(|v| v.id != a.ego().id && v.state.v > 3.0)
        .expect("a moving other agent")
        .id;
    let mut c = a.clone();
    let v0 = c.vehicles()[c.index_of(other).unwrap()].state.v;
    c.step_joint(&keep, &[(other, MacroAction::KeepDecel8)])
        .unwrap();
    a.step(&keep).unwrap();
    let oi = c.index_of(other).unwrap();
    assert_eq!(c.vehicles()[oi].last_accel, -8.0);
    assert!(c.vehicles()[oi].state.v < v0 - 1.0, "braked at 8 m/s²");
    assert_eq!(
        c.ego().state,
        a.ego().state,
        "the ego's own step is unchanged"
    );
    // an id not in the world is ignored
    let mut d = a.clone();
    let mut e = a.clone();
    d.step_joint(
        &keep,
        &[(rulesim_world::AgentId(9999), MacroAction::KeepDecel8)],
    )
    .unwrap();
    e.step(&keep).unwrap();
    assert_eq!(d.digest(), e.digest());
}
