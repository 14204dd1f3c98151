//! CommonRoad scenarios as a user meets them: `rulesim map import X.xml` checked against
//! commonroad-io 2024.3 (CommonRoad's own reader, from PyPI, through
//! `tests/oracles/commonroad_dump.py`) on every CommonRoad fixture (`tests/data/commonroad/`):
//! per lanelet the centre line and width within 0.05 m, successors, neighbours with their driving
//! direction, lanelet types and speed limits exactly, and the recorded obstacles' states per
//! time step; truncated and broken files refused with the file and line and nothing written;
//! and a recorded scenario that is not among the fixtures (`extra/USA_Peach-4_8_T-1.xml`,
//! NGSIM Peachtree Street from commonroad-io's tests) imported, built into scenarios and run.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use rulesim_e2e::{
    commonroad_python, compare_lane, import_refused, json_numbers, json_points, ok, root, rulesim,
    scratch, stderr,
};
use rulesim_schemas::SourceText;
use rulesim_schemas::map::{LaneSpec, MapFile};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every CommonRoad file of the fixtures and the extra scenario.
fn scenarios() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for sub in ["crime", "maps", "ngsim", "extra"] {
        let dir = root().join("tests/data/commonroad").join(sub);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "xml"))
            .collect();
        files.sort();
        out.extend(files);
    }
    assert_eq!(out.len(), 11, "ten fixtures and the extra scenario");
    out
}

fn import(map: &Path, out: &Path) -> (Vec<LaneSpec>, String) {
    let line = ok(&rulesim(&["map", "import", s(map), "--out", s(out)]));
    let text = std::fs::read_to_string(out).unwrap();
    let parsed = MapFile::parse(&SourceText::new(s(out), text)).unwrap();
    (
        parsed.lanes.into_iter().map(|l| l.into_inner()).collect(),
        line,
    )
}

