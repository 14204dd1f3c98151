use super::*;
use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;
use rulesim_world::Road;
use rulesim_world::map::{Polyline, Vec2};

use crate::geometry::pose_at;

const FIXTURE: &str =
    include_str!("../../../../scenarios/maps/deu/DR_DEU_Merging_MT_v01_shifted.xodr");
const FIXTURE_PATH: &str = "scenarios/maps/deu/DR_DEU_Merging_MT_v01_shifted.xodr";
const BUNDLED: &str = include_str!("../../../../scenarios/maps/deu_merging_mt.toml");

fn fixture(opts: &ImportOptions) -> Imported {
    import("DR_DEU_Merging_MT_v01_shifted.xodr", FIXTURE, opts).unwrap()
}

fn road_of(text: &str) -> Road {
    let map = MapFile::parse(&SourceText::new("imported.toml", text)).unwrap();
    Road::from_map(&map).unwrap()
}

fn err(text: &str) -> String {
    import("bad.xodr", text, &ImportOptions::default())
        .unwrap_err()
        .to_string()
}

fn v(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0], p[1])
}

/// The bundled map's options: BARK's merge point (966, 1008), BARK's frame.
fn bundled_options() -> ImportOptions {
    ImportOptions {
        name: Some("deu_merging_mt".into()),
        merge_point: Some([966.0, 1008.0]),
        ..ImportOptions::default()
    }
}

#[test]
fn the_bundled_map_imports_as_three_lanes_merging() {
    let im = fixture(&ImportOptions::default());
    let r = &im.report;
    assert_eq!(
        (r.roads, r.lanes, r.corridors, r.exits, r.lane_ends),
        (2, 3, 2, 1, 1)
    );
    assert_eq!(r.skipped.get("lane type=shoulder"), Some(&4));
    assert!(r.notes.is_empty(), "{:?}", r.notes);
    let ids: Vec<&str> = im.doc.lanes.iter().map(|l| l.id.as_str()).collect();
    // the corridor through the merge first, then the ending lane
    assert_eq!(ids, ["r0_s0_m2", "r1_s0_m2", "r0_s0_m3"]);
    let [through, on, ramp] = &im.doc.lanes[..] else {
        unreachable!()
    };
    assert_eq!(through.successors, ["r1_s0_m2"]);
    assert_eq!(through.right.as_deref(), Some("r0_s0_m3"));
    assert_eq!(ramp.left.as_deref(), Some("r0_s0_m2"));
    assert!(on.exit && !through.exit && !ramp.exit && ramp.successors.is_empty());
    // right lanes run along the reference line, which heads west here
    assert!(through.centerline[0][0] > through.centerline.last().unwrap()[0]);
    // the ramp tapers to nothing: a lane end
    assert!(ramp.widths[0] > 3.0 && *ramp.widths.last().unwrap() < 0.01);
    // the merge point is where the ramp's end meets the through lane, on the through lane
    let m = v(r.merge_point.unwrap());
    let end = v(*ramp.centerline.last().unwrap());
    let line = Polyline::new(through.centerline.iter().map(|p| v(*p)).collect()).unwrap();
    assert!(
        line.project(m).d.abs() < 1e-3 && (m - end).norm() < 1.5,
        "{m:?}"
    );
    // few points: the straight parts are single segments
    for (id, n) in &r.points {
        assert!(*n <= 20, "{id}: {n} points");
    }
    // it builds a road whose lanes lie inside the drivable area, shoulders included
    let road = road_of(&im.text);
    assert!(road.drivable.contains_point(Vec2::new(966.0, 1008.0)));
    assert!(!road.drivable.contains_point(Vec2::new(966.0, 1012.0)));
}

#[test]
fn the_header_offset_is_applied_unless_asked_not_to() {
    let bark = fixture(&ImportOptions::default());
    let own = fixture(&ImportOptions {
        header_offset: false,
        ..ImportOptions::default()
    });
    assert_eq!(
        bark.report.header_offset,
        Some(xodr::Offset {
            x: 0.0,
            y: -0.4,
            hdg: 0.0
        })
    );
    assert_eq!(own.report.header_offset, None);
    for (a, b) in bark.doc.lanes.iter().zip(&own.doc.lanes) {
        for (p, q) in a.centerline.iter().zip(&b.centerline) {
            assert!((p[0] - q[0]).abs() < 2e-4 && (p[1] - (q[1] - 0.4)).abs() < 2e-4);
        }
    }
    assert!(
        bark.text
            .contains("header offset x = 0, y = -0.4, hdg = 0 applied")
    );
    assert!(own.text.contains("header offset not applied"));
}

