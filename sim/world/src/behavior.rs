//! The other agents' behavior, after BARK's `BehaviorMobilRuleBased`: IDM longitudinal control,
//! MOBIL lane-change decisions with BARK's lane-change filter, and lane tracking (BARK's Stanley
//! controller by default, rulesim's pure pursuit on the tracked corridor's reference line as an
//! option; the world applies them, `World::step`).
//!
//! Parameters default to the paper's (DESIGN.md §2). The IDM acceleration is clamped to
//! [`IDM_ACCEL_BOUNDS`] = [-5, 8] m/s², BARK's bounds.

use rulesim_schemas::{
    BehaviorSpec, EgoLaneChange, IdmLeader, LaneChangeGaps, LaneChangeTargets, LaneEndRule,
    Tracking,
};

/// Clamp range of the IDM acceleration (m/s²), BARK's bounds.
pub const IDM_ACCEL_BOUNDS: (f64, f64) = (-5.0, 8.0);
/// The ego's desired velocity for its gap-keeping macro action (m/s).
pub const EGO_DESIRED_SPEED: f64 = 14.0;
/// Smallest gap used in the IDM interaction term, so overlapping vehicles brake hard instead
/// of dividing by zero (m).
pub const MIN_IDM_GAP: f64 = 0.01;

/// IDM parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdmParams {
    /// Desired velocity v0 (m/s).
    pub v0: f64,
    /// Maximum acceleration a (m/s²).
    pub a_max: f64,
    /// Desired time headway T (s).
    pub headway: f64,
    /// Comfortable deceleration b (m/s², positive).
    pub b_comf: f64,
    /// Minimum gap s0 (m).
    pub s0: f64,
    /// Exponent δ.
    pub delta: f64,
}

impl Default for IdmParams {
    fn default() -> Self {
        Self {
            v0: 10.0,
            a_max: 1.7,
            headway: 2.5,
            b_comf: 2.0,
            s0: 2.0,
            delta: 4.0,
        }
    }
}

/// MOBIL and lane-change filter parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MobilParams {
    /// Politeness p.
    pub politeness: f64,
    /// Safe deceleration b_safe (m/s², positive): the new follower may not have to brake harder.
    pub b_safe: f64,
    /// Acceleration threshold a_thr (m/s²).
    pub a_thr: f64,
    /// Filter: minimum gap behind to the new follower (m), plus `time_gap` times the absolute
    /// speed difference to it (BARK's `MinVehicleRearDistance`).
    pub min_rear_gap: f64,
    /// Filter: minimum gap ahead to the new leader (m) (BARK's `MinVehicleFrontDistance`).
    pub min_front_gap: f64,
    /// Filter: time gap (s) on the rear speed difference (BARK's `TimeKeepingGap`).
    pub time_gap: f64,
    /// Measure the distances of the lane-change decision bumper to bumper instead of centre to
    /// centre as BARK does (false, the default; scenario files choose with
    /// `behavior.lane_change_gaps`). The synthetic human drivers of the traffic generator use
    /// bumper gaps: with the paper's 0.5 m / 1 m filter distances, BARK's centre distances
    /// accept gaps in which the boxes overlap, and a recording standing in for human traffic
    /// should have no collisions.
    pub bumper_gaps: bool,
    /// rulesim's physical check of a lane change ([`crate::World::change_safe`]; false, the
    /// default, decides as BARK does: its agents may cut in so close that the new follower
    /// cannot stop, docs/FIDELITY.md): never start a change, nor go on with one while still in
    /// the old lane, that the new follower could not stop for (scenario files:
    /// `behavior.cut_in_check`).
    pub cut_in_check: bool,
    /// Which lanes a change may go to: `Some(m)` is BARK's `MinRemainingLaneCorridorDistance`
    /// (the default, 60 m: a lane, the own one included, is a candidate only while its
    /// corridor goes on for at least `m` from the centre; with none, a change in progress is
    /// aborted); `None` is rulesim's first rule (never into a lane that ends sooner than the
    /// own one).
    pub min_remaining: Option<f64>,
}

/// BARK's default `MinRemainingLaneCorridorDistance` (m; `lane_change_behavior.hpp`).
pub const MIN_REMAINING_M: f64 = 60.0;

