use super::*;
use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;
use rulesim_world::Road;
use rulesim_world::map::Vec2;

const FIXTURE: &str = include_str!("../../../../tests/data/interaction/TestScenarioForScripts.osm");
const MERGE_MAP: &str = include_str!("../../../../scenarios/maps/merging_mt.toml");

fn merge_map() -> MapFile {
    MapFile::parse(&SourceText::new("merging_mt.toml", MERGE_MAP)).unwrap()
}

fn road_of(text: &str) -> Road {
    let map = MapFile::parse(&SourceText::new("imported.toml", text)).unwrap();
    Road::from_map(&map).unwrap()
}

fn err(text: &str) -> String {
    import("bad.osm", text, &ImportOptions::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn interaction_example_imports_with_bounds_oriented_by_role() {
    let im = import(
        "TestScenarioForScripts.osm",
        FIXTURE,
        &ImportOptions::default(),
    )
    .unwrap();
    let r = &im.report;
    assert_eq!(
        (r.lanelets, r.corridors, r.exits, r.lane_ends),
        (2, 2, 2, 0)
    );
    assert_eq!(r.merge_point, None);
    let lanes = &im.doc.lanes;
    let l20 = lanes.iter().find(|l| l.id == "ll20").unwrap();
    let l21 = lanes.iter().find(|l| l.id == "ll21").unwrap();
    // lanelet 20 runs east (its ways as stored); 21 runs west: both its ways are stored
    // against its direction (lanelet2 inverts both, as checked against lanelet2 1.2.3)
    assert_eq!(l20.centerline.first(), Some(&[1.0, 2.5]));
    assert_eq!(l20.centerline.last(), Some(&[101.0, 2.5]));
    assert_eq!(l21.centerline.first(), Some(&[101.0, 5.5]));
    assert_eq!(l21.centerline.last(), Some(&[1.0, 5.5]));
    assert!(
        l20.widths
            .iter()
            .chain(&l21.widths)
            .all(|w| (w - 3.0).abs() < 1e-3)
    );
    // they share way 11 in opposite directions: not neighbours
    assert!(l20.left.is_none() && l21.left.is_none() && l20.right.is_none());
    assert_eq!(im.doc.merge_point, None);
    // the drivable area is the union: one rectangle around both
    let road = road_of(&im.text);
    assert!(road.drivable.contains_point(Vec2::new(50.0, 4.0)));
    assert!(!road.drivable.contains_point(Vec2::new(50.0, 7.5)));
    assert_eq!(
        road.drivable.points().len(),
        4,
        "{:?}",
        road.drivable.points()
    );
    assert_eq!(im.doc.source.zone.as_deref(), Some("31N"));
}

#[test]
fn the_origin_shifts_every_point() {
    // an origin 100 m east and 1 m north of (0, 0), in the same zone
    let p = utm::LocalProjector::new(0.0, 0.0);
    let (lat, lon) = p.to_geo(100.0, 1.0);
    let opts = ImportOptions {
        origin: (lat, lon),
        ..ImportOptions::default()
    };
    let im = import("t.osm", FIXTURE, &opts).unwrap();
    let l20 = im.doc.lanes.iter().find(|l| l.id == "ll20").unwrap();
    let [x, y] = l20.centerline[0];
    assert!((x + 99.0).abs() < 1e-3 && (y - 1.5).abs() < 1e-3, "{x} {y}");
    assert_eq!(im.doc.source.origin, Some([lat, lon]));
}

#[test]
fn the_bundled_map_survives_export_and_import() {
    let map = merge_map();
    let osm = export(&map, &ExportOptions::default()).unwrap();
    let im = import("merging_mt.osm", &osm, &ImportOptions::default()).unwrap();
    let orig = Road::from_map(&map).unwrap();
    let back = road_of(&im.text);
    assert_eq!(back.lane_ids(), "left, down, right");
    assert_eq!(im.report.lane_ends, 1);
    assert_eq!(im.report.exits, 1);
    for lane in &orig.lanes {
        let j = back.lane_by_id(&lane.id).unwrap();
        let b = &back.lanes[usize::from(j)];
        assert!(
            (b.centerline.length() - lane.centerline.length()).abs() < 0.05,
            "{}",
            lane.id
        );
        assert_eq!(b.exit, lane.exit);
        let name = |l: Option<rulesim_world::map::LaneIdx>, r: &Road| {
            l.map(|i| r.lanes[usize::from(i)].id.clone())
        };
        assert_eq!(name(b.successor, &back), name(lane.successor, &orig));
        assert_eq!(name(b.left, &back), name(lane.left, &orig));
        assert_eq!(name(b.right, &back), name(lane.right, &orig));
        let mut s = 0.0;
        while s <= lane.centerline.length() {
            let p = lane.centerline.to_cartesian(s, 0.0);
            let f = b.centerline.project(p);
            assert!(f.d.abs() < 0.01, "{} at s={s}: {} m off", lane.id, f.d);
            assert!(
                (b.width_at(f.s) - lane.width_at(s)).abs() < 0.01,
                "{} width at {s}",
                lane.id
            );
            s += 0.5;
        }
    }
    let m = back.merge_point.unwrap();
    assert!((m - Vec2::new(70.0, 0.0)).norm() < 1e-3, "{m:?}");
    for p in [(20.0, -4.0), (100.0, 1.0), (60.0, -1.5)] {
        let p = Vec2::new(p.0, p.1);
        assert_eq!(
            back.drivable.contains_point(p),
            orig.drivable.contains_point(p),
            "{p:?}"
        );
    }
    for p in [(90.0, -2.0), (50.0, 2.0), (20.0, -5.0)] {
        assert!(!back.drivable.contains_point(Vec2::new(p.0, p.1)));
    }
}

#[test]
fn a_bent_merge_keeps_lengths_widths_and_topology() {
    let map = merge_map();
    let opts = ExportOptions {
        bend_radius: Some(120.0),
        ..ExportOptions::default()
    };
    let osm = export(&map, &opts).unwrap();
    let im = import("curved.osm", &osm, &ImportOptions::default()).unwrap();
    let road = road_of(&im.text);
    let id = |s: &str| usize::from(road.lane_by_id(s).unwrap());
    // the continuing lane lies on the arc's radius: its length is kept
    assert!((road.lanes[id("left")].centerline.length() - 70.0).abs() < 0.1);
    assert!((road.lanes[id("down")].centerline.length() - 55.0).abs() < 0.1);
    assert!(
        road.lanes[id("left")].centerline.points().len() > 10,
        "curves keep their points"
    );
    let ramp = &road.lanes[id("right")];
    assert!((ramp.width_at(5.0) - 3.15).abs() < 0.02);
    assert!(ramp.width_at(ramp.centerline.length()) < 0.02);
    assert_eq!(road.lanes[id("left")].right, road.lane_by_id("right"));
    assert_eq!(road.lanes[id("left")].successor, road.lane_by_id("down"));
    let (c, s) = road.merge_corridor().unwrap();
    assert_eq!(road.corridor_of(road.lane_by_id("left").unwrap()), c);
    assert!((s - 70.0).abs() < 0.1, "merge at s = {s}");
    // heading turns by 125 m / 120 m radians over the road (less half a chord's angle at each
    // end: the centerline's chords are up to 4 m long at its 2 cm tolerance)
    let main = &road.corridors[usize::from(c)];
    let turn = main.line.heading_at(main.length()) - main.line.heading_at(0.0);
    assert!((turn - 125.0 / 120.0).abs() < 0.04, "turn {turn}");
}

#[test]
fn osm_xy_copies_are_read_without_projection() {
    let map = merge_map();
    let opts = ExportOptions {
        xy: true,
        ..ExportOptions::default()
    };
    let osm = export(&map, &opts).unwrap();
    assert!(osm.contains(" x=\"") && !osm.contains("lat="));
    let im = import("m.osm_xy", &osm, &ImportOptions::default()).unwrap();
    assert_eq!(im.doc.source.format, "lanelet2-osm-xy");
    assert_eq!(im.doc.source.origin, None);
    let road = road_of(&im.text);
    assert!((road.merge_point.unwrap() - Vec2::new(70.0, 0.0)).norm() < 1e-3);
}

#[test]
fn skipped_relations_are_counted() {
    let t = FIXTURE.replace(
        "</osm>",
        "<relation id=\"30\"><member type=\"way\" ref=\"10\" role=\"refers\"/><tag k=\"type\" v=\"regulatory_element\"/></relation>\n<relation id=\"31\"><member type=\"way\" ref=\"10\" role=\"left\"/><member type=\"way\" ref=\"11\" role=\"right\"/><tag k=\"type\" v=\"lanelet\"/><tag k=\"subtype\" v=\"crosswalk\"/></relation></osm>",
    );
    let im = import("t.osm", &t, &ImportOptions::default()).unwrap();
    let sk: Vec<_> = im
        .report
        .skipped
        .iter()
        .map(|(k, v)| format!("{k}:{v}"))
        .collect();
    assert_eq!(
        sk,
        ["lanelet subtype=crosswalk:1", "type=regulatory_element:1"]
    );
}

#[test]
fn bad_files_name_the_file_the_element_and_the_line() {
    // truncated
    let e = err(&FIXTURE[..FIXTURE.len() / 2]);
    assert!(
        e.starts_with("bad.osm:") && e.contains("not a well-formed XML file"),
        "{e}"
    );
    // a lanelet whose bound is not in the file
    let e = err(&FIXTURE.replace("ref=\"12\" role=\"right\"", "ref=\"99\" role=\"right\""));
    assert!(
        e.contains("bad.osm:34:3: lanelet 21: its right bound, way 99, is not in the file"),
        "{e}"
    );
    // a way with a missing node
    let e = err(&FIXTURE.replace("<nd ref=\"6\" />", "<nd ref=\"66\" />"));
    assert!(
        e.contains("bad.osm:20:3: way 12 (right bound of lanelet 21): node 66 is not in the file"),
        "{e}"
    );
    // a bound with one point
    let e = err(&FIXTURE.replace("    <nd ref=\"2\" />\n", ""));
    assert!(e.contains("way 10 (right bound of lanelet 20): a bound needs at least two distinct points, found 1"), "{e}");
    // crossing bounds: the right bound ends on the left side
    let crossed = FIXTURE.replace(
        "lat=\"0.00000903484\" lon=\"0.00090640957\"",
        "lat=\"0.00005\" lon=\"0.00090640957\"",
    );
    let e = err(&crossed);
    assert!(
        e.contains("lanelet 20: its left bound (way 11) and right bound (way 10) cross at"),
        "{e}"
    );
    // no lanelets
    let e = err(
        "<?xml version=\"1.0\"?>\n<osm version=\"0.6\">\n  <node id=\"1\" lat=\"0\" lon=\"0\"/>\n</osm>\n",
    );
    assert_eq!(
        e,
        "bad.osm: the file has no lanelets (relations with type=lanelet for vehicles)"
    );
    // not OSM at all
    let e = err("<?xml version=\"1.0\"?>\n<map/>\n");
    assert!(
        e.contains("bad.osm:2:1: <map>: expected the root element <osm>"),
        "{e}"
    );
    // a node without coordinates
    let e = err(&FIXTURE.replace("lat=\"0.00000903483\" lon=\"0.00000897435\"", ""));
    assert!(
        e.contains("bad.osm:3:3: node 1: expected attributes lat and lon"),
        "{e}"
    );
    // a member without its role
    let e = err(&FIXTURE.replacen("role=\"left\"", "role=\"lft\"", 1));
    assert!(
        e.contains("lanelet 20: expected exactly one member with role \"left\" (a way), found 0"),
        "{e}"
    );
}

#[test]
fn lanelet2_paths_are_osm_and_osm_xy() {
    let sniff = |p: &str| Lanelet2.sniff(Path::new(p), "");
    assert!(sniff("A.OSM") && sniff("a.osm_xy"));
    assert!(!sniff("a.toml") && !sniff("a.xml"));
}

/// Two lanes side by side separated by way 11 of the given subtype, stored east or west; as
/// lanelet2 1.2.3's routing graph (German vehicle rules) answers for the same files:
/// `dashed_solid` allows the change from the way's left side, `solid_dashed` from its right.
#[test]
fn line_types_allow_lane_changes_as_lanelet2_does() {
    fn two_lanes(sub: &str, west: bool) -> String {
        let mid = if west {
            "<nd ref=\"4\"/><nd ref=\"3\"/>"
        } else {
            "<nd ref=\"3\"/><nd ref=\"4\"/>"
        };
        format!(
            "<osm>\n<node id=\"1\" x=\"0\" y=\"0\"/><node id=\"2\" x=\"10\" y=\"0\"/><node id=\"3\" x=\"0\" y=\"3\"/><node id=\"4\" x=\"10\" y=\"3\"/><node id=\"5\" x=\"0\" y=\"6\"/><node id=\"6\" x=\"10\" y=\"6\"/>\n<way id=\"10\"><nd ref=\"1\"/><nd ref=\"2\"/><tag k=\"type\" v=\"road_border\"/></way>\n<way id=\"11\">{mid}<tag k=\"type\" v=\"line_thin\"/><tag k=\"subtype\" v=\"{sub}\"/></way>\n<way id=\"12\"><nd ref=\"5\"/><nd ref=\"6\"/><tag k=\"type\" v=\"road_border\"/></way>\n<relation id=\"20\"><member type=\"way\" ref=\"11\" role=\"left\"/><member type=\"way\" ref=\"10\" role=\"right\"/><tag k=\"type\" v=\"lanelet\"/></relation>\n<relation id=\"21\"><member type=\"way\" ref=\"12\" role=\"left\"/><member type=\"way\" ref=\"11\" role=\"right\"/><tag k=\"type\" v=\"lanelet\"/></relation>\n</osm>\n"
        )
    }
    // (subtype, stored west, lower lane may go left, upper lane may go right)
    let cases = [
        ("dashed_solid", false, false, true),
        ("dashed_solid", true, true, false),
        ("solid_dashed", false, true, false),
        ("solid_dashed", true, false, true),
        ("dashed", false, true, true),
        ("solid", true, false, false),
    ];
    for (sub, west, lower_left, upper_right) in cases {
        let im = import(
            "two.osm_xy",
            &two_lanes(sub, west),
            &ImportOptions::default(),
        )
        .unwrap();
        let lane = |id: &str| im.doc.lanes.iter().find(|l| l.id == id).unwrap();
        assert_eq!(lane("ll20").left.is_some(), lower_left, "{sub} west={west}");
        assert_eq!(
            lane("ll21").right.is_some(),
            upper_right,
            "{sub} west={west}"
        );
        let solid = !(lower_left && upper_right);
        assert_eq!(
            im.report.notes.is_empty(),
            !solid,
            "{sub}: {:?}",
            im.report.notes
        );
    }
}

mod never_panics {
    use super::*;
    use proptest::prelude::*;

    const CURVED: &str = include_str!("../../../../scenarios/maps/merging_mt_curved.osm");

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Truncated, byte-flipped or spliced files are imported or refused, never a panic.
        #[test]
        fn mutated_files_are_refused_or_imported(
            which in 0usize..2,
            cut in 0.0f64..1.0,
            flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..6),
        ) {
            let base = if which == 0 { FIXTURE } else { CURVED };
            let mut bytes = base.as_bytes().to_vec();
            for (at, b) in flips {
                let i = ((bytes.len() - 1) as f64 * at) as usize;
                bytes[i] = b;
            }
            bytes.truncate(((bytes.len() as f64) * (0.5 + cut / 2.0)) as usize + 1);
            let text = String::from_utf8_lossy(&bytes);
            if let Err(e) = import("m.osm", &text, &ImportOptions::default()) {
                prop_assert!(e.to_string().starts_with("m.osm"), "{}", e);
            }
        }

        /// Moving a node anywhere near the road never panics either (crossing bounds, zero
        /// lengths, inverted lanelets).
        #[test]
        fn moved_nodes_are_refused_or_imported(node in 1usize..7, lat in -0.0001f64..0.0001, lon in -0.0002f64..0.0011) {
            let re = format!("<node id=\"{node}\" visible=\"true\" version=\"1\" lat=\"");
            let start = FIXTURE.find(&re).unwrap();
            let end = start + FIXTURE[start..].find("/>").unwrap();
            let moved = format!("{}{re}{lat:.11}\" lon=\"{lon:.11}\" {}", &FIXTURE[..start], &FIXTURE[end..]);
            if let Err(e) = import("m.osm", &moved, &ImportOptions::default()) {
                prop_assert!(e.to_string().starts_with("m.osm"), "{}", e);
            }
        }
    }
}
