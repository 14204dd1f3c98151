//! The builder's rules, its paths, and its writer against the bundled set.

use std::path::Path;

use rulesim_schemas::SourceText;
use rulesim_schemas::scenario::ScenarioFile;
use rulesim_world::generation::merge_road;
use rulesim_world::generation::{TrafficConfig, generate};

use super::*;

fn recording(seed: u64, minutes: f64) -> Vec<Track> {
    let cfg = TrafficConfig::new(seed, minutes);
    generate(merge_road(70.0, 35.0, 55.0), &cfg, &mut |_, _| {})
        .unwrap()
        .tracks
}

fn merge100() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/merge100");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn scenarios_follow_the_start_and_goal_rules() {
    let road = merge_road(70.0, 35.0, 55.0);
    let tracks = recording(11, 3.0);
    let built = build_scenarios(&tracks, &road, "m.toml", "t.csv").unwrap();
    assert_eq!(
        built.scenarios.len() as u32 + built.skipped_total(),
        tracks.len() as u32
    );
    assert!(built.scenarios.len() as f64 >= 0.8 * tracks.len() as f64);
    for sc in &built.scenarios {
        let src = SourceText::new(format!("{}.toml", sc.name), sc.text.clone());
        let file = rulesim_schemas::scenario::ScenarioFile::parse(&src).unwrap();
        let t = tracks.iter().find(|t| t.id == sc.ego).unwrap();
        let a = file
            .agents
            .iter()
            .map(|a| a.get_ref())
            .find(|a| a.id == sc.ego)
            .unwrap();
        // the ego starts at its first on-road aligned frame
        let k = t
            .points
            .iter()
            .position(|p| on_road_aligned(&road, t, p))
            .unwrap();
        assert!((a.start.x.unwrap() - t.points[k].x).abs() < 1e-3);
        let v = vehicle(t, &t.points[k]);
        assert!(road.drivable.contains_convex(&v.corners()));
        // the goal is the 12 m square around the last position
        let last = t.points.last().unwrap();
        let g = &file.goal.get_ref().polygon;
        let cx = g.iter().map(|p| p[0]).sum::<f64>() / 4.0;
        let cy = g.iter().map(|p| p[1]).sum::<f64>() / 4.0;
        assert!((cx - last.x).abs() < 1e-3 && (cy - last.y).abs() < 1e-3);
        assert!(
            (g[1][0] - g[0][0] - GOAL_SIDE).abs() < 1e-9,
            "{g:?} last {last:?}"
        );
        assert!((g[2][1] - g[1][1] - GOAL_SIDE).abs() < 1e-9);
        assert_eq!(file.time_limit(), TIME_LIMIT_S);
    }
}

#[test]
fn the_bundled_set_loads_with_the_loader() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/merge100");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let loaded =
            rulesim_engine::load_scenario(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        rulesim_engine::prepare_loaded(loaded, 0, None)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        n += 1;
    }
    assert!(n >= 90, "{n} scenarios");
}

#[test]
fn relative_paths() {
    assert_eq!(
        relative(
            Path::new("/a/b/scenarios/merge100"),
            Path::new("/a/b/scenarios/maps/m.toml")
        ),
        "../maps/m.toml"
    );
    assert_eq!(relative(Path::new("/a"), Path::new("/a/m.toml")), "m.toml");
}

/// Every bundled scenario is what the serde writer writes for its values, byte for byte (the
/// end-to-end test `the_bundled_merge100_set_is_reproduced_by_its_commands` rebuilds the set
/// from its recording; this checks the writer alone, quickly).
#[test]
fn the_writer_writes_the_bundled_files_byte_for_byte() {
    let files = merge100();
    assert!(files.len() >= 90);
    for p in files {
        let text = std::fs::read_to_string(&p).unwrap();
        let f =
            ScenarioFile::parse(&SourceText::new(p.display().to_string(), text.clone())).unwrap();
        let toml = ScenarioToml {
            format: "rulesim-scenario",
            version: 1,
            name: f.name.clone(),
            description: f.description.clone().unwrap(),
            map: f.map.get_ref().clone(),
            ego: *f.ego.get_ref(),
            time_limit_s: *f.time_limit_s.as_ref().unwrap().get_ref(),
            goal: GoalToml {
                polygon: f.goal.get_ref().polygon.clone(),
            },
            agents: f
                .agents
                .iter()
                .map(|a| {
                    let a = a.get_ref();
                    AgentToml {
                        id: a.id,
                        length: a.length,
                        width: a.width,
                        entry_tick: (a.entry_tick > 0).then_some(a.entry_tick),
                        start: StartToml {
                            x: a.start.x.unwrap(),
                            y: a.start.y.unwrap(),
                            theta: a.start.theta.unwrap(),
                            v: a.start.v,
                        },
                    }
                })
                .collect(),
        };
        assert_eq!(toml.to_toml().unwrap(), text, "{}", p.display());
    }
}