impl Default for MobilParams {
    fn default() -> Self {
        Self {
            politeness: 0.0,
            b_safe: 4.0,
            a_thr: 0.2,
            min_rear_gap: 0.5,
            min_front_gap: 1.0,
            time_gap: 0.5,
            bumper_gaps: false,
            cut_in_check: false,
            min_remaining: Some(MIN_REMAINING_M),
        }
    }
}

/// Where the IDM stops for the end of an ending lane (`behavior.lane_end`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneEndStop {
    /// BARK's `BaseIDM` with `BrakeForLaneEnd`: a standing obstacle `stop_before` m before
    /// the corridor's end, the gap measured from the vehicle's centre, seen once that gap is
    /// at most `within` m.
    Bark {
        /// `BrakeForLaneEndDistanceOffset` (m).
        stop_before: f64,
        /// `BrakeForLaneEndEnabledDistance` (m).
        within: f64,
    },
    /// rulesim's first rule: the usable end of the lane, from the front bumper, always seen.
    Bumper,
}

/// The reference configs' `BrakeForLaneEndDistanceOffset`: the other agents' (`mobil.json`)
/// and the ego's gap keeping (`common.json`), in m.
pub const LANE_END_STOP_M: (f64, f64) = (25.0, 30.0);
/// The reference configs' `BrakeForLaneEndEnabledDistance` (m).
pub const LANE_END_WITHIN_M: f64 = 60.0;

/// All behavior parameters of one agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BehaviorParams {
    /// Longitudinal model.
    pub idm: IdmParams,
    /// Lateral decisions.
    pub mobil: MobilParams,
    /// Standard deviation of a per-step acceleration noise (uniform, zero mean), m/s².
    pub accel_noise_std: f64,
    /// Where the IDM stops for an ending lane.
    pub lane_end: LaneEndStop,
    /// The ego only: after a lane change its keep-lane actions keep the change's target lane
    /// (BARK's macro actions; true, the default) instead of the lane of its centre.
    pub hold_lane_change: bool,
    /// Which vehicle the IDM follows: true (the default) is BARK's `GetAgentInFront`, the
    /// nearest vehicle ahead whose centre is in the tracked lane, and during a lane change only
    /// the target lane's; false is rulesim's first rule, any vehicle overlapping the lane by
    /// more than [`crate::world::OCCUPY_OVERLAP`], and during a change also the old lane's.
    pub leader_by_centre: bool,
    /// How the vehicle steers along the lane it tracks.
    pub tracking: TrackingMode,
}

/// How a vehicle steers along the lane it tracks (`behavior.tracking`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackingMode {
    /// BARK's `CalculateSteeringAngle` (Stanley on the front axle, `single_track.hpp`),
    /// recomputed at each of [`STANLEY_SUBSTEPS`] Euler sub-steps of a world step.
    Stanley {
        /// Cross-track gain `k` of `δ = θ_e + atan2(−k e, v)`.
        gain: f64,
    },
    /// rulesim's first rule: pure pursuit ([`TrackingParams`]), one steering per world step,
    /// integrated over the world's sub-steps.
    Pursuit,
}

/// BARK's sub-steps of one plan (`BehaviorIDMClassic::NumTrajectoryTimePoints` 11, so 10
/// Euler steps of `dt / 10`).
pub const STANLEY_SUBSTEPS: u32 = 10;
/// BARK's `BehaviorIDMLaneTracking::CrosstrackErrorGain` class default.
pub const STANLEY_GAIN: f64 = 1.0;
/// BARK's `DynamicModel::delta_max` (rad).
pub const STANLEY_MAX_STEER: f64 = 0.2;
/// BARK's `DynamicModel::lat_acc_max` (m/s²): the steering is also bounded by
/// `atan2(lat_acc_max · wheel base, v²)`.
pub const STANLEY_LAT_ACC_MAX: f64 = 4.0;

impl Default for BehaviorParams {
    fn default() -> Self {
        Self::from_spec(&BehaviorSpec::default(), false)
    }
}

