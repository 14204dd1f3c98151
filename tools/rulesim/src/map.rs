//! `rulesim map import|export`: a map of any format of the importers' table
//! (`rulesim_engine::maps::FORMATS`: Lanelet2, OpenDRIVE, CommonRoad) to a rulesim map, and rulesim maps to
//! Lanelet2 (`rulesim-lanelet2`'s export).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rulesim_engine::maps::{FormatOption, FormatOptions, format_of, formats_help};
use rulesim_lanelet2::{ExportOptions, export};
use rulesim_schemas::SourceText;
use rulesim_schemas::input::{MAX_TEXT_BYTES, read_text};
use rulesim_schemas::map::MapFile;

use crate::out;

/// `rulesim map`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: MapCommand,
}

/// Subcommands of `rulesim map`.
#[derive(clap::Subcommand)]
enum MapCommand {
    /// Convert a map of another format to a rulesim map: Lanelet2 OSM-XML (.osm with lat/lon,
    /// .osm_xy with x/y), OpenDRIVE (.xodr) or CommonRoad XML (.xml, 2018b and 2020a).
    Import {
        /// The map file (its format is found from its name and content).
        map: PathBuf,
        /// The rulesim map to write (TOML). Nothing is written if the import fails.
        #[arg(long)]
        out: PathBuf,
        /// Lanelet2: projection origin LAT,LON in degrees (INTERACTION's maps: 0,0, the default).
        #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
        origin: Option<(f64, f64)>,
        /// The map's name (default: the file's stem).
        #[arg(long)]
        name: Option<String>,
        /// Speed limit in km/h (default: Lanelet2 maps of INTERACTION carry none, so 50, German
        /// urban; OpenDRIVE: the file's first <speed max>, else 50; CommonRoad: the highest
        /// lane's limit from the traffic signs, else 50).
        #[arg(long)]
        speed_limit_kmh: Option<f64>,
        /// OpenDRIVE and CommonRoad: the merge point X,Y (m, in the output frame) instead of the
        /// computed one (BARK's for the paper's map: 966,1008).
        #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
        merge_point: Option<(f64, f64)>,
        /// OpenDRIVE: keep the file's own coordinates instead of applying the header's <offset>
        /// (applied by default, as BARK does; pyxodr and most readers ignore it).
        #[arg(long)]
        ignore_header_offset: bool,
        /// Also list what was skipped and what rulesim's road cannot express.
        #[arg(long)]
        verbose: bool,
    },
    /// Write a rulesim map as Lanelet2 OSM-XML in INTERACTION's conventions.
    Export {
        /// The rulesim map (TOML).
        map: PathBuf,
        /// The Lanelet2 file to write (.osm; .osm_xy writes x/y instead of lat/lon).
        #[arg(long)]
        out: PathBuf,
        /// Projection origin LAT,LON in degrees.
        #[arg(long, value_parser = parse_pair, default_value = "0,0", allow_hyphen_values = true)]
        origin: (f64, f64),
        /// Bend the map along an arc of this radius in metres (positive: turning left).
        #[arg(long)]
        bend_radius: Option<f64>,
    },
}

/// Two numbers `A,B` (an origin LAT,LON, a point X,Y).
fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lat, lon] = parts.as_slice() else {
        return Err(format!("expected two numbers A,B, found '{s}'"));
    };
    let num = |v: &str| {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("'{v}' is not a number"))
    };
    Ok((num(lat)?, num(lon)?))
}

/// Writes a whole file next to its destination, then renames it into place.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

pub fn command(a: Args) -> Result<()> {
    match a.what {
        MapCommand::Import {
            map,
            out: dest,
            origin,
            name,
            speed_limit_kmh,
            merge_point,
            ignore_header_offset,
            verbose,
        } => {
            let _span = tracing::info_span!("map_import", map = %map.display()).entered();
            if let Some(v) = speed_limit_kmh
                && !(v.is_finite() && v > 0.0)
            {
                bail!("--speed-limit-kmh {v}: expected a number > 0");
            }
            let text = read_text(&map, MAX_TEXT_BYTES)
                .with_context(|| format!("cannot read {}", map.display()))?;
            let file = map.display().to_string();
            let Some(format) = format_of(&map, &text) else {
                bail!(
                    "{}: not a map format rulesim imports ({}); a rulesim map (.toml) needs no import",
                    map.display(),
                    formats_help()
                );
            };
            let opts = FormatOptions {
                name,
                speed_limit_mps: speed_limit_kmh.map(|v| v / 3.6),
                origin,
                merge_point: merge_point.map(|(x, y)| [x, y]),
                ignore_header_offset,
            };
            for o in FormatOption::set_in(&opts) {
                if !format.options().contains(&o) {
                    let takes: Vec<&str> = format.options().iter().map(|o| o.flag()).collect();
                    bail!(
                        "{} is not an option of {} maps ({}; they take --name, --speed-limit-kmh{}{})",
                        o.flag(),
                        format.name(),
                        format.files(),
                        if takes.is_empty() { "" } else { ", " },
                        takes.join(", ")
                    );
                }
            }
            let im = format.import(&file, &text, &opts)?;
            write_atomic(&dest, &im.text)?;
            let summary = format!("{}; wrote {}", im.summary, dest.display());
            let notes = im.notes;
            out(&summary)?;
            if !notes.is_empty() {
                if verbose {
                    for n in &notes {
                        out(&format!("note: {n}"))?;
                    }
                } else {
                    out(&format!(
                        "{} notes on what rulesim's road cannot express (--verbose lists them)",
                        notes.len()
                    ))?;
                }
            }
            Ok(())
        }
        MapCommand::Export {
            map,
            out: dest,
            origin,
            bend_radius,
        } => {
            let text = read_text(&map, MAX_TEXT_BYTES)
                .with_context(|| format!("cannot read {}", map.display()))?;
            let src = SourceText::new(map.display().to_string(), text);
            let parsed = MapFile::parse(&src)?;
            rulesim_world::Road::from_map(&parsed)
                .map_err(|e| anyhow::anyhow!("{}: {}", src.locate(e.span.as_ref()), e.message))?;
            let xy = dest
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("osm_xy"));
            let opts = ExportOptions {
                origin,
                bend_radius,
                xy,
            };
            let osm = export(&parsed, &opts)?;
            write_atomic(&dest, &osm)?;
            out(&format!(
                "wrote {} ({} lanes as lanelets{})",
                dest.display(),
                parsed.lanes.len(),
                bend_radius.map_or_else(String::new, |r| format!(", bent along a {r} m radius"))
            ))
        }
    }
}
