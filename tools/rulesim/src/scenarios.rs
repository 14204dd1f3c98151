//! `rulesim scenarios record|build`: synthetic recordings in the INTERACTION track format and
//! the scenario builder (every vehicle of a recording as the ego once).
//!
//! Track file (INTERACTION `vehicle_tracks_*.csv`): the header
//! `track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width` exactly, then
//! one row per vehicle and frame at 10 Hz (`timestamp_ms = 100 * frame_id`), metres, m/s and
//! radians; rows of a track in strictly increasing frames.
//!
//! Builder rules: a vehicle's start is its first frame with its box fully inside the drivable
//! polygon and its heading within [`ALIGN_TOL_RAD`] of the direction of the lane its centre
//! lies in. The other vehicles valid at that frame start from their recorded pose
//! (`{x, y, theta, v = hypot(vx, vy)}`); those becoming valid later (within the time limit)
//! get `entry_tick` = frames / 2 (0.2 s ticks) at their first valid frame an even number of
//! frames after the ego's start. Goal: the 12 m x 12 m axis-aligned square centred at the
//! ego's last recorded position; time limit 30 s; default behaviors (v0 10 m/s, ego 14 m/s).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, bail};
use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;
use rulesim_world::Road;
use rulesim_world::collision::collide;
use rulesim_world::geom::{Polygon, Vec2};
use rulesim_world::traffic::{
    FRAME_MS, GENERATOR_VERSION, Track, TrackPoint, TrafficConfig, generate,
};
use rulesim_world::world::{Vehicle, VehicleState, wrap_angle};

/// The INTERACTION track file header.
pub const TRACKS_HEADER: &str =
    "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width";
/// File name of a generated recording (as INTERACTION names its track files).
pub const TRACKS_FILE: &str = "vehicle_tracks_000.csv";
/// File name of a generated recording's metadata.
pub const META_FILE: &str = "recording.json";
/// Heading tolerance to the lane direction for a valid start (rad, about 11.5°).
pub const ALIGN_TOL_RAD: f64 = 0.2;
/// Side of the goal square (m).
pub const GOAL_SIDE: f64 = 12.0;
/// Episode time limit of built scenarios (s).
pub const TIME_LIMIT_S: f64 = 30.0;
/// Recording frames per scenario tick (10 Hz frames, 0.2 s ticks).
pub const FRAMES_PER_TICK: u64 = 2;
/// The bundled map, relative to the working folder.
pub const DEFAULT_MAP: &str = "scenarios/maps/merging_mt.toml";

/// Subcommands of `rulesim scenarios`.
#[derive(clap::Subcommand)]
pub enum ScenariosCommand {
    /// Generate a synthetic recording (INTERACTION track CSV + metadata JSON) on a map.
    Record {
        /// Seed of the generator.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Recorded minutes.
        #[arg(long, default_value_t = 7.0)]
        minutes: f64,
        /// Output folder (gets vehicle_tracks_000.csv and recording.json).
        #[arg(long)]
        out: PathBuf,
        /// The map (rulesim-map TOML).
        #[arg(long, default_value = DEFAULT_MAP)]
        map: PathBuf,
    },
    /// Build one scenario per vehicle of a recording.
    Build {
        /// The track file (INTERACTION CSV format).
        recording: PathBuf,
        /// Output folder for the scenario files (s0001_egoN.toml, ...).
        #[arg(long)]
        out: PathBuf,
        /// The map (rulesim-map TOML); scenario files name it relative to the output folder.
        #[arg(long, default_value = DEFAULT_MAP)]
        map: PathBuf,
    },
}

/// Runs a `rulesim scenarios` subcommand.
pub fn command(what: ScenariosCommand) -> Result<()> {
    match what {
        ScenariosCommand::Record {
            seed,
            minutes,
            out,
            map,
        } => record(seed, minutes, &out, &map),
        ScenariosCommand::Build {
            recording,
            out,
            map,
        } => build_command(&recording, &out, &map),
    }
}

fn load_road(path: &Path) -> Result<Road> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read map {}", path.display()))?;
    let src = SourceText::new(path.display().to_string(), text);
    let map = MapFile::parse(&src).map_err(|e| anyhow::anyhow!("{e}"))?;
    Road::from_map(&map).map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message))
}