impl BehaviorParams {
    /// The paper's defaults with a scenario's overrides applied; `ego` selects the ego's
    /// default desired velocity (14 m/s) instead of the others' (10 m/s).
    pub fn from_spec(spec: &BehaviorSpec, ego: bool) -> Self {
        let (di, dm) = (IdmParams::default(), MobilParams::default());
        let pick = |o: Option<f64>, dflt: f64| o.unwrap_or(dflt);
        let v0_default = if ego { EGO_DESIRED_SPEED } else { di.v0 };
        Self {
            idm: IdmParams {
                v0: pick(spec.v0, v0_default),
                a_max: pick(spec.a_max, di.a_max),
                headway: pick(spec.headway, di.headway),
                b_comf: pick(spec.b_comf, di.b_comf),
                s0: pick(spec.s0, di.s0),
                delta: pick(spec.delta, di.delta),
            },
            mobil: MobilParams {
                politeness: pick(spec.politeness, dm.politeness),
                b_safe: pick(spec.b_safe, dm.b_safe),
                a_thr: pick(spec.a_thr, dm.a_thr),
                min_rear_gap: pick(spec.min_rear_gap, dm.min_rear_gap),
                min_front_gap: pick(spec.min_front_gap, dm.min_front_gap),
                time_gap: pick(spec.time_gap, dm.time_gap),
                bumper_gaps: spec
                    .lane_change_gaps
                    .map_or(dm.bumper_gaps, |g| g == LaneChangeGaps::Bumper),
                cut_in_check: spec.cut_in_check.unwrap_or(dm.cut_in_check),
                min_remaining: match spec.lane_change_targets {
                    Some(LaneChangeTargets::Longer) => None,
                    Some(LaneChangeTargets::Bark) | None => {
                        Some(pick(spec.lane_change_min_remaining_m, MIN_REMAINING_M))
                    }
                },
            },
            accel_noise_std: pick(spec.accel_noise_std, 0.0),
            lane_end: match spec.lane_end.unwrap_or(LaneEndRule::Bark) {
                LaneEndRule::Bumper => LaneEndStop::Bumper,
                LaneEndRule::Bark => LaneEndStop::Bark {
                    stop_before: pick(
                        spec.lane_end_stop_m,
                        if ego {
                            LANE_END_STOP_M.1
                        } else {
                            LANE_END_STOP_M.0
                        },
                    ),
                    within: pick(spec.lane_end_brake_within_m, LANE_END_WITHIN_M),
                },
            },
            hold_lane_change: spec.ego_lane_change.unwrap_or(EgoLaneChange::Hold)
                == EgoLaneChange::Hold,
            leader_by_centre: spec.idm_leader.unwrap_or(IdmLeader::Centre) == IdmLeader::Centre,
            tracking: match spec.tracking.unwrap_or(Tracking::Stanley) {
                Tracking::Stanley => TrackingMode::Stanley {
                    gain: pick(spec.tracking_gain, STANLEY_GAIN),
                },
                Tracking::Pursuit => TrackingMode::Pursuit,
            },
        }
    }
}

/// What is ahead of a vehicle: the bumper-to-bumper gap (m) and the obstacle's speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lead {
    /// Bumper-to-bumper gap (m); may be <= 0 when overlapping.
    pub gap: f64,
    /// The leader's speed (m/s).
    pub v: f64,
}

impl Lead {
    /// The nearer of two optional leads (by gap).
    pub fn nearer(a: Option<Lead>, b: Option<Lead>) -> Option<Lead> {
        match (a, b) {
            (Some(x), Some(y)) => Some(if y.gap < x.gap { y } else { x }),
            (x, None) => x,
            (None, y) => y,
        }
    }
}

/// The desired gap s* = s0 + v T + v Δv / (2 sqrt(a b)) (may be below s0 when approaching
/// more slowly than the leader, as in the plain formula).
pub fn idm_desired_gap(p: &IdmParams, v: f64, v_lead: f64) -> f64 {
    p.s0 + v * p.headway + v * (v - v_lead) / (2.0 * (p.a_max * p.b_comf).sqrt())
}

/// The plain IDM acceleration a [1 - (v/v0)^δ - (s*/s)²], without clamping.
pub fn idm_accel_raw(p: &IdmParams, v: f64, lead: Option<Lead>) -> f64 {
    let x = v / p.v0;
    // δ = 4 (the paper's) as two squarings: `powf` was an eighth of a planning step
    let free = 1.0
        - if p.delta == 4.0 {
            let x2 = x * x;
            x2 * x2
        } else {
            x.powf(p.delta)
        };
    let inter = match lead {
        Some(l) => {
            let s_star = idm_desired_gap(p, v, l.v);
            let s = l.gap.max(MIN_IDM_GAP);
            (s_star / s) * (s_star / s)
        }
        None => 0.0,
    };
    p.a_max * (free - inter)
}

