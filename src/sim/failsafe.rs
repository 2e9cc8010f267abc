//! ArduCopter's GCS failsafe, as both simulated vehicles reproduce it (ArduCopter
//! `events.cpp`: `failsafe_gcs_check`, `failsafe_gcs_on_event`, `failsafe_gcs_off_event`;
//! parameters in `Parameters.cpp`; research notes section 3):
//!
//! - only HEARTBEATs from system `SYSID_MYGCS` (default 255) count as the ground station;
//! - nothing happens until that system has been heard once (a vehicle flown without a GCS);
//! - after `FS_GCS_TIMEOUT` seconds (default 5, range 2 to 120) without one, the failsafe
//!   triggers once: disarmed, it only announces itself ("GCS Failsafe"); armed on the ground it
//!   disarms ("GCS Failsafe - Disarming"); flying, it takes the `FS_GCS_ENABLE` action (1: RTL,
//!   the simulators' default when enabled; 5: LAND), whatever mode it was in (FS_OPTIONS'
//!   "continue in AUTO" is not modelled);
//! - heard again, it says "GCS Failsafe Cleared" and the mode stays what the failsafe made it:
//!   a vehicle in RTL stays in RTL until someone changes its mode.
//!
//! `FS_GCS_ENABLE` defaults to 0 (disabled) since ArduCopter 4.0 (ArduPilot PR 13098), and so
//! it does here. The timeout is counted in real time, like the simulators' message rates: it is
//! a property of the link, and the bridge's `heartbeat_timeout_s` it must undercut is real time
//! too (ArduPilot SITL at `--speedup` counts it in simulated time).

use std::time::Duration;

/// FS_GCS_TIMEOUT's default.
pub const FS_GCS_TIMEOUT_DEFAULT: Duration = Duration::from_secs(5);
/// FS_GCS_TIMEOUT's range, seconds.
pub const FS_GCS_TIMEOUT_RANGE: std::ops::RangeInclusive<f64> = 2.0..=120.0;
/// SYSID_MYGCS's default.
pub const SYSID_MYGCS_DEFAULT: u8 = 255;

/// What FS_GCS_ENABLE asks for when the failsafe triggers in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GcsFailsafeAction {
    /// FS_GCS_ENABLE = 1: return to launch.
    Rtl,
    /// FS_GCS_ENABLE = 5: land where it is.
    Land,
}

/// The GCS failsafe's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GcsFailsafe {
    /// FS_GCS_ENABLE: `None` is 0, disabled.
    pub action: Option<GcsFailsafeAction>,
    /// FS_GCS_TIMEOUT (real time).
    pub timeout: Duration,
    /// SYSID_MYGCS: the only system whose HEARTBEATs count.
    pub gcs_system: u8,
}

impl Default for GcsFailsafe {
    /// ArduCopter's defaults: disabled, 5 s, system 255.
    fn default() -> Self {
        Self {
            action: None,
            timeout: FS_GCS_TIMEOUT_DEFAULT,
            gcs_system: SYSID_MYGCS_DEFAULT,
        }
    }
}

/// A GCS failsafe setting ArduCopter would not take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GcsFailsafeError {
    #[error("FS_GCS_TIMEOUT {timeout_s} s is outside ArduCopter's range of 2 to 120 s")]
    TimeoutOutOfRange { timeout_s: f64 },
}

impl GcsFailsafe {
    /// An enabled failsafe: `action` after `timeout_s` without a HEARTBEAT from `gcs_system`.
    pub fn enabled(
        action: GcsFailsafeAction,
        timeout_s: f64,
        gcs_system: u8,
    ) -> Result<Self, GcsFailsafeError> {
        if !FS_GCS_TIMEOUT_RANGE.contains(&timeout_s) {
            return Err(GcsFailsafeError::TimeoutOutOfRange { timeout_s });
        }
        Ok(Self {
            action: Some(action),
            timeout: Duration::from_secs_f64(timeout_s),
            gcs_system,
        })
    }
}

/// What the vehicle does when the failsafe triggers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailsafeResponse {
    /// Disarmed: nothing but the announcement.
    Announce,
    /// Armed on the ground: disarm.
    Disarm,
    /// Flying: the FS_GCS_ENABLE action.
    Act(GcsFailsafeAction),
}

impl FailsafeResponse {
    /// `failsafe_gcs_on_event`'s choice for an enabled failsafe.
    pub fn of(action: GcsFailsafeAction, armed: bool, on_ground: bool) -> Self {
        match (armed, on_ground) {
            (false, _) => FailsafeResponse::Announce,
            (true, true) => FailsafeResponse::Disarm,
            (true, false) => FailsafeResponse::Act(action),
        }
    }

    /// The STATUSTEXT it sends (`announce_failsafe`).
    pub fn text(self) -> &'static str {
        match self {
            FailsafeResponse::Disarm => "GCS Failsafe - Disarming",
            _ => "GCS Failsafe",
        }
    }
}

/// The STATUSTEXT of a failsafe cleared by a heartbeat (`failsafe_gcs_off_event`).
pub const CLEARED_TEXT: &str = "GCS Failsafe Cleared";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeout_keeps_ardupilots_range_and_the_defaults_are_its_own() {
        let d = GcsFailsafe::default();
        assert_eq!(
            (d.action, d.timeout, d.gcs_system),
            (None, FS_GCS_TIMEOUT_DEFAULT, 255)
        );
        assert!(GcsFailsafe::enabled(GcsFailsafeAction::Rtl, 2.0, 245).is_ok());
        assert_eq!(
            GcsFailsafe::enabled(GcsFailsafeAction::Rtl, 1.5, 245),
            Err(GcsFailsafeError::TimeoutOutOfRange { timeout_s: 1.5 })
        );
        assert!(GcsFailsafe::enabled(GcsFailsafeAction::Land, 121.0, 245).is_err());
    }

    #[test]
    fn only_a_flying_vehicle_takes_the_action() {
        use FailsafeResponse::*;
        let a = GcsFailsafeAction::Rtl;
        assert_eq!(FailsafeResponse::of(a, false, false), Announce);
        assert_eq!(FailsafeResponse::of(a, true, true), Disarm);
        assert_eq!(FailsafeResponse::of(a, true, false), Act(a));
        assert_eq!(Disarm.text(), "GCS Failsafe - Disarming");
    }
}
