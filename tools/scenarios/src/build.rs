//! The scenario builder: every vehicle of a recording as the ego once (an INTERACTION track
//! file, or a CommonRoad scenario's dynamic obstacles, [`read_tracks`]).
//!
//! Rules: a vehicle's start is its first frame with its box fully inside the drivable polygon
//! and its heading within [`ALIGN_TOL_RAD`] of the direction of the lane its centre lies in.
//! The other vehicles valid at that frame start from their recorded pose
//! (`{x, y, theta, v = hypot(vx, vy)}`); those becoming valid later (within the time limit)
//! get `entry_tick` = frames / 2 (0.2 s ticks) at their first valid frame an even number of
//! frames after the ego's start. Goal: the 12 m x 12 m axis-aligned square centred at the
//! ego's last recorded position; time limit 30 s; default behaviors (v0 10 m/s, ego 14 m/s).
//!
//! The files are written through serde ([`ScenarioToml`], the scenario format's fields in
//! file order) into a TOML document: `[goal]` and `[[agents]]` as tables, each agent's start
//! as an inline table, numbers with a fixed number of decimals (3; headings 4; the time limit
//! 1), so that a rebuilt set is byte for byte the bundled `scenarios/merge100/`.

use std::collections::BTreeMap;
use std::path::{Component, Path};

use rulesim_world::Road;
use rulesim_world::generation::{FRAME_MS, Track, TrackPoint};
use rulesim_world::map::{Polygon, Vec2};
use rulesim_world::mechanics::collide;
use rulesim_world::mechanics::{Vehicle, VehicleState, wrap_angle};
use serde::Serialize;
use toml_edit::{ArrayOfTables, DocumentMut, Item, Table, Value};

use crate::tracks::{TracksError, parse_tracks};
use crate::{MapError, load_road};

/// Heading tolerance to the lane direction for a valid start (rad, about 11.5°).
pub const ALIGN_TOL_RAD: f64 = 0.2;
/// Side of the goal square, turned along the lane (m).
pub const GOAL_SIDE: f64 = 12.0;
/// Episode time limit of built scenarios (s).
pub const TIME_LIMIT_S: f64 = 30.0;
/// Recording frames per scenario tick (10 Hz frames, 0.2 s ticks).
pub const FRAMES_PER_TICK: u64 = 2;

/// A built scenario file, as serde writes it (fields in file order).
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioToml {
    /// `rulesim-scenario`.
    pub format: &'static str,
    /// 1.
    pub version: u32,
    /// The file stem, e.g. `s0001_ego12`.
    pub name: String,
    /// Where it came from.
    pub description: String,
    /// The map, relative to the scenario's folder.
    pub map: String,
    /// The ego's id.
    pub ego: u32,
    /// Time limit (s).
    pub time_limit_s: f64,
    /// The goal region.
    pub goal: GoalToml,
    /// The ego first, then the others by entry tick and id.
    pub agents: Vec<AgentToml>,
}

/// The `[goal]` table.
#[derive(Debug, Clone, Serialize)]
pub struct GoalToml {
    /// Corners, counter-clockwise.
    pub polygon: Vec<[f64; 2]>,
}

/// One `[[agents]]` table.
#[derive(Debug, Clone, Serialize)]
pub struct AgentToml {
    /// Track id.
    pub id: u32,
    /// Box length (m).
    pub length: f64,
    /// Box width (m).
    pub width: f64,
    /// Tick of entry (absent: present from the start).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub entry_tick: Option<u64>,
    /// Pose and speed at entry.
    pub start: StartToml,
}

/// An agent's `start = { x, y, theta, v }`.
#[derive(Debug, Clone, Serialize)]
pub struct StartToml {
    /// Box centre x (m).
    pub x: f64,
    /// Box centre y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Speed (m/s).
    pub v: f64,
}

/// Decimals a number is written with, by its key.
fn decimals(key: &str) -> usize {
    match key {
        "time_limit_s" => 1,
        "theta" => 4,
        _ => 3,
    }
}

