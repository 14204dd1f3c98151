//! Labels on constructed world states of the bundled map (two lanes for 70 m, the right one
//! ending; lane "right" usable up to x ≈ 47.8 m; merge point x = 70 m on the continuing lane).

use std::path::{Path, PathBuf};

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{EgoAction, MacroAction, ScenarioFile, SourceText};
use rulesim_world::observation::{LabelFrame, LabelNeeds, LabelParams};
use rulesim_world::{AgentId, Episode, Label, build_episode};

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

/// An episode with agents `(id, x, y, v)`, all heading +x, 4 m x 1.8 m; agent 1 is the ego.
fn world_of(agents: &[(u32, f64, f64, f64)]) -> Episode {
    let sized: Vec<_> = agents
        .iter()
        .map(|&(i, x, y, v)| (i, x, y, v, 1.8))
        .collect();
    world_sized(&sized)
}

/// [`world_of`] with a width per agent: `(id, x, y, v, width)`.
fn world_sized(agents: &[(u32, f64, f64, f64, f64)]) -> Episode {
    let mut t = String::from(
        "format = \"rulesim-scenario\"\nversion = 1\nname = \"labels\"\nmap = \"m.toml\"\nego = 1\n\
         [goal]\npolygon = [[107.0, -6.0], [119.0, -6.0], [119.0, 6.0], [107.0, 6.0]]\n",
    );
    for (id, x, y, v, width) in agents {
        t.push_str(&format!(
            "[[agents]]\nid = {id}\nlength = 4.0\nwidth = {width}\nstart = {{ x = {x}, y = {y}, theta = 0.0, v = {v} }}\n"
        ));
    }
    let sc = ScenarioFile::parse(&SourceText::new("s.toml", t)).unwrap();
    build_episode(&map(), &sc, 0, SimParams::default()).unwrap()
}

fn frame(e: &Episode) -> LabelFrame {
    let mut f = LabelFrame::new();
    f.compute(
        e.world(),
        LabelNeeds {
            distance: true,
            collide: true,
            near_limit: f64::INFINITY,
            follower: true,
        },
    );
    f
}

fn get(f: &LabelFrame, l: Label, agent: u32) -> bool {
    f.value(l, Some(AgentId(agent)), &LabelParams::default())
        .unwrap()
}

fn ego(f: &LabelFrame, l: Label) -> bool {
    f.ego(l, &LabelParams::default()).unwrap()
}

const RIGHT_Y: f64 = -2.975;

