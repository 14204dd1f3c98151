use std::path::{Path, PathBuf};

use rulesim_schemas::SourceText;
use rulesim_schemas::map::{LaneType, LineMarking, MapFile};
use rulesim_world::Road;

use super::*;

/// Every CommonRoad fixture: its path and text.
fn fixtures() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../tests/data/commonroad");
    let mut out = Vec::new();
    for sub in ["crime", "maps", "ngsim", "extra"] {
        let Ok(dir) = std::fs::read_dir(root.join(sub)) else {
            continue;
        };
        let mut files: Vec<PathBuf> = dir
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "xml"))
            .collect();
        files.sort();
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            out.push((f, text));
        }
    }
    assert!(out.len() >= 10, "the fixtures are there");
    out
}

fn road_of(text: &str) -> Road {
    let map = MapFile::parse(&SourceText::new("imported.toml", text)).unwrap();
    Road::from_map(&map).unwrap()
}

/// A two-lane 2020a file: lanelets 1 (right) and 2 (left) side by side along x, 100 m long,
/// lanelet 3 continuing 1; `extra` goes into lanelet 1, `signs` after the lanelets.
fn two_lanes(extra: &str, marking: &str, signs: &str) -> String {
    let bound = |name: &str, y: f64, x0: f64, x1: f64, m: &str| {
        format!(
            "    <{name}>\n      <point>\n        <x>{x0}</x>\n        <y>{y}</y>\n      </point>\n      <point>\n        <x>{x1}</x>\n        <y>{y}</y>\n      </point>\n{m}    </{name}>\n"
        )
    };
    let lm = |m: &str| {
        if m.is_empty() {
            String::new()
        } else {
            format!("      <lineMarking>{m}</lineMarking>\n")
        }
    };
    format!(
        "<?xml version='1.0' encoding='UTF-8'?>\n<commonRoad timeStepSize=\"0.1\" commonRoadVersion=\"2020a\" benchmarkID=\"DEU_Test-1_1_T-1\">\n  <lanelet id=\"1\">\n{}{}    <successor ref=\"3\"/>\n    <adjacentLeft ref=\"2\" drivingDir=\"same\"/>\n    <laneletType>mainCarriageWay</laneletType>\n{extra}  </lanelet>\n  <lanelet id=\"2\">\n{}{}    <adjacentRight ref=\"1\" drivingDir=\"same\"/>\n    <laneletType>mainCarriageWay</laneletType>\n  </lanelet>\n  <lanelet id=\"3\">\n{}{}    <predecessor ref=\"1\"/>\n    <laneletType>accessRamp</laneletType>\n  </lanelet>\n{signs}</commonRoad>\n",
        bound("leftBound", 3.0, 0.0, 100.0, &lm(marking)),
        bound("rightBound", 0.0, 0.0, 100.0, &lm("solid")),
        bound("leftBound", 6.0, 0.0, 100.0, &lm("solid")),
        bound("rightBound", 3.0, 0.0, 100.0, &lm(marking)),
        bound("leftBound", 3.0, 100.0, 150.0, ""),
        bound("rightBound", 0.0, 100.0, 150.0, ""),
    )
}