/// Writes numbers with their fixed decimals (`-6.000`, not `-6.0`), keeping their spacing.
fn fix_number(v: &mut Value, dec: usize) {
    match v {
        Value::Float(f) => {
            let text = format!("{:.dec$}", f.value());
            if let Ok(mut fixed) = text.parse::<Value>() {
                *fixed.decor_mut() = f.decor().clone();
                *v = fixed;
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|x| fix_number(x, dec)),
        Value::InlineTable(t) => t
            .iter_mut()
            .for_each(|(k, x)| fix_number(x, decimals(k.get()))),
        _ => {}
    }
}

fn fix_numbers(t: &mut Table) {
    for (k, item) in t.iter_mut() {
        let dec = decimals(k.get());
        match item {
            Item::Value(v) => fix_number(v, dec),
            Item::Table(t) => fix_numbers(t),
            Item::ArrayOfTables(a) => a.iter_mut().for_each(fix_numbers),
            Item::None => {}
        }
    }
}

impl ScenarioToml {
    /// The file's text: serialised by serde, `goal` and `agents` as (array of) tables with a
    /// blank line before each, numbers with their fixed decimals.
    pub fn to_toml(&self) -> Result<String, toml_edit::ser::Error> {
        let mut doc: DocumentMut = toml_edit::ser::to_document(self)?;
        if let Some(Item::Value(Value::InlineTable(goal))) = doc.get_mut("goal") {
            let mut t = std::mem::take(goal).into_table();
            t.decor_mut().set_prefix("\n");
            doc.insert("goal", Item::Table(t));
        }
        if let Some(Item::Value(Value::Array(agents))) = doc.get_mut("agents") {
            let mut tables = ArrayOfTables::new();
            for a in std::mem::take(agents).into_iter() {
                if let Value::InlineTable(a) = a {
                    let mut t = a.into_table();
                    t.decor_mut().set_prefix("\n");
                    tables.push(t);
                }
            }
            doc.insert("agents", Item::ArrayOfTables(tables));
        }
        fix_numbers(doc.as_table_mut());
        Ok(doc.to_string())
    }
}

/// A scenario built from a recording.
#[derive(Debug, Clone)]
pub struct BuiltScenario {
    /// File stem, e.g. `s0001_ego12`.
    pub name: String,
    /// The ego's track id.
    pub ego: u32,
    /// The scenario file's text.
    pub text: String,
}

/// What [`build_scenarios`] made.
#[derive(Debug, Clone, Default)]
pub struct BuildOutcome {
    /// One per ego, in ascending track id.
    pub scenarios: Vec<BuiltScenario>,
    /// Skipped egos per reason.
    pub skipped: BTreeMap<String, u32>,
    /// Other agents left out of a scenario because they overlapped one placed before them.
    pub dropped_agents: u32,
}

impl BuildOutcome {
    /// The number of skipped egos.
    pub fn skipped_total(&self) -> u32 {
        self.skipped.values().sum()
    }
}

/// Why scenarios could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The recording cannot be read.
    #[error("cannot read {path}: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The recording is not a track file.
    #[error(transparent)]
    Tracks(#[from] TracksError),
    /// The map does not load.
    #[error(transparent)]
    Map(#[from] MapError),
    /// A CommonRoad scenario that cannot be read.
    #[error(transparent)]
    CommonRoad(#[from] rulesim_commonroad::ImportError),
    /// A CommonRoad scenario without a recorded vehicle.
    #[error(
        "{path}: no dynamic obstacle of a vehicle type (car, truck, bus, ...): nothing to build scenarios from"
    )]
    NoVehicles {
        /// The file.
        path: String,
    },
    /// A file or folder could not be written or listed.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted.
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A scenario could not be serialised.
    #[error("scenario {name}: {cause}")]
    Serialize {
        /// The scenario.
        name: String,
        /// Why.
        cause: toml_edit::ser::Error,
    },
}

pub(crate) fn vehicle(t: &Track, p: &TrackPoint) -> Vehicle {
    let st = VehicleState {
        x: p.x,
        y: p.y,
        theta: wrap_angle(p.psi),
        v: p.vx.hypot(p.vy),
    };
    Vehicle::new(
        t.id.into(),
        t.length,
        t.width,
        st,
        Default::default(),
        Default::default(),
        0,
    )
}

/// True if the recorded state has the box fully on the road and the heading within
/// [`ALIGN_TOL_RAD`] of the direction of the lane the centre lies in.
pub fn on_road_aligned(road: &Road, t: &Track, p: &TrackPoint) -> bool {
    let v = vehicle(t, p);
    if !road.drivable.contains_convex(&v.corners()) {
        return false;
    }
    let Some((lane, f)) = road.lane_at(Vec2::new(p.x, p.y)) else {
        return false;
    };
    let heading = road.lanes[usize::from(lane)].centerline.heading_at(f.s);
    wrap_angle(p.psi - heading).abs() <= ALIGN_TOL_RAD
}

/// The goal: a [`GOAL_SIDE`] square around the track's last position, turned to the direction
/// of the nearest lane that goes on (an exit or a lane with a successor; a vehicle's goal lies
/// downstream, never along an ending lane's taper). On a road along x it is axis-aligned,
/// exactly; on a curved road it lies along the lane.
fn goal_square(road: &Road, c: (f64, f64)) -> [[f64; 2]; 4] {
    let h = GOAL_SIDE / 2.0;
    let p = Vec2::new(c.0, c.1);
    let gap = |l: &rulesim_world::map::Lane| {
        let f = l.centerline.project(p);
        let s = f.s.clamp(0.0, l.centerline.length());
        let d = (p - l.centerline.to_cartesian(s, 0.0)).norm() - l.width_at(s) / 2.0;
        (d.max(0.0), s)
    };
    let going_on = road
        .lanes
        .iter()
        .filter(|l| l.exit || l.successor.is_some())
        .map(|l| (gap(l), l))
        .min_by(|a, b| a.0.0.total_cmp(&b.0.0));
    let th = match going_on {
        Some(((_, s), l)) => l.centerline.heading_at(s),
        None => {
            let l = &road.lanes[usize::from(road.nearest_lane(p))];
            l.centerline.heading_at(gap(l).1)
        }
    };
    let (sin, cos) = th.sin_cos();
    let corner = |u: f64, v: f64| [c.0 + u * cos - v * sin, c.1 + u * sin + v * cos];
    [corner(-h, -h), corner(h, -h), corner(h, h), corner(-h, h)]
}

/// The agents of the scenario with track `e` as the ego, `(track, point, entry tick)`, the ego
/// first; `None` if the ego overlaps another vehicle at its start.
fn agents_for(
    tracks: &[Track],
    first_valid: &[Option<usize>],
    road: &Road,
    e: usize,
    start: TrackPoint,
    dropped: &mut u32,
) -> Option<Vec<(usize, TrackPoint, u64)>> {
    let f0 = start.frame;
    let max_frames = (TIME_LIMIT_S * 1000.0) as u64 / FRAME_MS;
    let mut agents: Vec<(usize, TrackPoint, u64)> = vec![(e, start, 0)];
    for (j, t) in tracks.iter().enumerate() {
        if j == e {
            continue;
        }
        let Some(kv) = first_valid[j] else { continue };
        let fv = t.points[kv].frame;
        if fv <= f0 {
            // present at the ego's start: from its state there, if still valid
            if let Some(p) = t.points.iter().find(|p| p.frame == f0)
                && on_road_aligned(road, t, p)
            {
                agents.push((j, *p, 0));
            }
        } else if fv - f0 < max_frames {
            // enters later: its first valid frame on a tick boundary
            let entry = t.points[kv..].iter().find(|p| {
                (p.frame - f0).is_multiple_of(FRAMES_PER_TICK) && on_road_aligned(road, t, p)
            });
            if let Some(p) = entry
                && p.frame - f0 < max_frames
            {
                agents.push((j, *p, (p.frame - f0) / FRAMES_PER_TICK));
            }
        }
    }
    // overlaps among agents appearing at the same tick
    let ego_id = tracks[e].id;
    let mut placed: Vec<(Vehicle, u64)> = Vec::with_capacity(agents.len());
    let mut kept = Vec::with_capacity(agents.len());
    for (j, p, tick) in agents {
        let v = vehicle(&tracks[j], &p);
        if let Some((o, _)) = placed.iter().find(|(o, t)| *t == tick && collide(o, &v)) {
            if tick == 0 && o.id.get() == ego_id {
                return None;
            }
            *dropped += 1;
            continue;
        }
        placed.push((v, tick));
        kept.push((j, p, tick));
    }
    kept[1..].sort_by_key(|&(j, _, tick)| (tick, tracks[j].id));
    Some(kept)
}

/// Builds one scenario per track as the ego. `map` is written as the scenario's `map` field;
/// `source` names the recording in the descriptions.
pub fn build_scenarios(
    tracks: &[Track],
    road: &Road,
    map: &str,
    source: &str,
) -> Result<BuildOutcome, BuildError> {
    let mut out = BuildOutcome::default();
    // the first valid (on road, aligned) point of every track
    let first_valid: Vec<Option<usize>> = tracks
        .iter()
        .map(|t| t.points.iter().position(|p| on_road_aligned(road, t, p)))
        .collect();
    let skip = |out: &mut BuildOutcome, why: &str| {
        *out.skipped.entry(why.to_string()).or_insert(0) += 1;
    };
    for (e, ego) in tracks.iter().enumerate() {
        let Some(k0) = first_valid[e] else {
            skip(&mut out, "never fully on the road aligned with its lane");
            continue;
        };
        let start = ego.points[k0];
        let Some(last) = ego.points.last() else {
            continue;
        };
        let goal = goal_square(road, (last.x, last.y));
        let goal_poly =
            Polygon::new_unchecked(goal.iter().map(|p| Vec2::new(p[0], p[1])).collect());
        if goal_poly.contains_convex(&vehicle(ego, &start).corners()) {
            skip(&mut out, "starts inside its goal (recorded too briefly)");
            continue;
        }
        let Some(kept) = agents_for(
            tracks,
            &first_valid,
            road,
            e,
            start,
            &mut out.dropped_agents,
        ) else {
            skip(&mut out, "overlaps another vehicle at its start");
            continue;
        };
        let name = format!("s{:04}_ego{}", out.scenarios.len() + 1, ego.id);
        let file = ScenarioToml {
            format: "rulesim-scenario",
            version: 1,
            name: name.clone(),
            description: format!(
                "built from {source}: track {} as the ego from frame {}; {} other vehicles",
                ego.id,
                start.frame,
                kept.len() - 1
            ),
            map: map.to_string(),
            ego: ego.id,
            time_limit_s: TIME_LIMIT_S,
            goal: GoalToml {
                polygon: goal.to_vec(),
            },
            agents: kept
                .iter()
                .map(|&(j, p, tick)| AgentToml {
                    id: tracks[j].id,
                    length: tracks[j].length,
                    width: tracks[j].width,
                    entry_tick: (tick > 0).then_some(tick),
                    start: StartToml {
                        x: p.x,
                        y: p.y,
                        theta: wrap_angle(p.psi),
                        v: p.vx.hypot(p.vy),
                    },
                })
                .collect(),
        };
        let text = file.to_toml().map_err(|cause| BuildError::Serialize {
            name: name.clone(),
            cause,
        })?;
        out.scenarios.push(BuiltScenario {
            name,
            ego: ego.id,
            text,
        });
    }
    Ok(out)
}

/// `to` relative to the folder `from` (both absolute), with `/` separators.
fn relative(from: &Path, to: &Path) -> String {
    let a: Vec<Component> = from.components().collect();
    let b: Vec<Component> = to.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".into(); a.len() - common];
    parts.extend(
        b[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

/// True for the file stems the builder writes (`s0001_ego12`).
fn is_built(stem: &str) -> bool {
    stem.len() > 5
        && stem.starts_with('s')
        && stem[1..5].bytes().all(|b| b.is_ascii_digit())
        && stem[5..].starts_with("_ego")
}

/// The tracks of a recording file: an INTERACTION track file, or the dynamic obstacles of a
/// CommonRoad scenario resampled onto 10 Hz frames (`rulesim_commonroad::Recording::tracks`),
/// with the notes of that resampling.
pub fn read_tracks(recording: &Path, text: &str) -> Result<(Vec<Track>, Vec<String>), BuildError> {
    let name = recording.display().to_string();
    if rulesim_commonroad::is_commonroad(text) {
        let rec = rulesim_commonroad::recording(&name, text)?;
        let (tracks, mut notes) = rec.tracks();
        notes.extend(rec.notes);
        for (why, n) in &rec.skipped {
            notes.push(format!("{n} obstacles not recorded vehicles ({why})"));
        }
        if tracks.is_empty() {
            return Err(BuildError::NoVehicles { path: name });
        }
        return Ok((tracks, notes));
    }
    Ok((parse_tracks(&name, text)?, Vec::new()))
}

/// Builds the scenarios of a recording (an INTERACTION track file or a CommonRoad scenario,
/// [`read_tracks`]) into the folder `out` (the map named relative to it; `None`: a CommonRoad
/// scenario's own file, else [`crate::DEFAULT_MAP`]), replacing the scenarios of an earlier
/// build there, so the folder holds exactly this build. Returns what was built and the number
/// of tracks read.
pub fn build_dir(
    recording: &Path,
    out: &Path,
    map: Option<&Path>,
) -> Result<(BuildOutcome, usize), BuildError> {
    let _span = tracing::info_span!("scenarios_build", recording = %recording.display()).entered();
    let io = |what: String| move |cause| BuildError::Io { what, cause };
    let text = rulesim_schemas::input::read_text(recording, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| BuildError::Read {
            path: recording.display().to_string(),
            cause,
        })?;
    let (tracks, notes) = read_tracks(recording, &text)?;
    for n in &notes {
        tracing::debug!(note = %n, "recording");
    }
    let map = match map {
        Some(m) => m,
        None if rulesim_commonroad::is_commonroad(&text) => recording,
        None => Path::new(crate::DEFAULT_MAP),
    };
    let road = load_road(map)?;
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let out_abs = out
        .canonicalize()
        .map_err(io(format!("cannot resolve {}", out.display())))?;
    let map_abs = map
        .canonicalize()
        .map_err(io(format!("cannot resolve {}", map.display())))?;
    let map_rel = relative(&out_abs, &map_abs);
    let source = recording.file_name().map_or_else(
        || recording.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let built = build_scenarios(&tracks, &road, &map_rel, &source)?;
    let listing = io(format!("cannot list {}", out.display()));
    for entry in std::fs::read_dir(out).map_err(listing)? {
        let p = entry
            .map_err(io(format!("cannot list {}", out.display())))?
            .path();
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if is_built(&stem) && p.extension().is_some_and(|e| e == "toml") {
            std::fs::remove_file(&p).map_err(io(format!("cannot remove {}", p.display())))?;
        }
    }
    for sc in &built.scenarios {
        let p = out.join(format!("{}.toml", sc.name));
        std::fs::write(&p, &sc.text).map_err(io(format!("cannot write {}", p.display())))?;
        tracing::debug!(ego = sc.ego, file = %p.display(), "scenario written");
    }
    Ok((built, tracks.len()))
}

#[cfg(test)]
mod tests;