fn record(seed: u64, minutes: f64, out: &Path, map: &Path) -> Result<()> {
    let _span = tracing::info_span!("scenarios_record", seed, minutes).entered();
    let road = std::sync::Arc::new(load_road(map)?);
    let cfg = TrafficConfig::new(seed, minutes);
    let bar = indicatif::ProgressBar::new(cfg.frames());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("generating traffic");
    let rec = generate(road.clone(), &cfg, &mut |f, _| bar.set_position(f))?;
    bar.finish_and_clear();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = tracks_csv(&rec.tracks);
    let csv_path = out.join(TRACKS_FILE);
    std::fs::write(&csv_path, &csv)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    let rows: usize = rec.tracks.iter().map(|t| t.points.len()).sum();
    let meta = serde_json::json!({
        "format": "rulesim-synthetic-recording",
        "generator_version": GENERATOR_VERSION,
        "seed": seed,
        "minutes": minutes,
        "rate_per_min": cfg.rate_per_min,
        "map": map.display().to_string(),
        "map_name": road.name,
        "frame_ms": FRAME_MS,
        "frames": rec.frames,
        "tracks_file": TRACKS_FILE,
        "rows": rows,
        "counts": {
            "arrivals": rec.arrivals,
            "tracks": rec.tracks.len(),
            "left_road": rec.left_road,
            "on_road_at_end": rec.on_road_at_end,
            "queued_at_end": rec.queued_at_end,
            "overlapping_pairs": rec.overlap_pairs,
        },
    });
    let meta_path = out.join(META_FILE);
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta)? + "\n")
        .with_context(|| format!("cannot write {}", meta_path.display()))?;
    crate::out(&format!(
        "recorded {} tracks ({} rows, {} frames, {} left the road, {} on the road at the end, {} still queued, {} overlapping vehicle pairs over all frames) to {}",
        rec.tracks.len(),
        rows,
        rec.frames,
        rec.left_road,
        rec.on_road_at_end,
        rec.queued_at_end,
        rec.overlap_pairs,
        csv_path.display()
    ))
}

/// The tracks as an INTERACTION track file (rows by track, then frame).
pub fn tracks_csv(tracks: &[Track]) -> String {
    let mut s = String::with_capacity(64 * tracks.iter().map(|t| t.points.len()).sum::<usize>());
    s.push_str(TRACKS_HEADER);
    s.push('\n');
    for t in tracks {
        for p in &t.points {
            let _ = writeln!(
                s,
                "{},{},{},car,{:.3},{:.3},{:.3},{:.3},{:.4},{:.3},{:.3}",
                t.id,
                p.frame,
                p.frame * FRAME_MS,
                p.x,
                p.y,
                p.vx,
                p.vy,
                p.psi,
                t.length,
                t.width
            );
        }
    }
    s
}

