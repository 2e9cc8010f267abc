//! The simulated ArduCopter's geofence: MAV_CMD_DO_FENCE_ENABLE, the breach check after every
//! simulation step once the GPS has a position (the fence loads only with an EKF origin),
//! FENCE_STATUS at a new breach and at the interval SET_MESSAGE_INTERVAL(162) asks for (only
//! while a fence is enabled), and the breach action while armed: RTL in the air, disarm on the
//! ground (ArduCopter `fence.cpp`, `AC_Fence::check`, `GCS_Fence.cpp`). The fence is enforced
//! only when enabled: an uploaded fence alone changes nothing (research 9). The other flavours
//! answer DO_FENCE_ENABLE UNSUPPORTED and enforce nothing.

use super::*;
use crate::sim::fence::{
    self, Zones, TYPE_ALL, TYPE_ALT_MAX, TYPE_ALT_MIN, TYPE_CIRCLE, TYPE_POLYGON,
};

/// The fence's run-time state.
#[derive(Debug, Default)]
pub(super) struct FenceState {
    /// Enabled fence types (FENCE_TYPE bits).
    enabled: u8,
    /// Types breached now.
    breached: u8,
    breach_count: u16,
    /// Time of the first breach of the current breach, ms since boot.
    breach_time_ms: u32,
    /// The stored fence's zones, in the frame around home.
    zones: Zones,
    /// SET_MESSAGE_INTERVAL(162) and the next FENCE_STATUS of that stream.
    interval: Option<Duration>,
    next_status: Option<Instant>,
    /// The last FENCE_STATUS sent for a new breach ("but not too often": 1 s).
    last_notified: Option<Instant>,
}

impl SimVehicle {
    /// MAV_CMD_DO_FENCE_ENABLE: param1 0 disables, 1 enables (FAILED with no fence present), 2
    /// disables the floor; param2 the types (0 = all).
    pub(super) fn fence_enable(&mut self, param1: f32, param2: f32) -> MavResult {
        if self.flavour() != Flavour::ArduPilot {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        let types = match param2 as u8 & TYPE_ALL {
            0 => TYPE_ALL,
            t => t,
        };
        // `(uint16_t)packet.param1`: NaN and negatives are 0 here, as in C on x86.
        match param1 as u16 {
            0 => self.set_fence(false, types),
            1 if self.fence_present() == 0 => return MavResult::MAV_RESULT_FAILED,
            1 => self.set_fence(true, types),
            2 => self.set_fence(false, TYPE_ALT_MIN),
            _ => return MavResult::MAV_RESULT_FAILED,
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// SET_MESSAGE_INTERVAL for FENCE_STATUS (ArduPilot streams any message it can send).
    pub(super) fn fence_status_interval(&mut self, us: f32, now: Instant) -> MavResult {
        if self.flavour() != Flavour::ArduPilot {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        self.fence.interval = (us > 0.0).then(|| Duration::from_micros(us as u64));
        self.fence.next_status = self.fence.interval.map(|_| now);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// The configured types that exist: the circle and the altitudes always, the polygon
    /// types once a fence with a zone is stored (`AC_Fence::present`).
    fn fence_present(&self) -> u8 {
        let mut mask = TYPE_CIRCLE | TYPE_ALT_MIN | TYPE_ALT_MAX;
        if !self.fence.zones.is_empty() {
            mask |= TYPE_POLYGON;
        }
        self.cfg.fence.types & mask
    }

    fn set_fence(&mut self, on: bool, types: u8) {
        let t = self.cfg.fence.types & types;
        if on {
            self.fence.enabled |= t;
        } else {
            self.fence.enabled &= !t;
            self.fence.breached &= !t;
        }
    }

    /// Rebuilds the zones after a fence upload or clear.
    pub(super) fn fence_changed(&mut self) {
        self.fence.zones = Zones::from_plan(self.fence(), &self.frame);
    }

    /// After each simulation step: the breaches now, FENCE_STATUS and the action on a new one.
    pub(super) fn check_fence(&mut self, now: Instant) {
        if self.fence.enabled == 0 || !self.gps_ready() {
            return;
        }
        let enabled = self.fence.enabled & self.fence_present();
        let breached = fence::breaches(&self.cfg.fence, &self.fence.zones, enabled, self.pos);
        let new = breached & !self.fence.breached;
        if new != 0 {
            if self.fence.breached == 0 {
                self.fence.breach_time_ms = (self.sim_time * 1000.0) as u32;
            }
            self.fence.breach_count = self
                .fence
                .breach_count
                .saturating_add(new.count_ones() as u16)
                .min(65500);
        }
        self.fence.breached = breached;
        if new == 0 {
            return;
        }
        if self
            .fence
            .last_notified
            .is_none_or(|t| now >= t + Duration::from_secs(1))
        {
            self.fence.last_notified = Some(now);
            self.queue.push_back(self.fence_status());
        }
        if self.armed && self.cfg.fence.rtl_on_breach {
            if self.on_ground() {
                self.arm(false, false);
            } else {
                self.set_mode(Mode::Rtl);
            }
        }
    }

    /// The FENCE_STATUS stream, due in `handle_timeout`.
    pub(super) fn fence_timeout(&mut self, now: Instant) {
        let (Some(period), Some(at)) = (self.fence.interval, self.fence.next_status) else {
            return;
        };
        if now < at {
            return;
        }
        self.fence.next_status = Some(now + period);
        // `send_fence_status` sends nothing while no fence is enabled.
        if self.fence.enabled != 0 {
            self.queue.push_back(self.fence_status());
        }
    }

    pub(super) fn fence_deadline(&self) -> Option<Instant> {
        self.fence.next_status
    }

    fn fence_status(&self) -> Msg {
        let b = self.fence.breached;
        let kind = if b & (TYPE_CIRCLE | TYPE_POLYGON) != 0 {
            dialect::FenceBreach::FENCE_BREACH_BOUNDARY
        } else if b & TYPE_ALT_MAX != 0 {
            dialect::FenceBreach::FENCE_BREACH_MAXALT
        } else if b & TYPE_ALT_MIN != 0 {
            dialect::FenceBreach::FENCE_BREACH_MINALT
        } else {
            dialect::FenceBreach::FENCE_BREACH_NONE
        };
        Msg::FENCE_STATUS(dialect::FENCE_STATUS_DATA {
            breach_time: self.fence.breach_time_ms,
            breach_count: self.fence.breach_count,
            breach_status: u8::from(b != 0),
            breach_type: kind,
            // Copter's AC_Avoid is present and not limiting.
            breach_mitigation: dialect::FenceMitigate::FENCE_MITIGATE_NONE,
        })
    }
}