/// Every lane's exact centre (its borders' mean at 1 cm steps of s) lies within the
/// simplification tolerance of the written centre line, and its exact width within the same of
/// the written one, interpolated.
#[test]
fn centre_lines_and_widths_lie_within_the_tolerance_of_the_exact_lanes() {
    let opts = ImportOptions {
        header_offset: false,
        ..ImportOptions::default()
    };
    let parsed = xodr::parse("f.xodr", FIXTURE).unwrap();
    let im = fixture(&opts);
    let (mut worst_d, mut worst_w) = (0.0f64, 0.0f64);
    for lane in &im.doc.lanes {
        let road = &parsed.roads[usize::from(lane.id.as_bytes()[1] - b'0')];
        let id: i32 = -lane.id[7..].parse::<i32>().unwrap();
        let line = Polyline::new(lane.centerline.iter().map(|p| v(*p)).collect()).unwrap();
        let n = (road.length / 0.01) as usize;
        for i in 0..=n {
            let s = road.length * i as f64 / n as f64;
            let pose = pose_at(road, s);
            let [_, right] = convert::borders("f.xodr", road, 0, s).unwrap();
            let j = id.unsigned_abs() as usize;
            let exact = pose.lateral((right[j - 1] + right[j]) / 2.0);
            let w = right[j - 1] - right[j];
            let f = line.project(exact);
            let d = (line.to_cartesian(f.s.clamp(0.0, line.length()), 0.0) - exact).norm();
            let seg = line.segment_at(f.s.clamp(0.0, line.length()));
            let pts = line.points();
            let u =
                ((f.s - line.cumulative()[seg]) / (pts[seg + 1] - pts[seg]).norm()).clamp(0.0, 1.0);
            let ow = lane.widths[seg] + (lane.widths[seg + 1] - lane.widths[seg]) * u;
            worst_d = worst_d.max(d);
            worst_w = worst_w.max((ow - w).abs());
        }
    }
    let _ = std::io::Write::write_fmt(
        &mut std::io::stderr(),
        format_args!(
            "largest deviations from the exact lanes: centre line {worst_d:.4} m, width {worst_w:.4} m\n"
        ),
    );
    // the written points are rounded to 0.1 mm
    assert!(worst_d <= 0.0201, "centre line {worst_d} m off");
    assert!(worst_w <= 0.0201, "width {worst_w} m off");
}

#[test]
fn the_bundled_rulesim_map_is_a_fresh_import() {
    let im = import(FIXTURE_PATH, FIXTURE, &bundled_options()).unwrap();
    assert_eq!(
        im.text, BUNDLED,
        "scenarios/maps/deu_merging_mt.toml differs from a fresh import (regenerate: scenarios/maps/deu/README.md)"
    );
    assert_eq!(im.report.merge_point, Some([966.0, 1008.0]));
    assert!(im.report.computed_merge_point.is_some());
    road_of(&im.text);
}

/// A file of these roads (no header offset).
fn xodr(roads: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<OpenDRIVE>\n<header revMajor=\"1\" revMinor=\"4\"/>\n{roads}</OpenDRIVE>\n"
    )
}

/// A lane element.
fn lane(id: i32, kind: &str, width: &str, extra: &str) -> String {
    format!(
        "<lane id=\"{id}\" type=\"{kind}\"><width sOffset=\"0\" a=\"{width}\" b=\"0\" c=\"0\" d=\"0\"/>{extra}</lane>\n"
    )
}

/// A road along one geometry with one lane section.
fn road(id: &str, len: f64, geometry: &str, link: &str, left: &str, right: &str) -> String {
    format!(
        "<road id=\"{id}\" length=\"{len}\" junction=\"-1\"><link>{link}</link>\n<planView>{geometry}</planView>\n<lanes><laneSection s=\"0\"><left>{left}</left><center><lane id=\"0\" type=\"none\"/></center><right>{right}</right></laneSection></lanes></road>\n"
    )
}

fn doc_lane<'a>(im: &'a Imported, id: &str) -> &'a rulesim_schemas::map::LaneSpec {
    im.doc.lanes.iter().find(|l| l.id == id).unwrap()
}