/// Parses an INTERACTION track file: tracks in ascending id. Errors name `file:line`, the
/// column and what was expected.
pub fn parse_tracks(file: &str, text: &str) -> Result<Vec<Track>> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        bail!("{file}:1: empty file, expected the header `{TRACKS_HEADER}`");
    };
    let header = header.trim_start_matches('\u{feff}').trim_end();
    if header != TRACKS_HEADER {
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let want: Vec<&str> = TRACKS_HEADER.split(',').collect();
        let first_bad = want
            .iter()
            .enumerate()
            .find(|(i, w)| cols.get(*i) != Some(w))
            .map_or(0, |(i, _)| i);
        bail!(
            "{file}:1: column {} of the header is `{}`, expected `{}` (the header must be exactly `{TRACKS_HEADER}`)",
            first_bad + 1,
            cols.get(first_bad).copied().unwrap_or("<missing>"),
            want[first_bad]
        );
    }
    let names: Vec<&str> = TRACKS_HEADER.split(',').collect();
    let mut tracks: BTreeMap<u32, Track> = BTreeMap::new();
    for (i, line) in lines {
        let ln = i + 1;
        let line = line.trim_end();
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != names.len() {
            bail!(
                "{file}:{ln}: expected {} comma-separated fields ({TRACKS_HEADER}), found {}",
                names.len(),
                f.len()
            );
        }
        let int = |k: usize| -> Result<u64> {
            f[k].parse::<u64>().map_err(|_| {
                anyhow::anyhow!(
                    "{file}:{ln}: column `{}`: expected a non-negative integer, found `{}`",
                    names[k],
                    f[k]
                )
            })
        };
        let num = |k: usize, lo: f64, hi: f64, unit: &str| -> Result<f64> {
            let v: f64 = f[k].parse().map_err(|_| {
                anyhow::anyhow!(
                    "{file}:{ln}: column `{}`: expected a number ({unit}), found `{}`",
                    names[k],
                    f[k]
                )
            })?;
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                bail!(
                    "{file}:{ln}: column `{}`: expected {unit} in [{lo}, {hi}], found {v}",
                    names[k]
                );
            }
            Ok(v)
        };
        let id = int(0)?;
        let id = u32::try_from(id).ok().filter(|&v| v > 0).ok_or_else(|| {
            anyhow::anyhow!("{file}:{ln}: column `track_id`: expected 1..=4294967295, found {id}")
        })?;
        let frame = int(1)?;
        let ts = int(2)?;
        if ts != frame * FRAME_MS {
            bail!(
                "{file}:{ln}: column `timestamp_ms`: expected frame_id * {FRAME_MS} = {} (10 Hz), found {ts}",
                frame * FRAME_MS
            );
        }
        if f[3].is_empty() {
            bail!("{file}:{ln}: column `agent_type`: expected a type such as `car`, found nothing");
        }
        let pt = TrackPoint {
            frame,
            x: num(4, -1e5, 1e5, "metres")?,
            y: num(5, -1e5, 1e5, "metres")?,
            vx: num(6, -100.0, 100.0, "m/s")?,
            vy: num(7, -100.0, 100.0, "m/s")?,
            psi: num(8, -7.0, 7.0, "radians")?,
        };
        let length = num(9, 0.1, 30.0, "metres")?;
        let width = num(10, 0.1, 5.0, "metres")?;
        let t = tracks.entry(id).or_insert_with(|| Track {
            id,
            length,
            width,
            points: Vec::new(),
        });
        if let Some(last) = t.points.last()
            && frame <= last.frame
        {
            bail!(
                "{file}:{ln}: column `frame_id`: track {id} has frame {frame} after frame {}, expected strictly increasing frames",
                last.frame
            );
        }
        t.points.push(pt);
    }
    if tracks.is_empty() {
        bail!("{file}: no tracks (only a header)");
    }
    Ok(tracks.into_values().collect())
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

