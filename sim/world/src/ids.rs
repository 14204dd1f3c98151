//! Typed indices: lanes and corridors of a road, vehicle slots of a world. Each wraps the
//! narrow integer the world stores (so a lane index can never be used as a corridor index, and
//! nothing truncates silently); conversions from `usize` are checked, conversions to `usize`
//! (for indexing) are free.

use std::fmt;

macro_rules! index_type {
    ($(#[$doc:meta])* $name:ident, $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
        pub struct $name(u16);

        impl $name {
            /// The largest count of this kind a world may hold.
            pub const CAPACITY: usize = u16::MAX as usize;

            /// The index `i`, if it fits ([`Self::CAPACITY`]).
            pub fn from_index(i: usize) -> Option<Self> {
                if i < Self::CAPACITY {
                    u16::try_from(i).ok().map($name)
                } else {
                    None
                }
            }

            /// A raw value, for sentinels beyond the capacity.
            #[allow(dead_code, reason = "only some kinds need a sentinel")]
            pub(crate) const fn from_raw(v: u16) -> Self {
                $name(v)
            }

            /// As an index into the list it counts.
            pub const fn index(self) -> usize {
                self.0 as usize
            }

            /// The stored value (what the wire and digests carry).
            pub const fn get(self) -> u16 {
                self.0
            }
        }

        impl From<$name> for usize {
            fn from(i: $name) -> usize {
                i.index()
            }
        }

        impl From<$name> for u32 {
            fn from(i: $name) -> u32 {
                u32::from(i.0)
            }
        }

        impl From<$name> for u64 {
            fn from(i: $name) -> u64 {
                u64::from(i.0)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{} {}", $what, self.0)
            }
        }
    };
}

index_type!(
    /// Index of a lane in `Road::lanes`.
    LaneIdx,
    "lane"
);
index_type!(
    /// Index of a corridor in `Road::corridors`.
    CorridorIdx,
    "corridor"
);
index_type!(
    /// A vehicle's slot: its index in `World::vehicles()`.
    Slot,
    "slot"
);

/// A vehicle's id: the scenario's (and the recording's, the wire's) agent id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct AgentId(pub u32);

impl AgentId {
    /// The id as the formats carry it.
    pub const fn get(self) -> u32 {
        self.0
    }
}

impl From<u32> for AgentId {
    fn from(id: u32) -> Self {
        AgentId(id)
    }
}

impl From<AgentId> for u32 {
    fn from(id: AgentId) -> u32 {
        id.0
    }
}

impl From<AgentId> for u64 {
    fn from(id: AgentId) -> u64 {
        u64::from(id.0)
    }
}

impl fmt::Display for AgentId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_are_checked() {
        assert_eq!(LaneIdx::from_index(3).map(usize::from), Some(3));
        assert_eq!(LaneIdx::from_index(LaneIdx::CAPACITY), None);
        assert_eq!(CorridorIdx::from_index(usize::MAX), None);
        assert_eq!(Slot::from_index(65_534).map(Slot::get), Some(65_534));
        assert_eq!(u32::from(CorridorIdx::from_index(7).unwrap()), 7);
        assert_eq!(LaneIdx::from_index(2).unwrap().to_string(), "lane 2");
    }
}