#[test]
fn left_lanes_run_against_the_reference_line_and_right_lanes_along_it() {
    let text = xodr(&road(
        "a",
        100.0,
        "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"100\"><line/></geometry>",
        "",
        &lane(1, "driving", "3.5", ""),
        &(lane(-1, "driving", "3.5", "") + &lane(-2, "border", "0.5", "")),
    ));
    let im = import("two_way.xodr", &text, &ImportOptions::default()).unwrap();
    let right = doc_lane(&im, "ra_s0_m1");
    let left = doc_lane(&im, "ra_s0_p1");
    assert_eq!(right.centerline, [[0.0, -1.75], [100.0, -1.75]]);
    assert_eq!(left.centerline, [[100.0, 1.75], [0.0, 1.75]]);
    // opposite directions: not neighbours; both leave the map
    assert!(right.left.is_none() && left.left.is_none() && right.exit && left.exit);
    assert_eq!(im.doc.merge_point, None);
    // the border widens the drivable area
    let road = road_of(&im.text);
    assert!(road.drivable.contains_point(Vec2::new(50.0, -3.7)));
    assert!(!road.drivable.contains_point(Vec2::new(50.0, -4.1)));
    assert!(road.drivable.contains_point(Vec2::new(50.0, 3.4)));
}

#[test]
fn road_marks_that_forbid_changes_make_no_neighbours() {
    let mark =
        |change: &str| format!("<roadMark sOffset=\"0\" type=\"solid\" laneChange=\"{change}\"/>");
    for (change, left_ok, right_ok) in [
        ("both", true, true),
        ("none", false, false),
        // from -2 (increase: to -1) only
        ("increase", true, false),
        ("decrease", false, true),
    ] {
        let text = xodr(&road(
            "a",
            50.0,
            "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"50\"><line/></geometry>",
            "",
            "",
            &(lane(-1, "driving", "3", &mark(change)) + &lane(-2, "driving", "3", "")),
        ));
        let im = import("marks.xodr", &text, &ImportOptions::default()).unwrap();
        let (inner, outer) = (doc_lane(&im, "ra_s0_m1"), doc_lane(&im, "ra_s0_m2"));
        assert_eq!(inner.right.is_some(), right_ok, "{change}");
        assert_eq!(outer.left.is_some(), left_ok, "{change}");
        let notes = im.report.notes.len();
        assert_eq!(
            notes,
            usize::from(!left_ok) + usize::from(!right_ok),
            "{change}"
        );
    }
}

#[test]
fn road_links_continue_lanes_into_roads_that_meet_at_their_end() {
    // road a runs east from x = 0 to 50; road b runs west from x = 100 to 50 and meets a with
    // its end: a's lane -1 continues into b's lane 1, which runs east against b's reference
    let a = road(
        "a",
        50.0,
        "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"50\"><line/></geometry>",
        "<successor elementType=\"road\" elementId=\"b\" contactPoint=\"end\"/>",
        "",
        &lane(-1, "driving", "3", "<link><successor id=\"1\"/></link>"),
    );
    let b = road(
        "b",
        50.0,
        &format!(
            "<geometry s=\"0\" x=\"100\" y=\"0\" hdg=\"{}\" length=\"50\"><line/></geometry>",
            std::f64::consts::PI
        ),
        "<successor elementType=\"road\" elementId=\"a\" contactPoint=\"end\"/>",
        &lane(1, "driving", "3", "<link><successor id=\"-1\"/></link>"),
        "",
    );
    let im = import("linked.xodr", &xodr(&(a + &b)), &ImportOptions::default()).unwrap();
    let first = doc_lane(&im, "ra_s0_m1");
    let second = doc_lane(&im, "rb_s0_p1");
    assert_eq!(first.successors, ["rb_s0_p1"]);
    assert!(second.exit && !first.exit);
    assert_eq!(second.centerline[0], [50.0, -1.5]);
    assert_eq!(*second.centerline.last().unwrap(), [100.0, -1.5]);
    assert_eq!(im.report.corridors, 1);
}

#[test]
fn lane_offsets_sections_and_width_records_shape_the_lanes() {
    // two sections; a lane offset rising linearly by 1 m over the road; in the second section
    // lane -1 widens from 3 m by 0.1 m per m from 10 m into it
    let text = xodr(
        "<road id=\"7\" length=\"100\"><planView><geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"100\"><line/></geometry></planView>\n\
<lanes><laneOffset s=\"0\" a=\"0\" b=\"0.01\" c=\"0\" d=\"0\"/>\n\
<laneSection s=\"0\"><right><lane id=\"-1\" type=\"driving\"><link><successor id=\"-1\"/></link><width sOffset=\"0\" a=\"3\" b=\"0\" c=\"0\" d=\"0\"/></lane></right></laneSection>\n\
<laneSection s=\"40\"><right><lane id=\"-1\" type=\"driving\"><link><predecessor id=\"-1\"/></link><width sOffset=\"0\" a=\"3\" b=\"0\" c=\"0\" d=\"0\"/><width sOffset=\"10\" a=\"3\" b=\"0.1\" c=\"0\" d=\"0\"/></lane></right></laneSection></lanes></road>\n",
    );
    let im = import("sections.xodr", &text, &ImportOptions::default()).unwrap();
    let a = doc_lane(&im, "r7_s0_m1");
    let b = doc_lane(&im, "r7_s1_m1");
    assert_eq!(a.successors, ["r7_s1_m1"]);
    assert_eq!(a.centerline, [[0.0, -1.5], [40.0, -1.1]]);
    assert_eq!(b.centerline[0], [40.0, -1.1]);
    // at s = 100: offset 1, width 3 + 0.1 * 50 = 8, centre at 1 - 4
    assert_eq!(*b.centerline.last().unwrap(), [100.0, -3.0]);
    assert_eq!(*b.widths.last().unwrap(), 8.0);
    assert_eq!(b.centerline.len(), 3, "{:?}", b.centerline);
}

