//! The simulated vehicle's GCS failsafe (`sim::failsafe` says what ArduCopter does): HEARTBEATs
//! of SYSID_MYGCS keep it quiet; FS_GCS_TIMEOUT (real time) after the last one it triggers
//! once, and a heartbeat clears it without changing the mode back.

use super::*;
use crate::sim::failsafe::{FailsafeResponse, GcsFailsafeAction, CLEARED_TEXT};

impl SimVehicle {
    /// A HEARTBEAT of SYSID_MYGCS.
    pub(super) fn gcs_heard(&mut self, now: Instant) {
        self.gcs_seen = Some(now);
        if self.in_gcs_failsafe {
            self.in_gcs_failsafe = false;
            self.status_text(MavSeverity::MAV_SEVERITY_WARNING, CLEARED_TEXT);
        }
    }

    /// When the failsafe will trigger if no heartbeat comes (`None`: disabled, never heard,
    /// or already triggered).
    pub(super) fn gcs_failsafe_due(&self) -> Option<Instant> {
        let fs = self.cfg.gcs_failsafe;
        fs.action?;
        if self.in_gcs_failsafe {
            return None;
        }
        // ArduCopter triggers once the silence is longer than the timeout.
        self.gcs_seen
            .map(|seen| seen + fs.timeout + Duration::from_millis(1))
    }

    pub(super) fn check_gcs_failsafe(&mut self, now: Instant) {
        let Some(action) = self.cfg.gcs_failsafe.action else {
            return;
        };
        if self.gcs_failsafe_due().is_none_or(|due| now < due) {
            return;
        }
        self.in_gcs_failsafe = true;
        let response = FailsafeResponse::of(action, self.armed, self.on_ground());
        self.status_text(MavSeverity::MAV_SEVERITY_WARNING, response.text());
        match response {
            FailsafeResponse::Announce => {}
            FailsafeResponse::Disarm => {
                self.arm(false, false);
                self.activity = Activity::Idle;
            }
            FailsafeResponse::Act(GcsFailsafeAction::Rtl) => {
                self.set_mode(Mode::Rtl);
            }
            FailsafeResponse::Act(GcsFailsafeAction::Land) => {
                self.set_mode(Mode::Land);
            }
        }
    }
}