fn vehicle(t: &Track, p: &TrackPoint) -> Vehicle {
    let st = VehicleState {
        x: p.x,
        y: p.y,
        theta: wrap_angle(p.psi),
        v: p.vx.hypot(p.vy),
    };
    Vehicle::new(t.id, t.length, t.width, st, Default::default(), 0, 0)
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

fn toml_str(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(o, "\\u{:04X}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn goal_square(c: (f64, f64)) -> [[f64; 2]; 4] {
    let h = GOAL_SIDE / 2.0;
    [
        [c.0 - h, c.1 - h],
        [c.0 + h, c.1 - h],
        [c.0 + h, c.1 + h],
        [c.0 - h, c.1 + h],
    ]
}

/// Builds one scenario per track as the ego. `map` is written as the scenario's `map` field;
/// `source` names the recording in the descriptions.
pub fn build_scenarios(tracks: &[Track], road: &Road, map: &str, source: &str) -> BuildOutcome {
    let mut out = BuildOutcome::default();
    // the first valid (on road, aligned) point of every track
    let first_valid: Vec<Option<usize>> = tracks
        .iter()
        .map(|t| t.points.iter().position(|p| on_road_aligned(road, t, p)))
        .collect();
    let max_frames = (TIME_LIMIT_S * 1000.0) as u64 / FRAME_MS;
    let skip = |out: &mut BuildOutcome, why: &str| {
        *out.skipped.entry(why.to_string()).or_insert(0) += 1;
    };
    for (e, ego) in tracks.iter().enumerate() {
        let Some(k0) = first_valid[e] else {
            skip(&mut out, "never fully on the road aligned with its lane");
            continue;
        };
        let start = ego.points[k0];
        let f0 = start.frame;
        let Some(last) = ego.points.last() else {
            continue;
        };
        let goal = goal_square((last.x, last.y));
        let goal_poly =
            Polygon::new_unchecked(goal.iter().map(|p| Vec2::new(p[0], p[1])).collect());
        let ego_v = vehicle(ego, &start);
        if goal_poly.contains_convex(&ego_v.corners()) {
            skip(&mut out, "starts inside its goal (recorded too briefly)");
            continue;
        }
        // (track, point, entry tick)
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
                let entry = t.points[kv..]
                    .iter()
                    .find(|p| (p.frame - f0) % FRAMES_PER_TICK == 0 && on_road_aligned(road, t, p));
                if let Some(p) = entry
                    && p.frame - f0 < max_frames
                {
                    agents.push((j, *p, (p.frame - f0) / FRAMES_PER_TICK));
                }
            }
        }
        // overlaps among agents appearing at the same tick
        let mut placed: Vec<(Vehicle, u64)> = Vec::with_capacity(agents.len());
        let mut ego_overlap = None;
        let mut kept = Vec::with_capacity(agents.len());
        for (j, p, tick) in agents {
            let v = vehicle(&tracks[j], &p);
            if let Some((o, _)) = placed.iter().find(|(o, t)| *t == tick && collide(o, &v)) {
                if tick == 0 && o.id == ego.id {
                    ego_overlap = Some(v.id);
                    break;
                }
                out.dropped_agents += 1;
                continue;
            }
            placed.push((v, tick));
            kept.push((j, p, tick));
        }
        if ego_overlap.is_some() {
            skip(&mut out, "overlaps another vehicle at its start");
            continue;
        }
        let name = format!("s{:04}_ego{}", out.scenarios.len() + 1, ego.id);
        let mut s = String::new();
        let _ = writeln!(s, "format = \"rulesim-scenario\"\nversion = 1");
        let _ = writeln!(s, "name = \"{name}\"");
        let _ = writeln!(
            s,
            "description = {}",
            toml_str(&format!(
                "built from {source}: track {} as the ego from frame {f0}; {} other vehicles",
                ego.id,
                kept.len() - 1
            ))
        );
        let _ = writeln!(s, "map = {}", toml_str(map));
        let _ = writeln!(s, "ego = {}", ego.id);
        let _ = writeln!(s, "time_limit_s = {TIME_LIMIT_S:.1}\n");
        let _ = writeln!(s, "[goal]");
        let pts: Vec<String> = goal
            .iter()
            .map(|p| format!("[{:.3}, {:.3}]", p[0], p[1]))
            .collect();
        let _ = writeln!(s, "polygon = [{}]", pts.join(", "));
        kept[1..].sort_by_key(|&(j, _, tick)| (tick, tracks[j].id));
        for (j, p, tick) in kept {
            let t = &tracks[j];
            let _ = writeln!(s, "\n[[agents]]\nid = {}", t.id);
            let _ = writeln!(s, "length = {:.3}\nwidth = {:.3}", t.length, t.width);
            if tick > 0 {
                let _ = writeln!(s, "entry_tick = {tick}");
            }
            let _ = writeln!(
                s,
                "start = {{ x = {:.3}, y = {:.3}, theta = {:.4}, v = {:.3} }}",
                p.x,
                p.y,
                wrap_angle(p.psi),
                p.vx.hypot(p.vy)
            );
        }
        out.scenarios.push(BuiltScenario {
            name,
            ego: ego.id,
            text: s,
        });
    }
    out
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

fn build_command(recording: &Path, out: &Path, map: &Path) -> Result<()> {
    let _span = tracing::info_span!("scenarios_build", recording = %recording.display()).entered();
    let text = std::fs::read_to_string(recording)
        .with_context(|| format!("cannot read {}", recording.display()))?;
    let tracks = parse_tracks(&recording.display().to_string(), &text)?;
    let road = load_road(map)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out_abs = out.canonicalize()?;
    let map_abs = map.canonicalize()?;
    let map_rel = relative(&out_abs, &map_abs);
    let source = recording.file_name().map_or_else(
        || recording.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let built = build_scenarios(&tracks, &road, &map_rel, &source);
    // remove scenarios of an earlier build, so the folder holds exactly this build
    for entry in std::fs::read_dir(out)? {
        let p = entry?.path();
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let is_built = stem.len() > 5
            && stem.starts_with('s')
            && stem[1..5].bytes().all(|b| b.is_ascii_digit())
            && stem[5..].starts_with("_ego");
        if is_built && p.extension().is_some_and(|e| e == "toml") {
            std::fs::remove_file(&p)?;
        }
    }
    for sc in &built.scenarios {
        let p = out.join(format!("{}.toml", sc.name));
        std::fs::write(&p, &sc.text).with_context(|| format!("cannot write {}", p.display()))?;
        tracing::debug!(ego = sc.ego, file = %p.display(), "scenario written");
    }
    let reasons: Vec<String> = built
        .skipped
        .iter()
        .map(|(r, n)| format!("{n} {r}"))
        .collect();
    crate::out(&format!(
        "built {} scenarios from {} tracks into {}, skipped {}{}; {} other vehicles dropped for overlaps",
        built.scenarios.len(),
        tracks.len(),
        out.display(),
        built.skipped_total(),
        if reasons.is_empty() {
            String::new()
        } else {
            format!(" ({})", reasons.join(", "))
        },
        built.dropped_agents
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_world::synthetic::merge_road;
    use rulesim_world::traffic::generate;

    fn recording(seed: u64, minutes: f64) -> Vec<Track> {
        let cfg = TrafficConfig::new(seed, minutes);
        generate(merge_road(70.0, 35.0, 55.0), &cfg, &mut |_, _| {})
            .unwrap()
            .tracks
    }

    #[test]
    fn csv_round_trips_and_is_deterministic() {
        let a = tracks_csv(&recording(5, 1.0));
        assert_eq!(a, tracks_csv(&recording(5, 1.0)));
        assert_ne!(a, tracks_csv(&recording(6, 1.0)));
        assert!(a.starts_with(&format!("{TRACKS_HEADER}\n")));
        let parsed = parse_tracks("t.csv", &a).unwrap();
        assert_eq!(tracks_csv(&parsed), a);
    }

    #[test]
    fn reads_the_interaction_fixture_format() {
        let text = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n\
                    1,1,100,car,1,2.5,10,0,0,4,1.8\n1,2,200,car,2,2.5,10,0,0,4,1.8\n\
                    2,98,9800,car,33,5.5,10,0,3.1,4,1.8\n";
        let t = parse_tracks("f.csv", text).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].points[1].x, 2.0);
        assert_eq!(t[1].points[0].psi, 3.1);
        assert_eq!(t[1].length, 4.0);
    }

    #[test]
    fn malformed_files_name_line_and_column() {
        let ok = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n\
                  1,1,100,car,1,2.5,10,0,0,4,1.8\n1,2,200,car,2,2.5,10,0,0,4,1.8\n";
        let err = |t: &str| parse_tracks("f.csv", t).unwrap_err().to_string();
        let e = err(&ok.replace("x,y,vx", "y,x,vx"));
        assert!(
            e.starts_with("f.csv:1:") && e.contains("expected `x`"),
            "{e}"
        );
        let e = err(&ok.replace("1,2,200,car,2,", "1,2,200,car,two,"));
        assert!(e.starts_with("f.csv:3:") && e.contains("column `x`"), "{e}");
        let e = err(&ok.replace("1,2,200,car,2,2.5,10", "1,2,200,car,2,2.5,1000"));
        assert!(
            e.contains("f.csv:3:") && e.contains("`vx`") && e.contains("m/s"),
            "{e}"
        );
        let e = err(&ok.replace("1,2,200,", "1,1,100,"));
        assert!(
            e.contains("f.csv:3:") && e.contains("strictly increasing"),
            "{e}"
        );
        let e = err(&ok.replace("1,2,200,", "1,2,250,"));
        assert!(e.contains("f.csv:3:") && e.contains("timestamp_ms"), "{e}");
        let e = err(&ok.replace(",4,1.8\n1,2", ",-4,1.8\n1,2"));
        assert!(e.contains("f.csv:2:") && e.contains("`length`"), "{e}");
        let e = err(&ok.replace(",0,4,1.8\n1,2", ",0,4\n1,2"));
        assert!(
            e.contains("f.csv:2:") && e.contains("11 comma-separated"),
            "{e}"
        );
    }

    #[test]
    fn scenarios_follow_the_start_and_goal_rules() {
        let road = merge_road(70.0, 35.0, 55.0);
        let tracks = recording(11, 3.0);
        let built = build_scenarios(&tracks, &road, "m.toml", "t.csv");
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
            assert!((g[1][0] - g[0][0] - GOAL_SIDE).abs() < 1e-9);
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
            let loaded = rulesim_server::load_scenario(&p)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            loaded
                .episode(0, rulesim_schemas::recording::SimParams::default())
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
}