#[test]
fn curved_reference_lines_of_every_kind_give_lanes_along_them() {
    // an arc of radius 50 over a quarter turn, then a spiral back to straight, a poly3 and a
    // paramPoly3: the lane 2 m right of it keeps its width and the road's length
    let r = 50.0;
    let quarter = std::f64::consts::FRAC_PI_2 * r;
    let g = [
        format!(
            "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"{quarter}\"><arc curvature=\"{}\"/></geometry>",
            1.0 / r
        ),
        format!(
            "<geometry s=\"{quarter}\" x=\"{r}\" y=\"{r}\" hdg=\"{}\" length=\"20\"><spiral curvStart=\"0.02\" curvEnd=\"0\"/></geometry>",
            std::f64::consts::FRAC_PI_2
        ),
    ];
    // where the spiral ends
    let rd = xodr::parse(
        "c.xodr",
        &xodr(&road(
            "c",
            quarter + 20.0,
            &g.concat(),
            "",
            "",
            &lane(-1, "driving", "4", ""),
        )),
    )
    .unwrap()
    .roads
    .remove(0);
    let end = pose_at(&rd, quarter + 20.0);
    let g3 = format!(
        "<geometry s=\"{}\" x=\"{}\" y=\"{}\" hdg=\"{}\" length=\"10\"><poly3 a=\"0\" b=\"0\" c=\"0.01\" d=\"0\"/></geometry>",
        quarter + 20.0,
        end.p.x,
        end.p.y,
        end.hdg
    );
    let len = quarter + 30.0;
    let text = xodr(&road(
        "c",
        len,
        &(g.concat() + &g3),
        "",
        "",
        &lane(-1, "driving", "4", ""),
    ));
    let im = import("curves.xodr", &text, &ImportOptions::default()).unwrap();
    let l = doc_lane(&im, "rc_s0_m1");
    assert!(l.widths.iter().all(|w| (w - 4.0).abs() < 1e-9));
    // on the arc the lane is a circle of radius 52 about (0, 50)
    let on_arc: Vec<&[f64; 2]> = l.centerline.iter().filter(|p| p[1] < r - 0.5).collect();
    assert!(on_arc.len() > 5);
    for p in on_arc {
        let rr = p[0].hypot(p[1] - r);
        assert!((rr - 52.0).abs() < 0.021, "{p:?}: {rr}");
    }
    let line = Polyline::new(l.centerline.iter().map(|p| v(*p)).collect()).unwrap();
    // the lane is the reference line offset by 2 m to the outside of its left turns: longer
    // by the total turn times 2 m (within the chords of the simplification)
    let turn = std::f64::consts::FRAC_PI_2 + 0.02 * 20.0 / 2.0 + (0.02 * 10.0f64).atan();
    let want = len + 2.0 * turn;
    assert!(
        (line.length() - want).abs() < 0.05,
        "{} vs {want}",
        line.length()
    );
    // paramPoly3 in both ranges gives the same lane
    let pp = |range: &str, b: f64, c: f64| {
        xodr(&road(
            "p",
            30.0,
            &format!(
                "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"30\"><paramPoly3 aU=\"0\" bU=\"{b}\" cU=\"0\" dU=\"0\" aV=\"0\" bV=\"0\" cV=\"{c}\" dV=\"0\" pRange=\"{range}\"/></geometry>"
            ),
            "",
            "",
            &lane(-1, "driving", "3", ""),
        ))
    };
    let a = import("pp.xodr", &pp("arcLength", 1.0, 0.001), &Default::default()).unwrap();
    let b = import("pp.xodr", &pp("normalized", 30.0, 0.9), &Default::default()).unwrap();
    assert_eq!(a.doc.lanes[0].centerline, b.doc.lanes[0].centerline);
}

