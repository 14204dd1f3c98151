//! The planner on constructed situations: the acceptance sanity cases (statistically over
//! seeds), the product state stored in tree nodes, and determinism.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_mcts::{
    MctsConfig, MctsPlanner, MonitorSteps, PredictNeighbours, VariantDef, VariantSet,
};
use rulesim_rules::MonitorState;
use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{EgoAction, MacroAction, ScenarioFile, SourceText};
use rulesim_world::observation::LabelFrame;
use rulesim_world::{Episode, Policy, RuleBook, World, build_episode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(rel: &str) -> SourceText {
    SourceText::new(rel, std::fs::read_to_string(root().join(rel)).unwrap())
}

fn book() -> Arc<RuleBook> {
    Arc::new(RuleBook::load(&read("scenarios/rules/merge.toml")).unwrap())
}

/// An episode with agents `(id, x, y, v)` heading +x; agent 1 is the ego.
fn world_of(agents: &[(u32, f64, f64, f64)]) -> Episode {
    let mut t = String::from(
        "format = \"rulesim-scenario\"\nversion = 1\nname = \"t\"\nmap = \"m.toml\"\nego = 1\n\
         [goal]\npolygon = [[107.0, -6.0], [119.0, -6.0], [119.0, 6.0], [107.0, 6.0]]\n",
    );
    for (id, x, y, v) in agents {
        t.push_str(&format!(
            "[[agents]]\nid = {id}\nlength = 4.2\nwidth = 1.8\nstart = {{ x = {x}, y = {y}, theta = 0.0, v = {v} }}\n"
        ));
    }
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc = ScenarioFile::parse(&SourceText::new("s.toml", t)).unwrap();
    build_episode(&map, &sc, 0, SimParams::default()).unwrap()
}

/// The index of a rule of `b` by name.
fn rule_index(b: &RuleBook, name: &str) -> usize {
    b.rules().iter().position(|r| r.name() == name).unwrap()
}

fn planner(variant: &str, iterations: u32, e: &Episode) -> MctsPlanner {
    let cfg = MctsConfig {
        iterations,
        ..MctsConfig::default()
    };
    MctsPlanner::new(cfg, v(variant), Some(book()), e.goal().clone()).unwrap()
}

/// The ego's acceleration over one step with the planner's action.
fn accel_after(e: &Episode, seed: u64) -> (MacroAction, f64) {
    let mut p = planner("sa-lex", 500, e);
    let a = p.decide(e.world(), seed).unwrap();
    let mut w: World = e.world().clone();
    w.step(&a).unwrap();
    let EgoAction::Macro(m) = a else {
        panic!("MCTS answers macro actions")
    };
    (m, w.ego().last_accel)
}

const SEEDS: u64 = 10;

#[test]
fn free_road_below_the_desired_speed_accelerates() {
    let e = world_of(&[(1, 20.0, 0.0, 8.0)]);
    let up = (0..SEEDS).filter(|&s| accel_after(&e, s).1 > 0.0).count();
    assert!(
        up as u64 >= SEEDS * 8 / 10,
        "accelerated in {up} of {SEEDS}"
    );
}

#[test]
fn a_slower_leader_two_metres_ahead_makes_it_brake() {
    // bumper gap 2 m: centres 6.2 m apart
    let e = world_of(&[(1, 20.0, 0.0, 8.0), (2, 26.2, 0.0, 4.0)]);
    let down = (0..SEEDS).filter(|&s| accel_after(&e, s).1 < 0.0).count();
    assert!(down as u64 >= SEEDS * 8 / 10, "braked in {down} of {SEEDS}");
}

#[test]
fn leaving_the_road_is_penalised_like_a_collision() {
    // the ego in the ending lane where it narrows, at 10 m/s: within one step every action
    // but a change to the left puts its box off the road
    let e = world_of(&[(1, 44.0, -2.55, 10.0)]);
    let mut changed = 0;
    for seed in 0..SEEDS {
        let mut p = planner("sa-lex", 300, &e);
        let a = p.decide(e.world(), seed).unwrap();
        changed += usize::from(a == EgoAction::Macro(MacroAction::ChangeLeft));
        for s in p.search().root_stats() {
            if MacroAction::ALL[s.action] != MacroAction::ChangeLeft {
                // terminal at the first edge with the full collision penalty, every time
                assert_eq!(s.mean[0], -1.0, "{:?}", s);
            }
        }
    }
    assert!(
        changed as u64 >= SEEDS * 8 / 10,
        "changed left in {changed} of {SEEDS}"
    );
}

#[test]
fn node_monitor_states_equal_a_replay_of_the_path() {
    node_states_replay(MonitorSteps::Tick);
}

#[test]
fn node_monitor_states_with_monitors_once_per_edge_equal_a_replay() {
    node_states_replay(MonitorSteps::Edge);
}

/// The world and monitor states stored in tree nodes equal a replay of the node's path from
/// the root, the monitors stepped as `monitor` says; returns nothing, panics on a difference.
fn node_states_replay(monitor: MonitorSteps) {
    // a state with history: 12 steps into the zipper scenario with gap keeping
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc = ScenarioFile::parse(&read("scenarios/hand/hand_03_zipper.toml")).unwrap();
    let mut e = build_episode(&map, &sc, 0, SimParams::default()).unwrap();
    let cfg = MctsConfig {
        iterations: 300,
        monitor,
        ..MctsConfig::default()
    };
    let mut p = MctsPlanner::new(cfg, v("sa-lex-zip-sd"), Some(book()), e.goal().clone()).unwrap();
    for _ in 0..12 {
        let a = p.decide(e.world(), e.world().tick()).unwrap();
        e.step(&a).unwrap();
    }
    p.decide(e.world(), 99).unwrap();
    let b = book();
    let search = p.search();
    let insts = p.model().instances();
    assert!(insts.len() > 3, "{} instances", insts.len());
    let root = search.node_state(0);
    let mut checked = 0;
    for node in (1..search.len()).step_by(7) {
        let path = search.node_path(node);
        assert!(!path.is_empty());
        let mut w = root.world.clone();
        let mut q: Vec<MonitorState> = root.monitors.clone();
        let mut f = LabelFrame::new();
        // an edge is `edge_steps` world steps; the monitors read every one, or the last
        let steps = MctsConfig::default().edge_steps;
        for &a in &path {
            for tick in 1..=steps {
                w.step(&EgoAction::Macro(MacroAction::ALL[a])).unwrap();
                if monitor == MonitorSteps::Edge && tick < steps {
                    continue;
                }
                f.compute(&w, b.needs());
                for (inst, q) in insts.iter().zip(q.iter_mut()) {
                    let m = b.rules()[inst.rule].rule.monitor();
                    m.step(q, b.letter(inst.rule, &f, &inst.tuple));
                }
            }
        }
        let stored = search.node_state(node);
        assert_eq!(
            stored.world.digest(),
            w.digest(),
            "node {node} path {path:?}"
        );
        assert_eq!(stored.monitors, q, "node {node} path {path:?}");
        checked += 1;
    }
    assert!(checked > 20, "{checked} nodes checked");
}

#[test]
fn the_same_seed_gives_the_same_actions() {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc =
        ScenarioFile::parse(&read("scenarios/hand/hand_02_ego_left_merger_ahead.toml")).unwrap();
    let run = |seed: u64| {
        let mut e = build_episode(&map, &sc, seed, SimParams::default())
            .unwrap()
            .with_rules(book())
            .unwrap();
        let mut p = planner("sa-lex-zip", 100, &e);
        let mut actions = Vec::new();
        e.run(&mut p, &mut |_, a, _, _| actions.push(*a));
        (actions, e.world().digest())
    };
    let (a1, d1) = run(5);
    let (a2, d2) = run(5);
    assert_eq!(a1, a2);
    assert_eq!(d1, d2);
    let (a3, _) = run(6);
    assert_ne!(a1, a3, "another seed plans differently");
}

/// Root parallelisation: with two threads the decisions depend only on the seed and the
/// thread count (two planners agree on every decision of an episode, and with the tree
/// statistics of each search); `threads = 1` set explicitly is the single tree of the default.
#[test]
fn two_threads_decide_reproducibly_and_one_thread_is_the_single_tree() {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc =
        ScenarioFile::parse(&read("scenarios/hand/hand_02_ego_left_merger_ahead.toml")).unwrap();
    let run = |threads: u32, seed: u64| {
        let mut e = build_episode(&map, &sc, seed, SimParams::default())
            .unwrap()
            .with_rules(book())
            .unwrap();
        let cfg = MctsConfig {
            iterations: 101,
            threads,
            ..MctsConfig::default()
        };
        let mut p = MctsPlanner::new(cfg, v("sa-lex-zip"), Some(book()), e.goal().clone()).unwrap();
        let mut actions = Vec::new();
        let mut steps = Vec::new();
        for _ in 0..12 {
            let a = p.decide(e.world(), seed + e.world().tick()).unwrap();
            actions.push(a);
            steps.push(p.last_stats().counts);
            e.step(&a).unwrap();
        }
        (actions, steps, e.world().digest())
    };
    let (a1, s1, d1) = run(2, 5);
    let (a2, s2, d2) = run(2, 5);
    assert_eq!(a1, a2);
    assert_eq!(s1, s2);
    assert_eq!(d1, d2);
    // every iteration ran: the two trees' nodes add up to the budget plus two roots (an
    // iteration adds at most one node; with 101 iterations on a fresh tree each adds one)
    assert!(s1.iter().all(|c| c.nodes <= 101 + 2), "{s1:?}");
    let (a3, _, _) = run(3, 5);
    assert_eq!(a3.len(), a1.len());
    // one thread set explicitly: the default search, decision for decision
    let default_cfg = |e: &Episode| {
        MctsPlanner::new(
            MctsConfig {
                iterations: 101,
                ..MctsConfig::default()
            },
            v("sa-lex-zip"),
            Some(book()),
            e.goal().clone(),
        )
        .unwrap()
    };
    let (one, one_steps, one_digest) = run(1, 5);
    let mut e = build_episode(&map, &sc, 5, SimParams::default())
        .unwrap()
        .with_rules(book())
        .unwrap();
    let mut p = default_cfg(&e);
    for (k, want) in one.iter().enumerate() {
        let a = p.decide(e.world(), 5 + e.world().tick()).unwrap();
        assert_eq!(&a, want, "decision {k}");
        assert_eq!(p.last_stats().counts, one_steps[k]);
        e.step(&a).unwrap();
    }
    assert_eq!(e.world().digest(), one_digest);
}

/// Instances whose agents are all absent from the label frame (none in the world, none gone
/// through an exit) read their parts as false, and the model steps without fault: the monitor
/// loop's width comes from the rule, not from the frame's (empty) parts.
#[test]
fn instances_of_absent_agents_read_false() {
    use rulesim_mcts::drive::PlannerInstance;
    use rulesim_mcts::{DriveModel, DriveState, Model};
    let e = world_of(&[(1, 10.0, 0.0, 8.0)]);
    let b = book();
    let sd = rule_index(&b, "safe_distance");
    let zip = rule_index(&b, "zipper");
    let mut m = DriveModel::new(
        MctsConfig::default(),
        v("sa-lex-zip-sd"),
        Some(b.clone()),
        e.goal().clone(),
    )
    .unwrap();
    let elem = |k: &str| {
        m.element_kinds()
            .iter()
            .position(|x| *x == rulesim_mcts::Element::Rule(k.into()))
            .unwrap()
    };
    let (e_sd, e_zip) = (elem("safe_distance"), elem("zipper"));
    m.set_instances(vec![
        PlannerInstance {
            rule: sd,
            element: e_sd,
            tuple: vec![],
        },
        PlannerInstance {
            rule: zip,
            element: e_zip,
            tuple: vec![98, 99],
        },
    ]);
    let sd_rule = &b.rules()[sd].rule;
    let zip_rule = &b.rules()[zip].rule;
    let mut s = DriveState {
        world: e.world().clone(),
        monitors: vec![
            sd_rule.monitor().initial_state(),
            zip_rule.monitor().initial_state(),
        ],
    };
    let mut r = [0.0; rulesim_mcts::search::MAX_ELEMENTS];
    m.step(&mut s, 0, &mut r);
    // the same states as the monitors stepped on the ego's letters with the agents' parts 0
    let frame = {
        let mut f = LabelFrame::new();
        let mut w = e.world().clone();
        let mut q = [
            sd_rule.monitor().initial_state(),
            zip_rule.monitor().initial_state(),
        ];
        let mut pen = [0.0, 0.0];
        for _ in 0..MctsConfig::default().edge_steps {
            w.step(&EgoAction::Macro(MacroAction::ALL[0])).unwrap();
            f.compute(&w, b.needs());
            pen[0] += sd_rule.monitor().step(&mut q[0], b.letter(sd, &f, &[]));
            pen[1] += zip_rule
                .monitor()
                .step(&mut q[1], b.letter(zip, &f, &[98, 99]));
        }
        (q, pen)
    };
    assert_eq!(s.monitors, frame.0.to_vec());
    assert_eq!((r[e_sd], r[e_zip]), (frame.1[0], frame.1[1]));
}

/// `monitor = "edge"` steps the monitors once per edge, on the state where the edge ends;
/// `"tick"` after each of its world steps. Here the ego follows a leader too closely (unsafe
/// at every step): tick mode pays one safe-distance violation per world step, edge mode one.
#[test]
fn monitors_step_per_tick_or_once_per_edge() {
    use rulesim_mcts::drive::PlannerInstance;
    use rulesim_mcts::{DriveModel, DriveState, Model};
    // bumper gap 1.8 m at 10 m/s behind a leader at 10 m/s: unsafe
    let e = world_of(&[(1, 20.0, 0.0, 10.0), (2, 26.0, 0.0, 10.0)]);
    let b = book();
    let sd = rule_index(&b, "safe_distance");
    let steps = MctsConfig::default().edge_steps;
    let mut seen = Vec::new();
    for monitor in [MonitorSteps::Tick, MonitorSteps::Edge] {
        let cfg = MctsConfig {
            monitor,
            ..MctsConfig::default()
        };
        let mut m =
            DriveModel::new(cfg, v("sa-lex-sd"), Some(b.clone()), e.goal().clone()).unwrap();
        let e_sd = m
            .element_kinds()
            .iter()
            .position(|x| *x == rulesim_mcts::Element::Rule("safe_distance".into()))
            .unwrap();
        m.set_instances(vec![PlannerInstance {
            rule: sd,
            element: e_sd,
            tuple: vec![],
        }]);
        let mut s = DriveState {
            world: e.world().clone(),
            monitors: vec![b.rules()[sd].rule.monitor().initial_state()],
        };
        let mut r = [0.0; rulesim_mcts::search::MAX_ELEMENTS];
        // keep lane at constant speed: still unsafe at the edge's end
        let keep = MacroAction::ALL
            .iter()
            .position(|&a| a == MacroAction::KeepAccel0)
            .unwrap();
        assert!(!m.step(&mut s, keep, &mut r));
        seen.push((m.label_steps, r[e_sd]));
    }
    assert_eq!(seen[0], (u64::from(steps), -f64::from(steps)), "tick");
    assert_eq!(seen[1], (1, -1.0), "edge");
}

/// The search predicts only the vehicles on the map, as the reference (BARK's prediction gives
/// every agent not valid yet `BehaviorNotStarted`): with `predict_entries = false` (the default)
/// no predicted state holds a vehicle that had not entered at the root; with `true` the
/// scenario's entries happen in the prediction on time.
#[test]
fn the_prediction_knows_only_the_vehicles_on_the_map_unless_asked() {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc = ScenarioFile::parse(&read("scenarios/hand/hand_05_late_entries.toml")).unwrap();
    let mut e = build_episode(&map, &sc, 0, SimParams::default()).unwrap();
    // vehicles enter at ticks 10, 20, ...: at tick 6 the first is two edges away
    for _ in 0..6 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
    }
    assert!(!e.world().pending().is_empty());
    let on_map = e.world().vehicles().len();
    let most_in_tree = |predict_entries: bool| {
        let cfg = MctsConfig {
            iterations: 200,
            predict_entries,
            ..MctsConfig::default()
        };
        let mut p =
            MctsPlanner::new(cfg, v("sa-lex-zip-sd"), Some(book()), e.goal().clone()).unwrap();
        p.decide(e.world(), 5).unwrap();
        let s = p.search();
        assert_eq!(
            s.node_state(0).world.pending().is_empty(),
            !predict_entries,
            "the root's vehicles still to enter"
        );
        (0..s.len())
            .map(|n| s.node_state(n).world.vehicles().len())
            .max()
            .unwrap()
    };
    assert_eq!(most_in_tree(false), on_map);
    assert!(most_in_tree(true) > on_map);
    // the planner's input is not changed: the episode still has its entries
    assert!(!e.world().pending().is_empty());
}

