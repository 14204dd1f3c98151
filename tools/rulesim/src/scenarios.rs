//! `rulesim scenarios record|build`: synthetic recordings in the INTERACTION track format and
//! the scenario builder (`rulesim-scenarios`).

use std::path::PathBuf;

use anyhow::Result;
use rulesim_scenarios::record::{RecordOptions, frames};
use rulesim_scenarios::{DEFAULT_MAP, build_dir, record};

use crate::out;
use crate::progress::frames_bar;

/// `rulesim scenarios`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: ScenariosCommand,
}

/// Subcommands of `rulesim scenarios`.
#[derive(clap::Subcommand)]
enum ScenariosCommand {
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
        /// The map (rulesim-map TOML, Lanelet2 .osm, OpenDRIVE .xodr or CommonRoad .xml).
        #[arg(long, default_value = DEFAULT_MAP)]
        map: PathBuf,
    },
    /// Build one scenario per vehicle of a recording.
    Build {
        /// The recording: an INTERACTION track file (CSV) or a CommonRoad scenario (.xml, its
        /// dynamic obstacles).
        recording: PathBuf,
        /// Output folder for the scenario files (s0001_egoN.toml, ...).
        #[arg(long)]
        out: PathBuf,
        /// The map (rulesim-map TOML, Lanelet2 .osm, OpenDRIVE .xodr or CommonRoad .xml); scenario
        /// files name it relative to the output folder. Default: a CommonRoad scenario's own file,
        /// else scenarios/maps/merging_mt.toml.
        #[arg(long)]
        map: Option<PathBuf>,
    },
}

pub fn command(a: Args) -> Result<()> {
    match a.what {
        ScenariosCommand::Record {
            seed,
            minutes,
            out: dir,
            map,
        } => {
            let bar = frames_bar(frames(seed, minutes), "generating traffic");
            let opts = RecordOptions {
                seed,
                minutes,
                out: dir,
                map,
            };
            let r = record(&opts, &mut |f, _| bar.set_position(f));
            bar.finish_and_clear();
            let r = r?;
            let rec = &r.recording;
            out(&format!(
                "recorded {} tracks ({} rows, {} frames, {} left the road, {} on the road at the end, {} still queued, {} overlapping vehicle pairs over all frames) to {}",
                rec.tracks.len(),
                r.rows,
                rec.frames,
                rec.left_road,
                rec.on_road_at_end,
                rec.queued_at_end,
                rec.overlap_pairs,
                r.tracks_file.display()
            ))
        }
        ScenariosCommand::Build {
            recording,
            out: dir,
            map,
        } => {
            let (built, tracks) = build_dir(&recording, &dir, map.as_deref())?;
            let reasons: Vec<String> = built
                .skipped
                .iter()
                .map(|(r, n)| format!("{n} {r}"))
                .collect();
            out(&format!(
                "built {} scenarios from {tracks} tracks into {}, skipped {}{}; {} other vehicles dropped for overlaps",
                built.scenarios.len(),
                dir.display(),
                built.skipped_total(),
                if reasons.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", reasons.join(", "))
                },
                built.dropped_agents
            ))
        }
    }
}