#[test]
fn ego_in_the_ending_lane() {
    // ego right lane x=20; 2 right lane ahead x=30 (direct front); 3 right lane x=40 (ahead,
    // not direct); 4 left lane x=22 (left, near); 5 down lane x=90 (merged); 6 right lane
    // x=42 (at its lane end: front bumper 44 m, usable end ≈ 47.8 m)
    let e = world_of(&[
        (1, 20.0, RIGHT_Y, 8.0),
        (2, 30.0, RIGHT_Y, 8.0),
        (3, 37.0, RIGHT_Y, 8.0),
        (4, 22.0, 0.0, 8.0),
        (5, 90.0, 0.0, 8.0),
        (6, 42.0, -2.6, 8.0),
    ]);
    let f = frame(&e);
    assert_eq!(f.agents().len(), 5);
    assert!(get(&f, Label::InDirectFront, 2));
    assert!(!get(&f, Label::InDirectFront, 3));
    assert!(
        !get(&f, Label::InDirectFront, 4),
        "other lane is never direct front"
    );
    assert!(get(&f, Label::Behind, 2) && get(&f, Label::Behind, 3));
    assert!(!get(&f, Label::Front, 2));
    // 4 overlaps the ego longitudinally: neither behind nor in front
    assert!(!get(&f, Label::Behind, 4) && !get(&f, Label::Front, 4));
    assert!(get(&f, Label::Left, 4) && !get(&f, Label::Right, 4));
    assert!(!get(&f, Label::Left, 2) && !get(&f, Label::Right, 2));
    // lateral gap between ego (y -2.975 ± 0.9) and 4 (0 ± 0.9): 1.175 m < 2 m
    assert!(get(&f, Label::Near, 4));
    assert!(!get(&f, Label::Near, 3));
    assert!(get(&f, Label::Merged, 5) && !get(&f, Label::Merged, 4));
    assert!(!ego(&f, Label::MergedEgo));
    // at_lane_end measures from the front bumper to the end of k's corridor (BARK's
    // LengthUntilEnd): the ending lane's corridor is 70 m long
    let within = |m: f64| {
        LabelParams::default()
            .with("lane_end_distance_m", m)
            .unwrap()
    };
    let at_end = |id: u32, m: f64| {
        f.value(Label::AtLaneEnd, Some(AgentId(id)), &within(m))
            .unwrap()
    };
    assert!(
        at_end(6, 30.0),
        "6's front bumper at 44 m is 26 m before 70 m"
    );
    assert!(!at_end(6, 20.0));
    assert!(
        !at_end(2, 30.0),
        "2's front bumper at 32 m is 38 m before 70 m"
    );
    assert!(at_end(2, 55.0), "the zipper rule's 55 m");
    assert!(!at_end(4, 55.0), "the continuing corridor is 125 m long");
    // as in BARK, the map's edge at an exit counts as the corridor's end: 5's front bumper
    // at 92 m is 33 m before 125 m
    assert!(at_end(5, 35.0) && !at_end(5, 30.0));
    assert!(!ego(&f, Label::Collide));
    assert!(!ego(&f, Label::LaneChange));
    // direct front 2: gap 6 m at equal 8 m/s is unsafe for δ = 1 s, a = -7.84 m/s²
    assert_eq!(f.front().map(|v| v.id.get()), Some(2));
    assert!(!ego(&f, Label::SdFront));
}

#[test]
fn ego_in_the_continuing_lane() {
    // ego left x=50; 2 right lane x=40 (right of the ego, behind it); 3 down lane x=75
    // (merged, direct front: the continuing corridor holds both lanes); 4 down lane x=100 (merged)
    let e = world_of(&[
        (1, 50.0, 0.0, 9.0),
        (2, 40.0, -2.5, 9.0),
        (3, 75.0, 0.0, 9.0),
        (4, 100.0, 0.0, 9.0),
    ]);
    let f = frame(&e);
    assert!(get(&f, Label::Right, 2) && !get(&f, Label::Left, 2));
    assert!(
        get(&f, Label::Front, 2),
        "ego rear 48 m is ahead of 2's front 42 m"
    );
    assert!(get(&f, Label::InDirectFront, 3) && !get(&f, Label::InDirectFront, 4));
    assert!(get(&f, Label::Merged, 3) && get(&f, Label::Merged, 4));
    assert!(!ego(&f, Label::MergedEgo));
    // gap 21 m at 9 m/s both: d0 = 9 + 81/15.68 = 14.2 m -> safe
    assert!(ego(&f, Label::SdFront));
    // a longer reaction time makes the same gap unsafe
    let slow = LabelParams::default()
        .with("sd_reaction_time_s", 2.5)
        .unwrap();
    assert!(!f.ego(Label::SdFront, &slow).unwrap());
}

#[test]
fn merged_ego_past_the_merge_point_and_no_front_is_safe() {
    let e = world_of(&[(1, 72.5, 0.0, 9.0), (2, 60.0, 0.0, 9.0)]);
    let f = frame(&e);
    assert!(ego(&f, Label::MergedEgo));
    assert!(!get(&f, Label::Merged, 2));
    assert!(f.front().is_none());
    assert!(ego(&f, Label::SdFront), "no vehicle in front: safe");
    assert!(!get(&f, Label::Behind, 2) && get(&f, Label::Front, 2));
}

#[test]
fn missing_labels_are_none_not_false() {
    let e = world_of(&[(1, 20.0, 0.0, 8.0), (2, 40.0, 0.0, 8.0)]);
    let f = frame(&e);
    let p = LabelParams::default();
    assert_eq!(
        f.value(Label::Behind, Some(AgentId(99)), &p),
        None,
        "unknown agent"
    );
    assert_eq!(
        f.value(Label::Behind, None, &p),
        None,
        "agent label without agent"
    );
    assert_eq!(
        f.value(Label::SdFront, Some(AgentId(2)), &p),
        None,
        "ego label with agent"
    );
}

