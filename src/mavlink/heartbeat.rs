//! Liveness and heartbeats as pure schedules: a per-vehicle monitor (any message counts as a
//! sign of life; lost after a configurable silence, 3 s by default as in MAVSDK) and the ground
//! station's own 1 Hz HEARTBEAT.

use std::time::{Duration, Instant};

use super::dialect;
use super::Msg;

/// Default silence after which a vehicle counts as lost (MAVSDK uses 3 s, QGC 3.5 s).
pub const DEFAULT_LOST_AFTER: Duration = Duration::from_secs(3);
/// Heartbeat period of a ground station.
pub const GCS_HEARTBEAT_PERIOD: Duration = Duration::from_secs(1);

/// A change of a vehicle's liveness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    Lost,
    Returned,
}

/// Tracks one vehicle: last message time and whether it is currently considered alive.
#[derive(Debug, Clone)]
pub struct LivenessMonitor {
    lost_after: Duration,
    last_seen: Instant,
    alive: bool,
}

impl LivenessMonitor {
    /// A monitor for a vehicle first heard at `now`.
    pub fn new(lost_after: Duration, now: Instant) -> Self {
        Self {
            lost_after,
            last_seen: now,
            alive: true,
        }
    }

    /// Any message from the vehicle. Returns `Returned` when it had been lost.
    pub fn on_message(&mut self, now: Instant) -> Option<Liveness> {
        self.last_seen = self.last_seen.max(now);
        if self.alive {
            None
        } else {
            self.alive = true;
            Some(Liveness::Returned)
        }
    }

    /// Call at or after `poll_timeout`; returns `Lost` once when the silence is too long.
    pub fn check(&mut self, now: Instant) -> Option<Liveness> {
        if self.alive && now >= self.last_seen + self.lost_after {
            self.alive = false;
            Some(Liveness::Lost)
        } else {
            None
        }
    }

    pub fn is_alive(&self) -> bool {
        self.alive
    }

    pub fn last_seen(&self) -> Instant {
        self.last_seen
    }

    /// When the vehicle will be declared lost if nothing arrives; `None` while lost.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.alive.then(|| self.last_seen + self.lost_after)
    }
}

/// Emits a MAV_TYPE_GCS heartbeat every `period`.
#[derive(Debug, Clone)]
pub struct HeartbeatEmitter {
    period: Duration,
    next: Instant,
}

impl HeartbeatEmitter {
    /// The first heartbeat is due at once.
    pub fn new(period: Duration, now: Instant) -> Self {
        Self { period, next: now }
    }

    /// The heartbeat to send if one is due at `now`.
    pub fn poll(&mut self, now: Instant) -> Option<Msg> {
        if now < self.next {
            return None;
        }
        // Skip missed beats instead of bursting after a stall.
        while self.next <= now {
            self.next += self.period;
        }
        Some(gcs_heartbeat())
    }

    pub fn poll_timeout(&self) -> Instant {
        self.next
    }
}

/// A ground station's HEARTBEAT: MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID.
pub fn gcs_heartbeat() -> Msg {
    Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: dialect::MavType::MAV_TYPE_GCS,
        autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: dialect::MavModeFlag::empty(),
        system_status: dialect::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicle_is_lost_after_the_silence_and_returns_on_any_message() {
        let t0 = Instant::now();
        let mut m = LivenessMonitor::new(DEFAULT_LOST_AFTER, t0);
        assert_eq!(m.check(t0 + Duration::from_millis(2999)), None);
        assert_eq!(m.on_message(t0 + Duration::from_secs(2)), None);
        assert_eq!(m.poll_timeout(), Some(t0 + Duration::from_secs(5)));
        assert_eq!(m.check(t0 + Duration::from_millis(4999)), None);
        assert_eq!(m.check(t0 + Duration::from_secs(5)), Some(Liveness::Lost));
        assert_eq!(m.check(t0 + Duration::from_secs(9)), None, "reported once");
        assert!(!m.is_alive());
        assert_eq!(m.poll_timeout(), None);
        assert_eq!(
            m.on_message(t0 + Duration::from_secs(10)),
            Some(Liveness::Returned)
        );
        assert!(m.is_alive());
    }

    #[test]
    fn heartbeats_are_due_once_per_period() {
        let t0 = Instant::now();
        let mut e = HeartbeatEmitter::new(GCS_HEARTBEAT_PERIOD, t0);
        assert!(
            matches!(e.poll(t0), Some(Msg::HEARTBEAT(h)) if h.mavtype == dialect::MavType::MAV_TYPE_GCS)
        );
        assert!(e.poll(t0 + Duration::from_millis(999)).is_none());
        assert!(e.poll(t0 + Duration::from_secs(1)).is_some());
        // After a 5 s stall: one beat, not five.
        assert!(e.poll(t0 + Duration::from_secs(6)).is_some());
        assert!(e.poll(t0 + Duration::from_secs(6)).is_none());
        assert_eq!(e.poll_timeout(), t0 + Duration::from_secs(7));
    }
}