/// The IDM acceleration clamped to [`IDM_ACCEL_BOUNDS`].
pub fn idm_accel(p: &IdmParams, v: f64, lead: Option<Lead>) -> f64 {
    idm_accel_raw(p, v, lead).clamp(IDM_ACCEL_BOUNDS.0, IDM_ACCEL_BOUNDS.1)
}

/// The accelerations MOBIL weighs for one candidate lane change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MobilInputs {
    /// Own acceleration staying in the lane.
    pub a_self: f64,
    /// Own acceleration after the change.
    pub a_self_new: f64,
    /// The new follower's acceleration now and after the change (None: no new follower).
    pub new_follower: Option<(f64, f64)>,
    /// Distance behind to the new follower (m) and its speed, if any (the world passes BARK's
    /// centre-to-centre distances).
    pub rear: Option<Lead>,
    /// Distance ahead to the new leader or the lane's end (m), if any (likewise).
    pub front_gap: Option<f64>,
    /// Own speed (m/s).
    pub v_self: f64,
}

/// MOBIL's verdict on one candidate, as BARK's `BehaviorMobilRuleBased` with the lane-change
/// filter of `BehaviorLaneChangeRuleBased` (`lane_change_behavior.cpp`): `Some(incentive)` when
/// the change passes the filter (rear distance at least `min_rear_gap + time_gap |v_rear -
/// v_self|`, front distance at least `min_front_gap`), is safe (the new follower would brake less than
/// `b_safe`) and its incentive `a'_self - a_self - p (a_follower - a'_follower)` exceeds
/// `a_thr`; `None` otherwise. As in BARK, only the new follower enters the incentive.
pub fn mobil_decide(p: &MobilParams, m: &MobilInputs) -> Option<f64> {
    if !lane_change_filter(p, m.rear, m.front_gap, m.v_self) {
        return None;
    }
    // safety: the new follower must brake less than b_safe
    if let Some((_, after)) = m.new_follower
        && after <= -p.b_safe
    {
        return None;
    }
    let gain_new = m.new_follower.map_or(0.0, |(now, after)| after - now);
    let incentive = m.a_self_new - m.a_self + p.politeness * gain_new;
    (incentive > p.a_thr).then_some(incentive)
}

/// BARK's lane-change filter (`CheckIfLaneChangeBeneficial`): the new follower `rear` is at
/// least `min_rear_gap + time_gap · |Δv|` behind, the new leader (or the corridor's end)
/// `front_gap` at least `min_front_gap` ahead.
pub fn lane_change_filter(
    p: &MobilParams,
    rear: Option<Lead>,
    front_gap: Option<f64>,
    v_self: f64,
) -> bool {
    let rear_ok = rear.is_none_or(|r| r.gap >= p.min_rear_gap + p.time_gap * (r.v - v_self).abs());
    let front_ok = front_gap.is_none_or(|g| g >= p.min_front_gap);
    rear_ok && front_ok
}

/// Pure-pursuit lane tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingParams {
    /// Look-ahead time (s): look-ahead distance = clamp(v * time, min, max).
    pub lookahead_time: f64,
    /// Minimum look-ahead distance (m).
    pub lookahead_min: f64,
    /// Maximum look-ahead distance (m).
    pub lookahead_max: f64,
    /// Steering limit (rad).
    pub max_steer: f64,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            lookahead_time: 1.2,
            lookahead_min: 6.0,
            lookahead_max: 25.0,
            max_steer: 0.6,
        }
    }
}

