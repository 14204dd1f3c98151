//! The ego's action vocabulary: the paper's macro actions and a raw control.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The paper's macro actions (DESIGN.md §2). Each is held for one world step and replanned.
/// The discriminant is the stable wire index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum MacroAction {
    /// Lane keeping at constant acceleration 0 m/s².
    KeepAccel0 = 0,
    /// Lane keeping at constant acceleration +1 m/s².
    KeepAccel1 = 1,
    /// Lane keeping at constant acceleration -2 m/s².
    KeepDecel2 = 2,
    /// Lane keeping at constant acceleration -8 m/s².
    KeepDecel8 = 3,
    /// Lane change to the left lane at constant velocity.
    ChangeLeft = 4,
    /// Lane change to the right lane at constant velocity.
    ChangeRight = 5,
    /// Gap keeping with IDM (v0 = 14 m/s for the ego).
    GapKeeping = 6,
}

impl MacroAction {
    /// All macro actions in wire order.
    pub const ALL: [MacroAction; 7] = [
        MacroAction::KeepAccel0,
        MacroAction::KeepAccel1,
        MacroAction::KeepDecel2,
        MacroAction::KeepDecel8,
        MacroAction::ChangeLeft,
        MacroAction::ChangeRight,
        MacroAction::GapKeeping,
    ];

    /// The stable wire index.
    pub fn index(self) -> u8 {
        self as u8
    }

    /// The macro action with a wire index, if any.
    pub fn from_index(i: u8) -> Option<Self> {
        Self::ALL.get(usize::from(i)).copied()
    }

    /// The stable name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MacroAction::KeepAccel0 => "keep_0",
            MacroAction::KeepAccel1 => "keep_+1",
            MacroAction::KeepDecel2 => "keep_-2",
            MacroAction::KeepDecel8 => "keep_-8",
            MacroAction::ChangeLeft => "change_left",
            MacroAction::ChangeRight => "change_right",
            MacroAction::GapKeeping => "gap_keeping",
        }
    }
}

impl fmt::Display for MacroAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A macro action name that is not one of [`MacroAction::ALL`].
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "unknown macro action '{0}', expected one of keep_0, keep_+1, keep_-2, keep_-8, change_left, change_right, gap_keeping"
)]
pub struct UnknownMacroAction(pub String);

impl FromStr for MacroAction {
    type Err = UnknownMacroAction;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMacroAction(s.to_string()))
    }
}

/// What the ego does for one world step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EgoAction {
    /// One of the paper's macro actions.
    Macro(MacroAction),
    /// A raw control held for the step: longitudinal acceleration (m/s²) and front-wheel
    /// steering angle (rad), for third-party planners.
    Raw {
        /// Acceleration in m/s².
        accel: f64,
        /// Steering angle in rad.
        steer: f64,
    },
}

impl fmt::Display for EgoAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EgoAction::Macro(m) => write!(f, "{m}"),
            EgoAction::Raw { accel, steer } => write!(f, "raw(a={accel}, steer={steer})"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_indices_round_trip() {
        for m in MacroAction::ALL {
            assert_eq!(m.name().parse::<MacroAction>().unwrap(), m);
            assert_eq!(MacroAction::from_index(m.index()), Some(m));
        }
        assert_eq!(MacroAction::from_index(7), None);
        assert!("keep_2".parse::<MacroAction>().is_err());
    }
}