fn err(text: &str) -> String {
    import("bad.xml", text, &ImportOptions::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn a_small_network_becomes_lanes_with_types_lines_and_limits() {
    let sign = "  <trafficSign id=\"9\">\n    <trafficSignElement>\n      <trafficSignID>274</trafficSignID>\n      <additionalValue>80kmh</additionalValue>\n    </trafficSignElement>\n  </trafficSign>\n";
    let im = import(
        "t.xml",
        &two_lanes("    <trafficSignRef ref=\"9\"/>\n", "dashed", sign),
        &ImportOptions::default(),
    )
    .unwrap();
    let lane = |id: &str| im.doc.lanes.iter().find(|l| l.id == id).unwrap();
    let (l1, l2, l3) = (lane("l1"), lane("l2"), lane("l3"));
    assert_eq!(l1.centerline, [[0.0, 1.5], [100.0, 1.5]]);
    assert_eq!(l1.widths, [3.0, 3.0]);
    assert_eq!(l1.successors, ["l3"]);
    assert_eq!(
        (l1.left.as_deref(), l2.right.as_deref()),
        (Some("l2"), Some("l1"))
    );
    assert_eq!(l1.types, [LaneType::MainCarriageWay]);
    assert_eq!(l3.types, [LaneType::AccessRamp]);
    assert_eq!(
        (l1.left_line, l1.right_line),
        (Some(LineMarking::Dashed), Some(LineMarking::Solid))
    );
    assert_eq!(l1.speed_limit_mps, Some(22.2222));
    assert_eq!((l2.speed_limit_mps, l3.speed_limit_mps), (None, None));
    assert_eq!(im.doc.speed_limit_mps, 22.2222, "the highest lane's");
    assert_eq!(im.doc.source.format, "commonroad-2020a");
    assert_eq!(l1.lanelet, Some(1));
    // lane 2 ends beside lane 3's start? no: l2 has no successor and l1 goes on, so l2 ends
    assert!(!l2.exit && l3.exit);
    assert!(im.doc.merge_point.is_some());
    let road = road_of(&im.text);
    assert_eq!(road.lanes.len(), 3);
    assert_eq!(im.report.speed_limits, 1);
}

#[test]
fn solid_lines_make_adjacent_lanes_not_neighbours() {
    let im = import(
        "t.xml",
        &two_lanes("", "solid", ""),
        &ImportOptions::default(),
    )
    .unwrap();
    let lane = |id: &str| im.doc.lanes.iter().find(|l| l.id == id).unwrap();
    assert_eq!(lane("l1").left, None);
    assert_eq!(lane("l1").adjacent_left.as_deref(), Some("l2"));
    assert_eq!(lane("l2").adjacent_right.as_deref(), Some("l1"));
    // a line dashed on the near side only: the change is allowed from one side
    assert!(network::change_allowed(
        Some(LineMarking::SolidDashed),
        true
    ));
    assert!(!network::change_allowed(
        Some(LineMarking::SolidDashed),
        false
    ));
    assert!(!network::change_allowed(
        Some(LineMarking::DashedSolid),
        true
    ));
    assert!(network::change_allowed(None, false));
    assert!(!network::change_allowed(
        Some(LineMarking::BroadSolid),
        true
    ));
    assert!(network::change_allowed(
        Some(LineMarking::BroadDashed),
        true
    ));
}

#[test]
fn opposite_lanelets_are_lanes_but_not_neighbours() {
    let t = two_lanes("", "dashed", "")
        .replace(
            "<adjacentLeft ref=\"2\" drivingDir=\"same\"/>",
            "<adjacentLeft ref=\"2\" drivingDir=\"opposite\"/>",
        )
        .replace("<adjacentRight ref=\"1\" drivingDir=\"same\"/>", "");
    let im = import("t.xml", &t, &ImportOptions::default()).unwrap();
    let l1 = im.doc.lanes.iter().find(|l| l.id == "l1").unwrap();
    assert_eq!(
        (l1.left.as_deref(), l1.adjacent_left.as_deref()),
        (None, None)
    );
    assert!(
        im.report
            .notes
            .iter()
            .any(|n| n.contains("opposite directions"))
    );
}

#[test]
fn bad_input_names_the_element_and_its_line() {
    let good = two_lanes("", "dashed", "");
    // a missing reference
    let e = err(&good.replace("<successor ref=\"3\"/>", "<successor ref=\"33\"/>"));
    assert!(
        e.starts_with("bad.xml:3:3: lanelet 1: its successor 33 is not a lanelet"),
        "{e}"
    );
    // unequal point counts
    let t = good.replacen(
        "      <point>\n        <x>0</x>\n        <y>3</y>\n      </point>\n",
        "      <point>\n        <x>0</x>\n        <y>3</y>\n      </point>\n      <point>\n        <x>50</x>\n        <y>3</y>\n      </point>\n",
        1,
    );
    let e = err(&t);
    assert!(
        e.contains("bad.xml:3:3: lanelet 1: its left bound has 3 points and its right bound 2"),
        "{e}"
    );
    // a truncated file
    let e = err(&good[..good.len() / 2]);
    assert!(
        e.starts_with("bad.xml:") && e.contains("not a well-formed XML"),
        "{e}"
    );
    let end = good.find("</lanelet>").unwrap() + "</lanelet>".len();
    let e = err(&good[..end]);
    assert!(
        e.starts_with("bad.xml:") && e.contains("not a well-formed XML"),
        "{e}"
    );
    // a missing attribute
    let e = err(&good.replacen("<lanelet id=\"2\">", "<lanelet>", 1));
    assert!(e.contains("lanelet: expected an attribute id"), "{e}");
    let e = err(&good.replace("drivingDir=\"same\"", ""));
    assert!(
        e.contains("lanelet 1: <adjacentLeft ref=\"2\">: expected drivingDir"),
        "{e}"
    );
    // a non-number
    let e = err(&good.replacen("<x>100</x>", "<x>1OO</x>", 1));
    assert!(
        e.contains("lanelet 1 leftBound: <x>1OO</x>: expected a finite number"),
        "{e}"
    );
    let line = e.split(':').nth(1).unwrap();
    assert_eq!(line, "10", "{e}");
    // an unknown type, version, marking and sign value
    assert!(
        err(&good.replace(">accessRamp<", ">ramp<"))
            .contains("lanelet 3: <laneletType>ramp</laneletType>: not a CommonRoad lanelet type")
    );
    assert!(err(&good.replace("2020a", "2017a")).contains("commonRoadVersion=\"2017a\""));
    assert!(err(&good.replace(">solid<", ">wavy<")).contains("not a CommonRoad line marking"));
    let sign = "  <trafficSign id=\"9\">\n    <trafficSignElement>\n      <trafficSignID>274</trafficSignID>\n      <additionalValue>fast</additionalValue>\n    </trafficSignElement>\n  </trafficSign>\n";
    let e = err(&two_lanes(
        "    <trafficSignRef ref=\"9\"/>\n",
        "dashed",
        sign,
    ));
    assert!(
        e.contains("trafficSign 9: max-speed element 274: <additionalValue>fast"),
        "{e}"
    );
    let e = err(&two_lanes(
        "    <trafficSignRef ref=\"8\"/>\n",
        "dashed",
        sign,
    ));
    assert!(
        e.contains("lanelet 1: its trafficSignRef 8 is not a trafficSign"),
        "{e}"
    );
    // not CommonRoad at all
    assert!(err("<osm/>").contains("expected the root element <commonRoad>"));
}

#[test]
fn the_format_claims_commonroad_xml_only() {
    let f = CommonRoadFormat;
    let good = two_lanes("", "dashed", "");
    assert!(f.sniff(Path::new("a.xml"), &good));
    assert!(
        f.sniff(Path::new("a.XML"), &good[..40]),
        "a truncated .xml is claimed"
    );
    assert!(!f.sniff(Path::new("a.xml"), "<OpenDRIVE/>"));
    assert!(!f.sniff(Path::new("a.toml"), "format = \"rulesim-map\""));
    assert!(!f.sniff(Path::new("a.osm"), "<osm/>"));
}

#[test]
fn every_fixture_builds_a_road_and_a_recording() {
    for (path, text) in fixtures() {
        let file = path.display().to_string();
        let im = import(&file, &text, &ImportOptions::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        let road = road_of(&im.text);
        assert_eq!(road.lanes.len(), im.report.lanes, "{file}");
        let dropped: u32 = im.report.dropped.values().sum();
        assert_eq!(
            im.report.lanes + dropped as usize,
            im.report.lanelets,
            "{file}: every lanelet a lane or dropped with a reason"
        );
        let rec = recording(&file, &text).unwrap();
        let (tracks, _) = rec.tracks();
        assert_eq!(tracks.len(), rec.vehicles.len(), "{file}");
        for v in &rec.vehicles {
            assert!(v.length > 0.0 && v.width > 0.0, "{file}: {}", v.id);
            assert!(v.states.windows(2).all(|w| w[0].step < w[1].step));
        }
    }
}

#[test]
fn states_resample_onto_10_hz_frames() {
    let (_, text) = fixtures()
        .into_iter()
        .find(|(p, _)| p.ends_with("USA_US101-4_1_T-1.xml"))
        .unwrap();
    let rec = recording("us101.xml", &text).unwrap();
    assert_eq!(rec.frames_per_step(), Some(1));
    let (tracks, _) = rec.tracks();
    let v = &rec.vehicles[0];
    let t = tracks.iter().find(|t| i64::from(t.id) == v.id).unwrap();
    assert_eq!(t.points.len(), v.states.len());
    let (p, s) = (&t.points[3], &v.states[3]);
    assert_eq!(p.frame as i64, s.step);
    assert_eq!((p.x, p.y), (s.x, s.y));
    assert!((p.vx.hypot(p.vy) - s.velocity).abs() < 1e-9);
    assert!(
        v.states.iter().all(|s| s.acceleration.is_some()),
        "US101-4 has accelerations"
    );
    // 0.2 s: every state on an even frame; 0.04 s: interpolated at 0.1 s
    let mut r2 = rec.clone();
    r2.dt = 0.2;
    assert_eq!(r2.frames_per_step(), Some(2));
    let (t2, _) = r2.tracks();
    assert_eq!(
        t2[0].points[1].frame,
        2 * r2.vehicles[0].states[1].step as u64
    );
    let mut r4 = rec.clone();
    r4.dt = 0.04;
    assert_eq!(r4.frames_per_step(), None);
    let (t4, _) = r4.tracks();
    let v0 = &r4
        .vehicles
        .iter()
        .find(|v| v.id == i64::from(t4[0].id))
        .unwrap();
    // frame f at 0.1 f s lies between states 2.5 f apart
    let f = t4[0].points[1].frame as f64;
    let k = (f * 2.5 - v0.states[0].step as f64) as usize;
    let (a, b) = (v0.states[k], v0.states[k + 1]);
    let u = (f * 0.1 - a.step as f64 * 0.04) / 0.04;
    assert!((t4[0].points[1].x - (a.x + (b.x - a.x) * u)).abs() < 1e-9);
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// Truncating a fixture at any byte gives an error or a map, never a panic.
        #[test]
        fn truncated_fixtures_are_refused_or_imported(which in 0usize..10, cut in 0.0f64..1.0) {
            let fx = fixtures();
            let (path, text) = &fx[which % fx.len()];
            let mut at = ((text.len() as f64) * cut) as usize;
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            let t = &text[..at];
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            match import(&name, t, &ImportOptions::default()) {
                Ok(im) => { road_of(&im.text); }
                Err(e) => prop_assert!(e.to_string().starts_with(&name), "{e}"),
            }
            let _ = recording(&name, t);
        }
    }
}
