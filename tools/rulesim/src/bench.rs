//! `rulesim bench world`: a quick steps-per-second figure beside the criterion suite.

use std::time::Instant;

use anyhow::{Result, bail};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::synthetic::dense_merge;

use crate::out;

/// Steps per segment before the dense merge is reset to its start (keeps the vehicle count).
const SEGMENT: u64 = 25;

pub fn world(vehicles: usize, steps: u64, json: bool) -> Result<()> {
    if vehicles == 0 || steps == 0 {
        bail!("--vehicles and --steps must be at least 1");
    }
    let start = dense_merge(vehicles, 7).world().clone();
    let action = EgoAction::Macro(MacroAction::GapKeeping);
    let mut done = 0;
    let mut elapsed = 0.0;
    let mut sink = 0u64;
    while done < steps {
        let mut w = start.clone();
        let n = SEGMENT.min(steps - done);
        let t0 = Instant::now();
        for _ in 0..n {
            w.step(&action)?;
        }
        elapsed += t0.elapsed().as_secs_f64();
        sink ^= w.digest();
        done += n;
    }
    let sps = steps as f64 / elapsed;
    tracing::debug!(sink, "bench done");
    if json {
        out(
            &serde_json::json!({"vehicles": vehicles, "steps": steps, "steps_per_s": sps})
                .to_string(),
        )?;
    } else {
        out(&format!(
            "{vehicles} vehicles: {sps:.0} world steps/s over {steps} steps"
        ))?;
    }
    Ok(())
}