#[test]
fn collide_and_lane_change_follow_the_ego() {
    // touching boxes
    let e = world_of(&[(1, 20.0, 0.0, 8.0), (2, 25.0, 0.0, 0.0)]);
    let mut e2 = e.clone();
    // ego at 8 m/s hits the standing vehicle 1 m ahead within a step
    e2.step(&EgoAction::Macro(MacroAction::KeepAccel0)).unwrap();
    assert!(ego(&frame(&e2), Label::Collide));
    assert!(!ego(&frame(&e), Label::Collide));

    // a lane change from the right lane: lane_change is true exactly at the step whose
    // state has the ego's centre in the other lane
    let mut e = world_of(&[(1, 10.0, RIGHT_Y, 8.0)]);
    let mut changed_at = Vec::new();
    for _ in 0..20 {
        e.step(&EgoAction::Macro(MacroAction::ChangeLeft)).unwrap();
        if ego(&frame(&e), Label::LaneChange) {
            changed_at.push(e.world().tick());
        }
    }
    assert_eq!(changed_at.len(), 1, "one crossing, at {changed_at:?}");
}

#[test]
fn direct_front_needs_the_centre_in_the_lane() {
    // ego left x=20; 2 straddles the lane line at x=35 with its centre in the right lane
    // (y = -1.6: 0.2 m outside the left lane, its box overlapping it by 0.7 m); 3 is in the
    // left lane further ahead at x=50. IDM brakes for 2; the labels (BARK's GetAgentInFront)
    // see 3 directly in front.
    let e = world_of(&[
        (1, 20.0, 0.0, 8.0),
        (2, 35.0, -1.6, 8.0),
        (3, 50.0, 0.0, 8.0),
    ]);
    let w = e.world();
    let ei = w.ego_index();
    let leader = w
        .leader_on(ei, w.ego_corridor())
        .map(|(j, _)| w.vehicles()[j].id);
    assert_eq!(leader, Some(AgentId(2)), "IDM's leader");
    let f = frame(&e);
    assert!(get(&f, Label::InDirectFront, 3) && !get(&f, Label::InDirectFront, 2));
    assert_eq!(f.front().map(|v| v.id.get()), Some(3));
}

#[test]
fn a_vehicle_cutting_in_beside_the_ego_is_a_safe_distance() {
    // two 1.6 m wide vehicles side by side in the 2.8 m left lane (ego at y = 0.45, 2 at
    // y = -1.3, 0.15 m apart): 2's centre is 1 m ahead of the ego's and inside the lane, so it
    // is directly in front with a negative gap (the boxes overlap longitudinally): safe, as in
    // BARK
    let e = world_sized(&[(1, 20.0, 0.45, 8.0, 1.6), (2, 21.0, -1.3, 8.0, 1.6)]);
    let f = frame(&e);
    let front = f.front().expect("2 is directly in front");
    assert_eq!(front.id, AgentId(2));
    assert!(front.gap < 0.0, "gap {}", front.gap);
    assert!(ego(&f, Label::SdFront));
    // a small positive gap is unsafe
    let e = world_of(&[(1, 20.0, 0.0, 8.0), (2, 25.0, 0.0, 8.0)]);
    let f = frame(&e);
    assert!(f.front().unwrap().gap > 0.0);
    assert!(!ego(&f, Label::SdFront));
}

#[test]
fn an_unsafe_start_is_a_safe_distance_violation_at_tick_0() {
    // the ego starts 3 m behind its leader at 10 m/s
    let e = world_of(&[(1, 20.0, 0.0, 10.0), (2, 27.0, 0.0, 10.0)]);
    let book = std::sync::Arc::new(
        rulesim_world::RuleBook::load(&SourceText::new(
            "merge.toml",
            std::fs::read_to_string(root().join("scenarios/rules/merge.toml")).unwrap(),
        ))
        .unwrap(),
    );
    let e = e.with_rules(book).unwrap();
    let ltl = e.ltl().unwrap();
    let first = &ltl.events()[0];
    assert_eq!((first.rule.as_str(), first.tick), ("safe_distance", 0));
    let (_, sd) = ltl
        .named_tallies()
        .find(|(n, _)| *n == "safe_distance")
        .unwrap();
    assert_eq!((sd.count, sd.first_tick), (1, Some(0)));
}

