//! The INTERACTION track file (`vehicle_tracks_*.csv`): the header
//! `track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width` exactly, then
//! one row per vehicle and frame at 10 Hz (`timestamp_ms = 100 * frame_id`), metres, m/s and
//! radians; rows of a track in strictly increasing frames.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rulesim_world::generation::{FRAME_MS, Track, TrackPoint};

/// The INTERACTION track file header.
pub const TRACKS_HEADER: &str =
    "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width";

/// Why a track file was refused: every message names `file:line`, the column and what was
/// expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TracksError {
    /// Not even a header.
    #[error("{file}:1: empty file, expected the header `{}`", TRACKS_HEADER)]
    Empty {
        /// The file.
        file: String,
    },
    /// Another header.
    #[error(
        "{file}:1: column {column} of the header is `{found}`, expected `{expected}` (the header must be exactly `{}`)",
        TRACKS_HEADER
    )]
    Header {
        /// The file.
        file: String,
        /// The first wrong column (1-based).
        column: usize,
        /// What is there.
        found: String,
        /// What should be.
        expected: String,
    },
    /// A row with another number of fields.
    #[error(
        "{file}:{line}: expected {expected} comma-separated fields ({}), found {found}",
        TRACKS_HEADER
    )]
    Fields {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// Fields of the header.
        expected: usize,
        /// Fields of the row.
        found: usize,
    },
    /// A field that is not what its column holds.
    #[error("{file}:{line}: column `{column}`: {message}")]
    Value {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// The column's name.
        column: &'static str,
        /// What was expected and found.
        message: String,
    },
    /// A header and nothing else.
    #[error("{file}: no tracks (only a header)")]
    NoTracks {
        /// The file.
        file: String,
    },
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

/// The column names of the header.
const COLUMNS: [&str; 11] = [
    "track_id",
    "frame_id",
    "timestamp_ms",
    "agent_type",
    "x",
    "y",
    "vx",
    "vy",
    "psi_rad",
    "length",
    "width",
];

/// Parses an INTERACTION track file: tracks in ascending id.
pub fn parse_tracks(file: &str, text: &str) -> Result<Vec<Track>, TracksError> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(TracksError::Empty { file: file.into() });
    };
    let header = header.trim_start_matches('\u{feff}').trim_end();
    if header != TRACKS_HEADER {
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let first_bad = COLUMNS
            .iter()
            .enumerate()
            .find(|(i, w)| cols.get(*i) != Some(w))
            .map_or(0, |(i, _)| i);
        return Err(TracksError::Header {
            file: file.into(),
            column: first_bad + 1,
            found: cols.get(first_bad).copied().unwrap_or("<missing>").into(),
            expected: COLUMNS[first_bad].into(),
        });
    }
    let mut tracks: BTreeMap<u32, Track> = BTreeMap::new();
    for (i, line) in lines {
        let ln = i + 1;
        let line = line.trim_end();
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != COLUMNS.len() {
            return Err(TracksError::Fields {
                file: file.into(),
                line: ln,
                expected: COLUMNS.len(),
                found: f.len(),
            });
        }
        let bad = |k: usize, message: String| TracksError::Value {
            file: file.into(),
            line: ln,
            column: COLUMNS[k],
            message,
        };
        let int = |k: usize| -> Result<u64, TracksError> {
            f[k].parse::<u64>().map_err(|_| {
                bad(
                    k,
                    format!("expected a non-negative integer, found `{}`", f[k]),
                )
            })
        };
        let num = |k: usize, lo: f64, hi: f64, unit: &str| -> Result<f64, TracksError> {
            let v: f64 = f[k]
                .parse()
                .map_err(|_| bad(k, format!("expected a number ({unit}), found `{}`", f[k])))?;
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(bad(
                    k,
                    format!("expected {unit} in [{lo}, {hi}], found {v}"),
                ));
            }
            Ok(v)
        };
        let id = int(0)?;
        let id = u32::try_from(id)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| bad(0, format!("expected 1..=4294967295, found {id}")))?;
        let frame = int(1)?;
        let ts = int(2)?;
        if ts != frame * FRAME_MS {
            return Err(bad(
                2,
                format!(
                    "expected frame_id * {FRAME_MS} = {} (10 Hz), found {ts}",
                    frame * FRAME_MS
                ),
            ));
        }
        if f[3].is_empty() {
            return Err(bad(
                3,
                "expected a type such as `car`, found nothing".into(),
            ));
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
            return Err(bad(
                1,
                format!(
                    "track {id} has frame {frame} after frame {}, expected strictly increasing frames",
                    last.frame
                ),
            ));
        }
        t.points.push(pt);
    }
    if tracks.is_empty() {
        return Err(TracksError::NoTracks { file: file.into() });
    }
    Ok(tracks.into_values().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_world::generation::merge_road;
    use rulesim_world::generation::{TrafficConfig, generate};

    fn recording(seed: u64, minutes: f64) -> Vec<Track> {
        let cfg = TrafficConfig::new(seed, minutes);
        generate(merge_road(70.0, 35.0, 55.0), &cfg, &mut |_, _| {})
            .unwrap()
            .tracks
    }

    #[test]
    fn header_constant_and_columns_agree() {
        assert_eq!(COLUMNS.join(","), TRACKS_HEADER);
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
}