/// The lanelets and obstacles of one file against commonroad-io's reading of it; the largest
/// centre line and width deviations.
fn cross_check(py: &Path, map: &Path, dir: &Path) -> (usize, usize, f64, f64) {
    let name = map.file_stem().unwrap().to_string_lossy().into_owned();
    let (lanes, _) = import(map, &dir.join(format!("{name}.toml")));
    let o = Command::new(py)
        .arg(root().join("tests/oracles/commonroad_dump.py"))
        .arg(map)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "commonroad-io dump failed: {}",
        stderr(&o)
    );
    let oracle: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let lane_of = |id: i64| lanes.iter().find(|l| l.lanelet == Some(id));
    let lane_id = |v: &serde_json::Value| v.as_i64().and_then(lane_of).map(|l| l.id.clone());
    let (mut worst_d, mut worst_w) = (0.0f64, 0.0f64);
    let lls = oracle["lanelets"].as_array().unwrap();
    assert!(lanes.len() <= lls.len());
    for ll in lls {
        let id = ll["id"].as_i64().unwrap();
        let Some(lane) = lane_of(id) else { continue };
        let what = format!("{name} lanelet {id}");
        let (d, w) = compare_lane(
            &what,
            "commonroad-io",
            (&json_points(&ll["centre"]), &json_numbers(&ll["widths"])),
            (&lane.centerline, &lane.widths),
            (0.05, 0.05),
        );
        worst_d = worst_d.max(d);
        worst_w = worst_w.max(w);
        // successors: one of commonroad-io's that are lanes (the straightest), if any is
        let succ: Vec<String> = ll["successors"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(lane_id)
            .collect();
        assert_eq!(
            lane.successors.len(),
            succ.len().min(1),
            "{what}: successors {succ:?}"
        );
        assert!(
            lane.successors.iter().all(|x| succ.contains(x)),
            "{what}: successors {:?} not among {succ:?}",
            lane.successors
        );
        // neighbours: the same-direction ones, as lane-change targets or over a line that
        // forbids the change
        for (side, ours) in [
            ("left", lane.left.clone().or(lane.adjacent_left.clone())),
            ("right", lane.right.clone().or(lane.adjacent_right.clone())),
        ] {
            let same = ll[format!("{side}_same")].as_bool() == Some(true);
            let want = if same { lane_id(&ll[side]) } else { None };
            assert_eq!(ours, want, "{what}: {side} neighbour");
        }
        let mut types: Vec<&str> = lane.types.iter().map(|t| t.name()).collect();
        types.sort_unstable();
        let want: Vec<&str> = ll["types"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
            .collect();
        assert_eq!(types, want, "{what}: types");
        if let Some(v) = ll["speed_limit"].as_f64() {
            let ours = lane.speed_limit_mps.unwrap_or(f64::NAN);
            assert!((ours - v).abs() < 1e-4, "{what}: speed limit {ours} vs {v}");
        }
    }
    // the recorded vehicles, state by state at the scenario's own step
    let text = std::fs::read_to_string(map).unwrap();
    let rec = rulesim_commonroad::recording(s(map), &text).unwrap();
    assert_eq!(rec.dt, oracle["dt"].as_f64().unwrap(), "{name}: dt");
    let mut states = 0;
    for ob in oracle["obstacles"].as_array().unwrap() {
        let id = ob["id"].as_i64().unwrap();
        let Some(v) = rec.vehicles.iter().find(|v| v.id == id) else {
            let kind = ob["type"].as_str().unwrap();
            assert!(
                !rulesim_commonroad::obstacles::VEHICLE_TYPES.contains(&kind),
                "{name}: obstacle {id} ({kind}) is not recorded"
            );
            continue;
        };
        let what = format!("{name} obstacle {id}");
        assert_eq!(v.kind, ob["type"].as_str().unwrap(), "{what}");
        assert!(
            (v.length - ob["length"].as_f64().unwrap()).abs() < 1e-9,
            "{what}"
        );
        assert!(
            (v.width - ob["width"].as_f64().unwrap()).abs() < 1e-9,
            "{what}"
        );
        // commonroad-io lists a trajectory state of the initial state's step again (ZAM_Zip-2):
        // the first of a step is the state
        let mut theirs: Vec<&serde_json::Value> = Vec::new();
        for st in ob["states"].as_array().unwrap() {
            if theirs.last().is_none_or(|p| p["step"] != st["step"]) {
                theirs.push(st);
            }
        }
        assert_eq!(v.states.len(), theirs.len(), "{what}: states");
        for (k, (a, b)) in v.states.iter().zip(theirs).enumerate() {
            let at = format!("{what} at step {}", a.step);
            // commonroad-io fills an initial state's missing values with 0 (fill_with_defaults)
            let default = |x: Option<f64>| if k == 0 { x.or(Some(0.0)) } else { x };
            assert_eq!(a.step, b["step"].as_i64().unwrap(), "{at}");
            let p = json_points(&serde_json::json!([b["position"]]))[0];
            assert!(
                (a.x - p[0]).abs() < 1e-9 && (a.y - p[1]).abs() < 1e-9,
                "{at}"
            );
            assert!(
                (a.orientation - b["orientation"].as_f64().unwrap()).abs() < 1e-9,
                "{at}"
            );
            let ours_v = a.velocity_recorded.then_some(a.velocity);
            match (default(ours_v), b["velocity"].as_f64()) {
                (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9, "{at}: velocity {x} vs {y}"),
                (x, y) => assert_eq!(x, y, "{at}: velocity"),
            }
            match (default(a.acceleration), b["acceleration"].as_f64()) {
                (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9, "{at}"),
                (x, y) => assert_eq!(x, y, "{at}: acceleration"),
            }
            states += 1;
        }
    }
    (lanes.len(), states, worst_d, worst_w)
}

#[test]
fn import_agrees_with_commonroad_io() {
    let Some(py) = commonroad_python() else {
        return;
    };
    let dir = scratch("commonroad_oracle");
    let (mut worst_d, mut worst_w) = (0.0f64, 0.0f64);
    for map in scenarios() {
        let (lanes, states, d, w) = cross_check(&py, &map, &dir);
        worst_d = worst_d.max(d);
        worst_w = worst_w.max(w);
        let _ = writeln!(
            std::io::stderr(),
            "{}: {lanes} lanes, {states} obstacle states; largest deviations from commonroad-io 2024.3: centre line {d:.4} m, width {w:.4} m",
            map.file_name().unwrap().to_string_lossy()
        );
    }
    let _ = writeln!(
        std::io::stderr(),
        "all CommonRoad files: centre line within {worst_d:.4} m, width within {worst_w:.4} m of commonroad-io"
    );
}

#[test]
fn broken_commonroad_files_name_the_file_and_line_and_write_nothing() {
    let dir = scratch("commonroad_bad");
    let good = std::fs::read_to_string(root().join("tests/data/commonroad/maps/DEU_Merging-1.xml"))
        .unwrap();
    let cases = [
        (
            "truncated.xml",
            good[..good.len() * 2 / 3].to_string(),
            "truncated.xml:",
        ),
        (
            "missing_successor.xml",
            good.replacen("<successor ref=\"193\"/>", "<successor ref=\"999\"/>", 1),
            "missing_successor.xml:",
        ),
        (
            "not_a_number.xml",
            good.replacen("<x>", "<x>x", 1),
            "expected a finite number",
        ),
    ];
    for (name, text, want) in cases {
        let map = dir.join(name);
        std::fs::write(&map, text).unwrap();
        import_refused(&map, &dir.join(format!("{name}.toml")), want);
    }
    let e = stderr(&rulesim(&[
        "map",
        "import",
        s(&dir.join("missing_successor.xml")),
        "--out",
        s(&dir.join("m.toml")),
    ]));
    assert!(
        e.contains(": lanelet ") && e.contains("its successor 999 is not a lanelet"),
        "{e}"
    );
    // a format-specific option of another format is refused, naming the ones it takes
    let o = rulesim(&[
        "map",
        "import",
        "tests/data/commonroad/maps/DEU_Merging-1.xml",
        "--out",
        s(&dir.join("o.toml")),
        "--origin",
        "1,2",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--origin is not an option of CommonRoad maps")
            && stderr(&o).contains("--merge-point"),
        "{}",
        stderr(&o)
    );
}

fn run_json(scenario: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["run", "--scenario", s(scenario), "--in-process", "--json"];
    args.extend_from_slice(extra);
    serde_json::from_str(&ok(&rulesim(&args))).unwrap()
}

/// The built scenario files of a folder, sorted.
fn built(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn recorded_commonroad_traffic_becomes_scenarios_that_run() {
    let dir = scratch("commonroad_scenarios");
    let rules = dir.join("sd.toml");
    std::fs::write(
        &rules,
        "format = \"rulesim-rules\"\nversion = 1\nname = \"sd\"\n[[rules]]\nname = \"safe_distance\"\nformula = \"G sd_front\"\n",
    )
    .unwrap();
    // US 101: every recorded vehicle as the ego once, the map the scenario file itself
    let us101 = root().join("tests/data/commonroad/ngsim/USA_US101-4_1_T-1.xml");
    let out = dir.join("us101");
    let line = ok(&rulesim(&[
        "scenarios",
        "build",
        s(&us101),
        "--out",
        s(&out),
    ]));
    assert!(
        line.starts_with("built 22 scenarios from 22 tracks"),
        "{line}"
    );
    let files = built(&out);
    let text = std::fs::read_to_string(&files[0]).unwrap();
    assert!(
        text.contains("USA_US101-4_1_T-1.xml\""),
        "the map is the .xml: {text}"
    );
    for f in files.iter().take(3) {
        let r = run_json(f, &["--rules", s(&rules), "--planner", "mobil"]);
        assert!(
            r["violations"]["safe_distance"].is_u64(),
            "{}: {r}",
            f.display()
        );
        assert!(
            ["goal", "timeout", "collision", "off_road"].contains(&r["outcome"].as_str().unwrap()),
            "{r}"
        );
    }

    // the recorded scenario that is not a fixture (NGSIM Peachtree Street): import, build, run
    let peach = root().join("tests/data/commonroad/extra/USA_Peach-4_8_T-1.xml");
    let (lanes, line) = import(&peach, &dir.join("peach.toml"));
    assert!(line.starts_with("imported "), "{line}");
    assert!(lanes.len() > 50, "{line}");
    assert!(lanes.iter().any(|l| l.speed_limit_mps.is_some()), "{line}");
    let out = dir.join("peach");
    let line = ok(&rulesim(&[
        "scenarios",
        "build",
        s(&peach),
        "--out",
        s(&out),
    ]));
    assert!(line.starts_with("built "), "{line}");
    let files = built(&out);
    assert!(files.len() >= 5, "{line}");
    let r = run_json(&files[0], &["--rules", s(&rules), "--planner", "mobil"]);
    assert!(r["violations"]["safe_distance"].is_u64(), "{r}");
    // the map named as --map and by a scenario works through the table too
    let rec = dir.join("rec");
    ok(&rulesim(&[
        "scenarios",
        "record",
        "--seed",
        "1",
        "--minutes",
        "0.5",
        "--map",
        "tests/data/commonroad/maps/DEU_Merging-1.xml",
        "--out",
        s(&rec),
    ]));
    let out = dir.join("deu");
    let line = ok(&rulesim(&[
        "scenarios",
        "build",
        s(&rec.join("vehicle_tracks_000.csv")),
        "--map",
        "tests/data/commonroad/maps/DEU_Merging-1.xml",
        "--out",
        s(&out),
    ]));
    assert!(line.starts_with("built "), "{line}");
    let r = run_json(&built(&out)[0], &["--planner", "mobil"]);
    assert!(
        r["violations"]["zipper"].is_u64(),
        "the merge rules run on the merge map: {r}"
    );
}
