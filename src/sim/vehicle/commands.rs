//! The simulated vehicle's answers to COMMAND_LONG: arming (with the flavour's refusals),
//! modes, takeoff, mission start (each autopilot's rules), set-current, speed changes and
//! message intervals, each acknowledged with COMMAND_ACK; and its STATUSTEXT messages.

use super::*;

/// COMPONENT_ARM_DISARM param2 that forces arming (ArduPilot: skips the arming checks).
const FORCE_ARM: f32 = 21196.0;

impl SimVehicle {
    pub(super) fn on_command(
        &mut self,
        from: Endpoint,
        c: &dialect::COMMAND_LONG_DATA,
        now: Instant,
    ) {
        let result = match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm(c.param1 > 0.5, c.param2 == FORCE_ARM),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                match self.flavour().requested_mode(c.param2, c.param3) {
                    Some(mode) => self.set_mode(mode),
                    None => MavResult::MAV_RESULT_UNSUPPORTED,
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if self.armed && self.mode == Mode::Guided {
                    self.activity = Activity::ClimbTo(f64::from(c.param7).max(1.0));
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_MISSION_START => self.mission_start(c.param1, c.param2),
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT if self.flavour() == Flavour::Px4 => {
                MavResult::MAV_RESULT_UNSUPPORTED
            }
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => self.set_current_by_request(c.param1 as u16),
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                self.change_speed(c.param2);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => match c.param1 as u32 {
                33 => {
                    self.position_interval =
                        (c.param2 > 0.0).then(|| Duration::from_micros(c.param2 as u64));
                    MavResult::MAV_RESULT_ACCEPTED
                }
                162 => self.fence_status_interval(c.param2, now),
                _ => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            MavCmd::MAV_CMD_DO_FENCE_ENABLE => self.fence_enable(c.param1, c.param2),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(Mode::Rtl),
            MavCmd::MAV_CMD_NAV_LAND => self.set_mode(Mode::Land),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        self.queue
            .push_back(Msg::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
                command: c.command,
                result,
                progress: 0,
                result_param2: 0,
                target_system: from.system,
                target_component: from.component,
            }));
    }

    pub(super) fn change_speed(&mut self, speed: f32) {
        if speed > 0.0 {
            self.cruise_m_s = f64::from(speed);
        }
    }

    /// Arms or disarms; `force` (param2 = 21196) skips ArduPilot's arming checks.
    pub(super) fn arm(&mut self, arm: bool, force: bool) -> MavResult {
        if !arm {
            self.armed = false;
            self.armed_on_ground_at = None;
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if self.armed {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        let forced = force && self.flavour() == Flavour::ArduPilot;
        let refusal = self
            .flavour()
            .arming_refusal(self.since_boot(), self.cfg.arm_after())
            .filter(|_| !forced);
        if let Some((result, reason)) = refusal {
            self.status_text(MavSeverity::MAV_SEVERITY_CRITICAL, reason);
            if self.flavour() == Flavour::Px4 && !self.position_known() {
                self.status_text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Preflight Fail: vertical velocity unstable",
                );
            }
            return result;
        }
        if self.flavour() == Flavour::ArduPilot && self.mode == Mode::Mission && !forced {
            self.status_text(MavSeverity::MAV_SEVERITY_CRITICAL, "Arm: Mode not armable");
            return MavResult::MAV_RESULT_FAILED;
        }
        self.armed = true;
        self.armed_on_ground_at = self.on_ground().then_some(self.sim_time);
        MavResult::MAV_RESULT_ACCEPTED
    }

    pub(super) fn set_mode(&mut self, mode: Mode) -> MavResult {
        match mode {
            Mode::Mission => match self.flavour() {
                // Copter enters AUTO disarmed (then refuses to arm in it); armed, it starts.
                Flavour::ArduPilot if !self.armed => {
                    self.mode = Mode::Mission;
                    MavResult::MAV_RESULT_ACCEPTED
                }
                Flavour::ArduPilot => self.ardupilot_start_or_resume(),
                Flavour::Px4 => self.px4_mission_mode(self.current_seq),
                Flavour::Generic => self.generic_start(0),
            },
            Mode::Manual | Mode::Guided | Mode::Hold => {
                if matches!(
                    self.activity,
                    Activity::Mission { .. } | Activity::ReturnHome
                ) {
                    self.activity = Activity::Idle;
                }
                self.mode = mode;
                MavResult::MAV_RESULT_ACCEPTED
            }
            Mode::Rtl => {
                self.mode = mode;
                self.activity = Activity::ReturnHome;
                MavResult::MAV_RESULT_ACCEPTED
            }
            Mode::Land => {
                self.mode = mode;
                self.activity = Activity::Landing;
                MavResult::MAV_RESULT_ACCEPTED
            }
        }
    }

    pub(super) fn mission_start(&mut self, first: f32, last: f32) -> MavResult {
        match self.flavour() {
            Flavour::ArduPilot => {
                if first != 0.0 || last != 0.0 {
                    self.status_text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Mission start: first-item/last item not supported",
                    );
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.ardupilot_start_or_resume()
            }
            Flavour::Px4 => self.px4_mission_mode(first.max(0.0) as u16),
            Flavour::Generic => self.generic_start(first.max(0.0) as u16),
        }
    }

    /// ArduCopter's MISSION_START(0, 0) / AUTO: armed, a takeoff first when on the ground, then
    /// resume at the stored index or start at seq 1.
    pub(super) fn ardupilot_start_or_resume(&mut self) -> MavResult {
        let n = self.mission().len() as u16;
        if !self.armed || n < 2 {
            return MavResult::MAV_RESULT_DENIED;
        }
        let from = self.resume_seq.filter(|&s| s >= 1 && s < n).unwrap_or(1);
        if self.on_ground() && !self.takeoff_first(from) {
            self.status_text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Auto: Missing Takeoff Cmd",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.mode = Mode::Mission;
        self.set_current(from);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// ArduPilot's `starts_with_takeoff_cmd`: the first navigation command from `from`, NAV_DELAY
    /// and DO commands skipped, is a takeoff.
    pub(super) fn takeoff_first(&self, from: u16) -> bool {
        self.mission()
            .iter()
            .skip(usize::from(from))
            .find(|it| it.command <= MAV_CMD_NAV_LAST && it.command != items::CMD_NAV_DELAY)
            .is_some_and(|it| it.command == items::CMD_NAV_TAKEOFF)
    }

    /// PX4's mission mode (MISSION_START or DO_SET_MODE AUTO/MISSION) at `seq`.
    pub(super) fn px4_mission_mode(&mut self, seq: u16) -> MavResult {
        if !self.mission_valid || usize::from(seq) >= self.mission().len() {
            self.status_text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Mission start denied! No valid mission",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.mode = Mode::Mission;
        self.set_current(seq);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// The common dialect's MISSION_START: at `first` (0 = the first item).
    pub(super) fn generic_start(&mut self, first: u16) -> MavResult {
        if usize::from(first) >= self.mission().len() {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.mode = Mode::Mission;
        self.set_current(first);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// DO_SET_MISSION_CURRENT or MISSION_SET_CURRENT: in a flying mission a jump; otherwise the
    /// item the next start begins at.
    pub(super) fn set_current_by_request(&mut self, seq: u16) -> MavResult {
        if usize::from(seq) >= self.mission().len() {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.set_current(seq);
        MavResult::MAV_RESULT_ACCEPTED
    }

    pub(super) fn set_current(&mut self, seq: u16) {
        self.current_seq = seq;
        self.resume_seq = Some(seq);
        if self.flavour() == Flavour::Px4 {
            self.server
                .report_current(Some((MissionKind::Mission, seq)));
        }
        if self.mode == Mode::Mission && usize::from(seq) < self.mission().len() {
            self.fly_item(seq);
        }
        self.queue.push_back(self.mission_current());
    }

    /// A STATUSTEXT; a text longer than one message goes out in chunks of one id (MAVLink 2).
    pub(super) fn status_text(&mut self, severity: MavSeverity, text: &str) {
        const CHUNK: usize = 50;
        let bytes = text.as_bytes();
        let chunked = bytes.len() > CHUNK;
        if chunked {
            self.status_id = self.status_id.wrapping_add(1).max(1);
        }
        // A text of exactly n * 50 bytes ends with an empty chunk, so the end is seen.
        let chunks = bytes.len() / CHUNK + usize::from(chunked);
        for k in 0..chunks.max(1) {
            let part = bytes.get(k * CHUNK..).unwrap_or(&[]);
            let mut buf = [0u8; CHUNK];
            for (b, c) in buf.iter_mut().zip(part) {
                *b = *c;
            }
            self.queue
                .push_back(Msg::STATUSTEXT(dialect::STATUSTEXT_DATA {
                    severity,
                    text: buf.into(),
                    id: if chunked { self.status_id } else { 0 },
                    chunk_seq: k as u8,
                }));
        }
    }
}