/// The reference's prediction gives the two others nearest to the ego fresh clones of their
/// model (`predict_neighbours = "fresh"`, the default): at the search's root they have
/// forgotten a lane change in progress and track the lane of their centre; every other vehicle,
/// and with `"own"` every vehicle, keeps its state.
#[test]
fn the_nearest_neighbours_are_predicted_as_fresh_clones_unless_asked() {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    // a tick at which one of the two others nearest to the ego is changing lanes
    let mut found = None;
    'search: for name in [
        "hand_03_zipper.toml",
        "hand_07_queue_at_lane_end.toml",
        "hand_08_dense_twenty.toml",
        "hand_04_left_platoon.toml",
    ] {
        let sc = ScenarioFile::parse(&read(&format!("scenarios/hand/{name}"))).unwrap();
        let mut e = build_episode(&map, &sc, 0, SimParams::default()).unwrap();
        for _ in 0..120 {
            let w = e.world();
            let near = w.nearest_others(2);
            if near.iter().any(|&i| w.vehicles()[i].changing) {
                found = Some(e);
                break 'search;
            }
            if e.step(&EgoAction::Macro(MacroAction::GapKeeping)).is_err() || e.outcome().is_some()
            {
                break;
            }
        }
    }
    let e = found.expect("a neighbour changing lanes in one of the hand scenarios");
    let w = e.world();
    let near = w.nearest_others(2);
    let root = |predict_neighbours: PredictNeighbours| {
        let cfg = MctsConfig {
            iterations: 20,
            predict_neighbours,
            ..MctsConfig::default()
        };
        let mut p =
            MctsPlanner::new(cfg, v("sa-lex-zip-sd"), Some(book()), e.goal().clone()).unwrap();
        p.decide(w, 5).unwrap();
        p.search().node_state(0).world.vehicles().to_vec()
    };
    let fresh = root(PredictNeighbours::Fresh);
    let own = root(PredictNeighbours::Own);
    for (i, v) in w.vehicles().iter().enumerate() {
        assert_eq!((own[i].corridor, own[i].changing), (v.corridor, v.changing));
        if near.contains(&i) {
            let centre = w.road().corridor_of(w.lane_of(i));
            assert_eq!((fresh[i].corridor, fresh[i].changing), (centre, false));
        } else {
            assert_eq!(
                (fresh[i].corridor, fresh[i].changing),
                (v.corridor, v.changing)
            );
        }
    }
    assert!(near.iter().any(|&i| w.vehicles()[i].changing));
    assert_eq!(near.len(), 2);
    // nearest first
    let d = |i: usize| (w.vehicles()[i].state.pos() - w.ego().state.pos()).norm();
    assert!(d(near[0]) <= d(near[1]));
    assert!(
        (0..w.vehicles().len())
            .filter(|i| *i != w.ego_index() && !near.contains(i))
            .all(|i| d(i) >= d(near[1]))
    );
}

/// A bundled variant.
#[allow(dead_code)]
fn v(name: &str) -> &'static VariantDef {
    VariantSet::bundled().get(name).expect("a bundled variant")
}
