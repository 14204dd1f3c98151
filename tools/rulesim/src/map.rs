//! `rulesim map import|export`: Lanelet2 (INTERACTION) maps to rulesim maps and back
//! (`rulesim-lanelet2`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rulesim_lanelet2::{ExportOptions, ImportOptions, export, import};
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
    /// Convert a Lanelet2 OSM-XML map (.osm with lat/lon, or .osm_xy with x/y) to a rulesim map.
    Import {
        /// The Lanelet2 file.
        map: PathBuf,
        /// The rulesim map to write (TOML). Nothing is written if the import fails.
        #[arg(long)]
        out: PathBuf,
        /// Projection origin LAT,LON in degrees (INTERACTION's maps: 0,0, the default).
        #[arg(long, value_parser = parse_origin, default_value = "0,0", allow_hyphen_values = true)]
        origin: (f64, f64),
        /// The map's name (default: the file's stem).
        #[arg(long)]
        name: Option<String>,
        /// Speed limit in km/h (Lanelet2 maps of INTERACTION carry none; German urban default).
        #[arg(long, default_value_t = 50.0)]
        speed_limit_kmh: f64,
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
        #[arg(long, value_parser = parse_origin, default_value = "0,0", allow_hyphen_values = true)]
        origin: (f64, f64),
        /// Bend the map along an arc of this radius in metres (positive: turning left).
        #[arg(long)]
        bend_radius: Option<f64>,
    },
}

fn parse_origin(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lat, lon] = parts.as_slice() else {
        return Err(format!("expected LAT,LON in degrees, found '{s}'"));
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
            verbose,
        } => {
            let _span = tracing::info_span!("map_import", map = %map.display()).entered();
            if !(speed_limit_kmh.is_finite() && speed_limit_kmh > 0.0) {
                bail!("--speed-limit-kmh {speed_limit_kmh}: expected a number > 0");
            }
            let text = read_text(&map, MAX_TEXT_BYTES)
                .with_context(|| format!("cannot read {}", map.display()))?;
            let opts = ImportOptions {
                origin,
                name,
                speed_limit_mps: speed_limit_kmh / 3.6,
            };
            let im = import(&map.display().to_string(), &text, &opts)?;
            write_atomic(&dest, &im.text)?;
            let r = &im.report;
            let skipped: Vec<String> = r.skipped.iter().map(|(k, n)| format!("{n} {k}")).collect();
            out(&format!(
                "imported {} lanelets as {} lanes in {} corridors ({} exits, {} lane ends), merge point {}; skipped {} relations{}; wrote {}",
                r.lanelets,
                im.doc.lanes.len(),
                r.corridors,
                r.exits,
                r.lane_ends,
                r.merge_point
                    .map_or_else(|| "none".to_string(), |m| format!("({}, {})", m[0], m[1])),
                r.skipped.values().sum::<u32>(),
                if skipped.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", skipped.join(", "))
                },
                dest.display()
            ))?;
            if !r.notes.is_empty() {
                if verbose {
                    for n in &r.notes {
                        out(&format!("note: {n}"))?;
                    }
                } else {
                    out(&format!(
                        "{} notes on what rulesim's road cannot express (--verbose lists them)",
                        r.notes.len()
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