#[test]
fn bad_files_name_the_file_the_element_and_the_line() {
    let cases: Vec<(String, &str)> = vec![
        (
            FIXTURE[..FIXTURE.len() / 2].to_string(),
            "bad.xodr:90:123: not a well-formed XML file: the text ends before its root element is closed",
        ),
        (
            FIXTURE.replacen(" length=\"4.9225353146642634e+0\"", "", 1),
            "bad.xodr:18:13: road 0 geometry: <geometry>: expected an attribute length=\"...\"",
        ),
        (
            FIXTURE.replacen("a=\"2.7698639143845525e+0\"", "a=\"wide\"", 1),
            "bad.xodr:83:25: road 0 lane -2: <width>: attribute a=\"wide\": expected a finite number",
        ),
        (
            FIXTURE.replacen("<line/>", "<clothoid/>", 1),
            "bad.xodr:19:17: road 0 geometry: unknown geometry kind <clothoid>",
        ),
        (
            FIXTURE.replacen(
                "elementId=\"1\" contactPoint=\"start\"",
                "elementId=\"7\" contactPoint=\"start\"",
                1,
            ),
            "bad.xodr:12:13: road 0 successor: road 7 is not in the file",
        ),
        (
            FIXTURE.replacen("<successor id=\"-2\"/>", "<successor id=\"-5\"/>", 1),
            "bad.xodr:81:29: road 0 lane -2: links to lane -5, which is not in road 1's lane section at s = 0",
        ),
        (
            FIXTURE.replacen("length=\"4.9225353146642634e+0\"", "length=\"0\"", 1),
            "bad.xodr:18:13: road 0 geometry: <geometry>: length = 0: expected a length > 0",
        ),
        (
            FIXTURE.replacen("length=\"7.3979999999999990e+1\"", "length=\"-74\"", 1),
            "bad.xodr:10:5: road 0: length = -74: expected a length > 0",
        ),
        (
            FIXTURE.replace("type=\"driving\"", "type=\"sidewalk\""),
            "bad.xodr: the file has no driving lanes",
        ),
        (
            FIXTURE.replacen("<lane id=\"-3\"", "<lane id=\"-5\"", 1),
            "bad.xodr:98:21: road 0 lane -4: the lanes in <right> must be numbered -1, -2, ...",
        ),
        (
            FIXTURE.replacen("<lane id=\"-2\" type=\"driving\"", "<lane id=\"-2\"", 1),
            "bad.xodr:79:21: road 0 lane -2: <lane>: expected an attribute type=\"...\"",
        ),
        (
            "<osm/>".to_string(),
            "bad.xodr:1:1: <osm>: expected the root element <OpenDRIVE>",
        ),
    ];
    for (text, want) in cases {
        let e = err(&text);
        assert!(e.starts_with(want), "want {want}\n got {e}");
    }
}

#[test]
fn options_are_checked() {
    let e = import(
        "f.xodr",
        FIXTURE,
        &ImportOptions {
            merge_point: Some([f64::NAN, 0.0]),
            ..ImportOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, ImportError::Options(_)), "{e}");
    let e = import(
        "f.xodr",
        FIXTURE,
        &ImportOptions {
            speed_limit_mps: Some(0.0),
            ..ImportOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, ImportError::Options(_)), "{e}");
    // the file's speed (30 mph) unless one is given
    let im = fixture(&ImportOptions::default());
    assert_eq!(im.doc.speed_limit_mps, 13.4112);
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Any truncation before the root's end is refused with an error, never a panic.
        #[test]
        fn truncated_files_are_refused(cut in 0usize..12_587) {
            let end = FIXTURE.rfind("</OpenDRIVE>").unwrap() + "</OpenDRIVE>".len() - 1;
            let cut = cut.min(end);
            let cut = (0..=cut).rev().find(|&c| FIXTURE.is_char_boundary(c)).unwrap();
            prop_assert!(import("t.xodr", &FIXTURE[..cut], &ImportOptions::default()).is_err());
        }

        /// A digit changed anywhere imports or is refused, never panics.
        #[test]
        fn mutated_numbers_import_or_are_refused(at in 0usize..12_587, digit in 0u8..10) {
            let bytes = FIXTURE.as_bytes();
            let at = (at..bytes.len()).find(|&i| bytes[i].is_ascii_digit());
            if let Some(at) = at {
                let mut b = bytes.to_vec();
                b[at] = b'0' + digit;
                let text = String::from_utf8(b).unwrap();
                let _ = import("m.xodr", &text, &ImportOptions::default());
            }
        }
    }
}