impl TrackingParams {
    /// Look-ahead distance at speed `v`.
    pub fn lookahead(&self, v: f64) -> f64 {
        (v * self.lookahead_time).clamp(self.lookahead_min, self.lookahead_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const REFERENCE: &str = include_str!("../tests/data/idm_reference.csv");

    fn reference_rows() -> Vec<Vec<f64>> {
        REFERENCE
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("v,"))
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|x| x.trim().parse::<f64>().unwrap())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn idm_matches_the_reference_csv() {
        let p = IdmParams::default();
        let rows = reference_rows();
        assert!(rows.len() >= 13, "reference rows: {}", rows.len());
        for r in rows {
            let (v, v_lead, gap) = (r[0], r[1], r[2]);
            let lead = Some(Lead { gap, v: v_lead });
            let s_star = idm_desired_gap(&p, v, v_lead);
            assert!(
                (s_star - r[3]).abs() < 1e-6,
                "s* v={v} vl={v_lead} gap={gap}: {s_star} vs {}",
                r[3]
            );
            let raw = idm_accel_raw(&p, v, lead);
            assert!(
                (raw - r[4]).abs() < 1e-6,
                "acc_idm v={v} vl={v_lead} gap={gap}: {raw} vs {}",
                r[4]
            );
            let free = idm_accel_raw(&p, v, None);
            assert!((free - r[5]).abs() < 1e-6, "free v={v}: {free} vs {}", r[5]);
            let clipped = idm_accel(&p, v, lead);
            assert!(
                (clipped - r[8]).abs() < 1e-6,
                "clipped v={v} vl={v_lead} gap={gap}: {clipped} vs {}",
                r[8]
            );
        }
    }

    proptest! {
        #[test]
        fn idm_is_bounded_and_monotone(v in 0.0f64..20.0, vl in 0.0f64..20.0, gap in 0.0f64..200.0, extra in 0.1f64..50.0) {
            let p = IdmParams::default();
            let a = idm_accel(&p, v, Some(Lead { gap, v: vl }));
            prop_assert!((IDM_ACCEL_BOUNDS.0..=IDM_ACCEL_BOUNDS.1).contains(&a));
            prop_assert!(a <= p.a_max + 1e-12);
            // a larger gap never makes the vehicle brake harder
            let a2 = idm_accel(&p, v, Some(Lead { gap: gap + extra, v: vl }));
            prop_assert!(a2 >= a - 1e-12);
            // a leader never helps compared with a free road
            prop_assert!(a <= idm_accel(&p, v, None) + 1e-12);
        }

        #[test]
        fn mobil_never_accepts_an_unsafe_change(a_self in -5.0f64..2.0, a_new in -5.0f64..2.0,
            f_now in -5.0f64..2.0, f_after in -8.0f64..2.0, rear in 0.0f64..40.0, vf in 0.0f64..15.0) {
            let p = MobilParams::default();
            let m = MobilInputs { a_self, a_self_new: a_new, new_follower: Some((f_now, f_after)),
                rear: Some(Lead { gap: rear, v: vf }), front_gap: None, v_self: 8.0 };
            if let Some(inc) = mobil_decide(&p, &m) {
                prop_assert!(f_after > -p.b_safe);
                prop_assert!(inc > p.a_thr);
                prop_assert!(rear >= p.min_rear_gap + p.time_gap * (vf - 8.0).abs());
            }
        }
    }

    #[test]
    fn mobil_accept_and_reject_cases() {
        let p = MobilParams::default();
        let base = MobilInputs {
            a_self: -2.0,
            a_self_new: 1.0,
            new_follower: Some((0.5, -1.0)),
            rear: Some(Lead { gap: 10.0, v: 8.0 }),
            front_gap: Some(20.0),
            v_self: 8.0,
        };
        assert_eq!(mobil_decide(&p, &base), Some(3.0));
        // the new follower would have to brake b_safe or harder
        for after in [-4.5, -4.0] {
            let m = MobilInputs {
                new_follower: Some((0.5, after)),
                ..base
            };
            assert_eq!(mobil_decide(&p, &m), None);
        }
        // not enough incentive
        let m = MobilInputs {
            a_self_new: -1.85,
            ..base
        };
        assert_eq!(mobil_decide(&p, &m), None);
        // the filter: behind, 0.5 m + 0.5 s * |8 - 4| m/s = 2.5 m for a follower 4 m/s slower
        // (and faster: the difference counts both ways); ahead, 1 m whatever the speeds
        for (gap, v, ok) in [
            (2.4, 4.0, false),
            (2.6, 4.0, true),
            (2.4, 12.0, false),
            (0.6, 8.0, true),
        ] {
            let m = MobilInputs {
                rear: Some(Lead { gap, v }),
                ..base
            };
            assert_eq!(
                mobil_decide(&p, &m).is_some(),
                ok,
                "rear gap {gap} at {v} m/s"
            );
        }
        for (gap, ok) in [(0.9, false), (1.1, true)] {
            let m = MobilInputs {
                front_gap: Some(gap),
                ..base
            };
            assert_eq!(mobil_decide(&p, &m).is_some(), ok, "front gap {gap}");
        }
        // politeness makes the new follower's loss count (BARK: the new follower only)
        let polite = MobilParams {
            politeness: 1.0,
            ..p
        };
        assert_eq!(mobil_decide(&polite, &base), Some(3.0 + (-1.5)));
    }
}