/// `sd_rear` (docs/ARCHITECTURE.md, "Adding a label"): the ego's follower in its lane keeps a
/// safe distance to the ego, the follower braking with `sd_decel_rear`.
#[test]
fn sd_rear_is_the_followers_safe_distance() {
    // ego left lane x=50 at 8 m/s; 2 right behind it at x=44 and 12 m/s: gap 2 m, unsafe
    let f = frame(&world_of(&[(1, 50.0, 0.0, 8.0), (2, 44.0, 0.0, 12.0)]));
    assert_eq!(f.rear().map(|v| (v.id.get(), v.gap)), Some((2, 2.0)));
    assert!(!ego(&f, Label::SdRear));
    assert!(ego(&f, Label::SdFront), "nobody in front");
    // 2 at x=10: gap 36 m, d0 = 12 + 144/15.68 = 21.2 m, safe
    let f = frame(&world_of(&[(1, 50.0, 0.0, 8.0), (2, 10.0, 0.0, 12.0)]));
    assert!(ego(&f, Label::SdRear));
    // with a follower that brakes at 2 m/s² only, 36 m at 12 m/s is not enough
    let weak = LabelParams::default().with("sd_decel_rear", -2.0).unwrap();
    assert!(!f.ego(Label::SdRear, &weak).unwrap());
    // no follower in the ego's lane (2 in the other lane): safe
    let f = frame(&world_of(&[(1, 50.0, 0.0, 8.0), (2, 30.0, RIGHT_Y, 12.0)]));
    assert!(f.rear().is_none() && ego(&f, Label::SdRear));
    // a frame computed without the follower need has none
    let mut g = LabelFrame::new();
    g.compute(
        world_of(&[(1, 50.0, 0.0, 8.0), (2, 44.0, 0.0, 12.0)]).world(),
        LabelNeeds::default(),
    );
    assert!(g.rear().is_none());
}

#[test]
fn labels_from_another_agents_perspective() {
    // ego 1 in the left lane; 2 in the right (ending) lane beside and 6 m ahead of it; 3
    // ahead of 2 in the right lane
    let e = world_of(&[
        (1, 20.0, 0.0, 8.0),
        (2, 26.0, RIGHT_Y, 8.0),
        (3, 34.0, RIGHT_Y, 8.0),
    ]);
    let w = e.world();
    let needs = LabelNeeds {
        distance: true,
        collide: true,
        near_limit: f64::INFINITY,
        follower: true,
    };
    // the ego's own perspective is `compute`'s, field for field
    let mut a = LabelFrame::new();
    a.compute_as(w, needs, w.ego_index(), w.prev_ego_corridor());
    let b = frame(&e);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // from 2's: 3 is directly in front, the ego (1) is to its left and behind it
    let i2 = w.index_of(AgentId(2)).unwrap();
    let mut f = LabelFrame::new();
    f.compute_as(w, needs, i2, w.vehicles()[i2].corridor);
    let ids: Vec<u32> = f.agents().iter().map(|a| a.id.get()).collect();
    assert_eq!(
        ids,
        vec![1, 3],
        "every agent but 2 itself, the ego included"
    );
    assert!(get(&f, Label::InDirectFront, 3));
    assert!(!get(&f, Label::InDirectFront, 1));
    assert!(get(&f, Label::Left, 1) && !get(&f, Label::Right, 1));
    assert!(get(&f, Label::Front, 1), "2 is in front of the ego");
    assert_eq!(f.front().map(|v| v.id), Some(AgentId(3)));
    assert!(!ego(&f, Label::MergedEgo));
    // and from the ego's, 2 is to its right and ahead
    assert!(get(&b, Label::Right, 2) && get(&b, Label::Behind, 2));
}
