//! Lanelets to a rulesim road: one lane per lanelet (successor, neighbours, exit or lane end),
//! the merge point, and the drivable area as the union of the lanelets, by the conventions
//! every importer shares (`rulesim-mapkit`: the lanelets handed over as [`LaneIn`]s to
//! [`pick_successors`] and [`arrange`], their rings to [`union_outline`], written as a
//! [`MapDoc`]).

use std::collections::BTreeMap;

use rulesim_mapkit::{
    ImportError, LaneIn, MapDoc, Report, arrange, pick_successors, union_outline, valid_id,
};
use rulesim_schemas::map::{MAP_FORMAT, MAP_VERSION, MapSource};
use rulesim_world::map::Vec2;

use crate::lanelets::Topology;

/// The road of a topology.
pub fn build(
    file: &str,
    topo: &Topology,
    name: String,
    speed_limit_mps: f64,
    source: MapSource,
) -> Result<(MapDoc, Report), ImportError> {
    let ll = &topo.lanelets;
    let n = ll.len();
    let mut report = Report {
        lanelets: n,
        skipped: topo.skipped.clone(),
        ..Report::default()
    };
    // lane ids: the lanelet's name where it is a valid, unique rulesim id, else ll<id>
    let mut names: BTreeMap<String, u32> = BTreeMap::new();
    for l in ll {
        if let Some(nm) = l.name.as_deref().filter(|s| valid_id(s)) {
            *names.entry(nm.to_string()).or_insert(0) += 1;
        }
    }
    let lanes: Vec<LaneIn> = ll
        .iter()
        .enumerate()
        .map(|(i, l)| LaneIn {
            id: match l.name.as_deref() {
                Some(nm) if valid_id(nm) && names[nm] == 1 && !nm.starts_with("ll") => {
                    nm.to_string()
                }
                _ if l.id < 0 => format!("ll_n{}", l.id.unsigned_abs()),
                _ => format!("ll{}", l.id),
            },
            center: l.center.clone(),
            widths: l.widths.clone(),
            successors: topo.successors[i].clone(),
            left: topo.left[i],
            right: topo.right[i],
            adjacent_left: topo.adjacent_left[i],
            adjacent_right: topo.adjacent_right[i],
            lanelet: Some(l.id),
        })
        .collect();
    let succ = pick_successors(&lanes, &|a| format!("lanelet {}", ll[a].id), &mut report);
    for a in 0..n {
        for (kind, nb) in [
            ("left", topo.adjacent_left[a]),
            ("right", topo.adjacent_right[a]),
        ] {
            if let Some(b) = nb {
                report.notes.push(format!(
                    "lanelet {} and its {kind} neighbour {} are separated by a line that forbids lane changes: not neighbours for rulesim",
                    ll[a].id, ll[b].id
                ));
            }
        }
    }
    let arranged = arrange(&lanes, &succ, &mut report).map_err(|i| {
        ImportError::element(
            file,
            ll[i].at,
            &format!("lanelet {}", ll[i].id),
            "lies on a cycle of successors: rulesim roads need lanes that start somewhere".into(),
        )
    })?;
    // every lanelet's ring: right bound forward, left bound backward
    let rings: Vec<Vec<(i64, Vec2)>> = ll
        .iter()
        .map(|l| {
            let right = l
                .right
                .nodes
                .iter()
                .copied()
                .zip(l.right.pts.iter().copied());
            let left = l.left.nodes.iter().copied().zip(l.left.pts.iter().copied());
            right.chain(left.rev()).collect()
        })
        .collect();
    let drivable = union_outline(
        &rings,
        "lanelets",
        &|id, _| format!("node {id}"),
        &mut report,
    )
    .map_err(|message| ImportError::Map {
        file: file.to_string(),
        message,
    })?;
    let doc = MapDoc {
        format: MAP_FORMAT,
        version: MAP_VERSION,
        name,
        speed_limit_mps,
        source,
        drivable_area: drivable,
        merge_point: arranged.merge_point,
        lanes: arranged.lanes,
    };
    Ok((doc, report))
}
