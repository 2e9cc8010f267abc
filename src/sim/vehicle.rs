//! A simulated multicopter as a sans-IO state machine: HEARTBEAT at 1 Hz, GLOBAL_POSITION_INT
//! at 5 Hz, MISSION_CURRENT at 1 Hz; a mission server for MISSION and FENCE; COMMAND_LONG for
//! mode, arm, takeoff, mission start, set-current, speed and message intervals, each answered
//! with COMMAND_ACK; and flight of the uploaded mission at its cruise speed, reporting
//! MISSION_ITEM_REACHED. Simulated time runs `speedup` times faster than `now`; message rates
//! stay in real time.
//!
//! What differs between an ArduCopter, a PX4 and the generic vehicle is asked of
//! [`Flavour`], which holds every observed behaviour of the real
//! autopilots and says where it comes from.
//!
//! Owns one simulated vehicle's state: position, mode, armed state, its mission server, fence
//! and GCS failsafe. May not touch a socket or the clock (`sim::run` feeds it frames and `now`
//! and sends what it returns) or anything beyond `sim`, `mavlink` and `geodesy`.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::failsafe::GcsFailsafe;
use super::flavour::{self, Flavour, Mode};
use crate::geodesy::{deg_to_e7, LatLonAlt, LocalFrame};
use crate::mavlink::dialect::{self, MavCmd, MavResult, MavSeverity};
use crate::mavlink::items::{self, MissionItem};
use crate::mavlink::server::{MissionServer, ServerConfig, ServerEvent};
use crate::mavlink::{Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT};

/// Everything that makes one simulated vehicle.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub system_id: u8,
    pub home: LatLonAlt,
    /// The autopilot's own cruise (and climb) speed, m/s, flown until a DO_CHANGE_SPEED;
    /// `None` = the flavour's default (10 m/s; PX4 5 m/s).
    pub speed_m_s: Option<f64>,
    /// Simulated seconds per real second.
    pub speedup: f64,
    pub flavour: Flavour,
    /// ArduPilot: simulated time until the GPS reports a position (zero latitude/longitude
    /// before).
    pub gps_ready_after: Duration,
    /// ArduPilot: simulated time during which uploads get NO_SPACE (the real one refused them
    /// until its first valid position: 2 s).
    pub uploads_refused_for: Duration,
    /// PX4: simulated time before which no GLOBAL_POSITION_INT is sent at all.
    pub position_after: Duration,
    /// Simulated time during which arming is refused; `None` = the flavour's default (none for
    /// the generic flavour, 4.8 s for ArduPilot, `position_after` + 2 s for PX4).
    pub arm_after: Option<Duration>,
    /// Distance at which a waypoint counts as reached, m.
    pub acceptance_radius_m: f64,
    /// ArduCopter's GCS failsafe (FS_GCS_ENABLE, FS_GCS_TIMEOUT, SYSID_MYGCS); off by default,
    /// as on ArduCopter since 4.0, whatever the flavour.
    pub gcs_failsafe: GcsFailsafe,
    /// ArduPilot: the FENCE_* parameters (ArduCopter's defaults).
    pub fence: crate::sim::fence::FenceParams,
    /// The MAVLink channel of the vehicle's link: the link id of its signed frames; channel 0
    /// (SITL's serial0, the default) takes unsigned frames even while signing is on.
    pub mavlink_channel: u8,
    /// A signing key stored before boot (signing on from the start), as SETUP_SIGNING would
    /// leave it; `None` = signing off until a SETUP_SIGNING.
    pub signing_key: Option<crate::mavlink::signing::SigningKey>,
}

impl SimConfig {
    /// A generic vehicle in real time with 1 m acceptance; the flavour's delays are the
    /// observed ones (ArduPilot GPS after 2 s, PX4 position after 30 s).
    pub fn new(system_id: u8, home: LatLonAlt) -> Self {
        Self {
            system_id,
            home,
            speed_m_s: None,
            speedup: 1.0,
            flavour: Flavour::Generic,
            gps_ready_after: flavour::ARDUPILOT_GPS_READY,
            uploads_refused_for: flavour::ARDUPILOT_GPS_READY,
            position_after: Duration::from_secs(30),
            arm_after: None,
            acceptance_radius_m: 1.0,
            gcs_failsafe: GcsFailsafe::default(),
            fence: Default::default(),
            mavlink_channel: 0,
            signing_key: None,
        }
    }

    pub fn cruise_m_s(&self) -> f64 {
        self.speed_m_s
            .unwrap_or_else(|| self.flavour.default_cruise_m_s())
    }

    pub fn arm_after(&self) -> Duration {
        self.arm_after
            .unwrap_or_else(|| self.flavour.default_arm_after(self.position_after))
    }
}

/// What the vehicle is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Activity {
    Idle,
    /// Flying the mission item at `seq`, `item` as it was stored when the vehicle began it: a
    /// mission replaced meanwhile changes the next items, not this one (ArduPilot keeps its
    /// active command in memory: "replacing the current active command will have no effect
    /// until the command is restarted", `AP_Mission::replace_cmd`); `hold_until` is the
    /// simulated time a wait ends.
    Mission {
        seq: u16,
        item: MissionItem,
        hold_until: Option<f64>,
    },
    ClimbTo(f64),
    /// Flying home then landing.
    ReturnHome,
    Landing,
}

pub struct SimVehicle {
    cfg: SimConfig,
    me: Endpoint,
    frame: LocalFrame,
    last_update: Instant,
    /// Simulated seconds since boot.
    sim_time: f64,
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    armed: bool,
    /// Simulated time of arming, while the vehicle has not left the ground since (PX4 disarms).
    armed_on_ground_at: Option<f64>,
    mode: Mode,
    activity: Activity,
    current_seq: u16,
    /// ArduPilot: where MISSION_START(0, 0) resumes: the last item the mission was pointed at
    /// (flown, interrupted or set by DO_SET_MISSION_CURRENT), whatever mission is stored now;
    /// cleared when a mission completes. This is why a new mission must be pointed at its
    /// first item before a start in flight.
    resume_seq: Option<u16>,
    cruise_m_s: f64,
    /// PX4: the stored mission passes its checks (first position within 900 m).
    mission_valid: bool,
    server: MissionServer,
    position_interval: Option<Duration>,
    next_heartbeat: Instant,
    next_position: Instant,
    next_mission_current: Instant,
    /// PX4 repeats the last reached item about every second.
    last_reached: Option<(u16, Instant)>,
    queue: VecDeque<Msg>,
    /// Id of the last chunked STATUSTEXT.
    status_id: u16,
    /// Mission seqs reached, in order (for tests and logs).
    reached: Vec<u16>,
    /// Each item reached, as flown (command, latitude, longitude in degE7), in order: the
    /// vehicle's own record, whatever missions it was given since.
    flown: Vec<(u16, i32, i32)>,
    /// When a HEARTBEAT of SYSID_MYGCS was last heard (`None`: never).
    gcs_seen: Option<Instant>,
    /// The GCS failsafe has triggered and not cleared.
    in_gcs_failsafe: bool,
    fence: fence::FenceState,
    boot_texts: protocol::BootTexts,
}

/// Real-time period of HEARTBEAT and MISSION_CURRENT (and PX4's repeated reached item).
const ONE_HZ: Duration = Duration::from_secs(1);
/// Default position stream period (5 Hz).
const POSITION_PERIOD: Duration = Duration::from_millis(200);
/// Largest simulated step between updates (keeps waypoint capture exact at high speed-up).
const MAX_STEP_S: f64 = 0.05;
/// Heights below this are on the ground, m.
const GROUND_M: f64 = 0.5;

impl SimVehicle {
    pub fn new(cfg: SimConfig, now: Instant) -> Self {
        let me = Endpoint::new(cfg.system_id, COMP_AUTOPILOT);
        let flavour = cfg.flavour;
        let mut server = MissionServer::with_rules(
            ServerConfig {
                me,
                retry: RetryConfig::GROUND_STATION,
                requests: flavour.requests(),
                home_slot: flavour.home_slot(),
                confirm_uploads: false,
                per_sender: false,
                max_items: u16::MAX,
            },
            flavour.server_rules(),
        );
        if flavour == Flavour::ArduPilot {
            // A mission upload before the first valid position got NO_SPACE.
            server.refuse_uploads_until(now + real(cfg.uploads_refused_for, cfg.speedup));
        }
        Self {
            frame: LocalFrame::new(cfg.home),
            me,
            last_update: now,
            sim_time: 0.0,
            pos: Vector3::zeros(),
            vel: Vector3::zeros(),
            armed: false,
            armed_on_ground_at: None,
            mode: flavour.boot_mode(),
            activity: Activity::Idle,
            current_seq: 0,
            resume_seq: None,
            cruise_m_s: cfg.cruise_m_s(),
            mission_valid: false,
            server,
            position_interval: flavour
                .streams_position_unasked()
                .then_some(POSITION_PERIOD),
            next_heartbeat: now,
            next_position: now,
            next_mission_current: now,
            last_reached: None,
            queue: VecDeque::new(),
            status_id: 0,
            reached: Vec::new(),
            flown: Vec::new(),
            gcs_seen: None,
            in_gcs_failsafe: false,
            fence: Default::default(),
            boot_texts: Default::default(),
            cfg,
        }
    }

    pub fn system_id(&self) -> u8 {
        self.cfg.system_id
    }

    /// Position in the frame around home (east, north, up), metres.
    pub fn position_enu(&self) -> Vector3<f64> {
        self.pos
    }

    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// HEARTBEAT.custom_mode in the flavour's encoding.
    pub fn mode(&self) -> u32 {
        self.cfg.flavour.custom_mode(self.mode)
    }

    /// The speed the vehicle flies now, m/s.
    pub fn cruise_m_s(&self) -> f64 {
        self.cruise_m_s
    }

    /// Mission seqs reached so far, in order.
    pub fn reached(&self) -> &[u16] {
        &self.reached
    }

    /// Every item reached so far as flown: (command, degE7 latitude, longitude), in order.
    pub fn flown(&self) -> &[(u16, i32, i32)] {
        &self.flown
    }

    /// The GCS failsafe has triggered and not cleared yet.
    pub fn in_gcs_failsafe(&self) -> bool {
        self.in_gcs_failsafe
    }

    pub fn mission(&self) -> &[MissionItem] {
        self.server.items(MissionKind::Mission)
    }

    pub fn fence(&self) -> &[MissionItem] {
        self.server.items(MissionKind::Fence)
    }

    /// From now until `until` every upload is refused with NO_SPACE (a vehicle that stops
    /// taking missions).
    pub fn refuse_uploads_until(&mut self, until: Instant) {
        self.server.refuse_uploads_until(until);
    }

    /// The stored plan of a kind, to corrupt it in tests of read-back checks.
    #[cfg(test)]
    pub(crate) fn stored_mut(&mut self, kind: MissionKind) -> Option<&mut Vec<MissionItem>> {
        self.server.items_mut(kind)
    }

    pub fn poll_transmit(&mut self) -> Option<Msg> {
        self.queue
            .pop_front()
            .or_else(|| self.server.poll_transmit())
    }

    /// The next time `handle_timeout` must run.
    pub fn poll_timeout(&self) -> Instant {
        let mut t = self.next_heartbeat.min(self.next_mission_current);
        if self.position_interval.is_some() {
            t = t.min(self.next_position);
        }
        if self.activity != Activity::Idle || self.armed_on_ground_at.is_some() {
            t = t.min(self.last_update + Duration::from_millis(20));
        }
        if let Some((_, at)) = self.last_reached {
            t = t.min(at);
        }
        for d in [self.server.poll_timeout(), self.fence_deadline()] {
            t = d.map_or(t, |d| t.min(d));
        }
        if let Some(at) = self.gcs_failsafe_due() {
            t = t.min(at);
        }
        t
    }

    fn since_boot(&self) -> Duration {
        Duration::from_secs_f64(self.sim_time)
    }

    fn flavour(&self) -> Flavour {
        self.cfg.flavour
    }

    /// ArduPilot reports zero latitude/longitude until its GPS is ready.
    /// Whether the vehicle knows GPS time (ArduPilot: once its GPS is ready; the others report
    /// a position from boot, or not at all, and have no GPS time of their own until then).
    pub fn has_gps_time(&self) -> bool {
        self.gps_ready()
    }

    fn gps_ready(&self) -> bool {
        self.flavour() != Flavour::ArduPilot || self.since_boot() >= self.cfg.gps_ready_after
    }

    /// PX4 sends no position at all until its estimator has settled.
    fn position_known(&self) -> bool {
        self.flavour() != Flavour::Px4 || self.since_boot() >= self.cfg.position_after
    }

    fn on_ground(&self) -> bool {
        self.pos.z < GROUND_M
    }

    /// A message as if it came in a MAVLink 2 frame.
    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        self.handle_frame(from, msg, crate::mavlink::MavlinkVersion::V2, now);
    }

    // MISSION_SET_CURRENT is superseded by a command but ground stations still send it.
    #[allow(deprecated)]
    fn on_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        match msg {
            Msg::COMMAND_LONG(c) if self.me.accepts(c.target_system, c.target_component) => {
                self.on_command(from, c, now)
            }
            Msg::MISSION_SET_CURRENT(s) if self.me.accepts(s.target_system, s.target_component) => {
                self.mission_set_current(s.seq);
            }
            _ => {}
        }
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        self.update(now);
        self.check_gcs_failsafe(now);
        self.server.handle_timeout(now);
        self.after_server(now);
        self.fence_timeout(now);
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + ONE_HZ;
            self.queue.push_back(self.heartbeat());
            self.once_a_second();
        }
        if let Some(period) = self.position_interval {
            if now >= self.next_position && self.position_known() {
                self.next_position = now + period;
                self.queue.push_back(self.global_position());
            }
        }
        if now >= self.next_mission_current {
            self.next_mission_current = now + ONE_HZ;
            self.queue.push_back(self.mission_current());
        }
        if let Some((seq, at)) = self.last_reached {
            if now >= at {
                self.last_reached = Some((seq, now + ONE_HZ));
                self.queue.push_back(Msg::MISSION_ITEM_REACHED(
                    dialect::MISSION_ITEM_REACHED_DATA { seq },
                ));
            }
        }
    }

    /// Reacts to completed uploads (stored in the flavour's form by the server's rules) and
    /// sends the server's texts.
    fn after_server(&mut self, now: Instant) {
        while let Some(ev) = self.server.poll_event() {
            match ev {
                ServerEvent::PlanReplaced {
                    kind: MissionKind::Mission,
                    ..
                } => self.on_new_mission(now),
                ServerEvent::PlanReplaced {
                    kind: MissionKind::Fence,
                    ..
                }
                | ServerEvent::Cleared {
                    kind: MissionKind::Fence,
                } => self.fence_changed(),
                ServerEvent::Text { severity, text } => self.status_text(severity, &text),
                _ => {}
            }
        }
    }

    fn on_new_mission(&mut self, _now: Instant) {
        if self.flavour() != Flavour::Px4 {
            return;
        }
        // PX4 points a new mission at its first item, checks it and forgets the old progress.
        self.last_reached = None;
        self.current_seq = 0;
        self.server
            .report_current(Some((MissionKind::Mission, self.current_seq)));
        self.mission_valid = self.check_px4_mission();
        if self.mode == Mode::Mission && self.activity != Activity::Idle {
            self.fly_item(0);
        }
    }

    /// PX4's feasibility check: the first position of the mission within 900 m of the vehicle.
    fn check_px4_mission(&mut self) -> bool {
        let Some(first) = flavour::first_position(self.mission()).copied() else {
            return false;
        };
        if !self.position_known() {
            return false;
        }
        let here = self
            .frame
            .to_geodetic(Vector3::new(self.pos.x, self.pos.y, 0.0));
        let d = flavour::great_circle_m(
            (here.lat_deg, here.lon_deg),
            (f64::from(first.x) / 1e7, f64::from(first.y) / 1e7),
        );
        if d > flavour::PX4_FIRST_WAYPOINT_MAX_M {
            self.status_text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!(
                    "First waypoint too far away: {}m, {} max",
                    d.round(),
                    flavour::PX4_FIRST_WAYPOINT_MAX_M
                ),
            );
            return false;
        }
        true
    }

    fn heartbeat(&self) -> Msg {
        let mut base = dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base |= dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
            custom_mode: self.mode(),
            mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
            autopilot: self.flavour().autopilot(),
            base_mode: base,
            system_status: if self.armed {
                dialect::MavState::MAV_STATE_ACTIVE
            } else {
                dialect::MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    fn global_position(&self) -> Msg {
        let (lat, lon) = if self.gps_ready() {
            let g = self
                .frame
                .to_geodetic(Vector3::new(self.pos.x, self.pos.y, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        } else {
            (0, 0)
        };
        let hdg = if self.vel.norm() > 0.1 {
            (self.vel.x.atan2(self.vel.y).to_degrees().rem_euclid(360.0) * 100.0) as u16
        } else {
            u16::MAX
        };
        Msg::GLOBAL_POSITION_INT(dialect::GLOBAL_POSITION_INT_DATA {
            time_boot_ms: (self.sim_time * 1000.0) as u32,
            lat,
            lon,
            alt: ((self.cfg.home.alt_m + self.pos.z) * 1000.0) as i32,
            relative_alt: (self.pos.z * 1000.0) as i32,
            // MAVLink velocities are north, east, down in cm/s.
            vx: (self.vel.y * 100.0) as i16,
            vy: (self.vel.x * 100.0) as i16,
            vz: (-self.vel.z * 100.0) as i16,
            hdg,
        })
    }

    fn mission_current(&self) -> Msg {
        let total = self.mission().len() as u16;
        let state = if self.mission().is_empty() {
            dialect::MissionState::MISSION_STATE_NO_MISSION
        } else if matches!(self.activity, Activity::Mission { .. }) {
            dialect::MissionState::MISSION_STATE_ACTIVE
        } else if self.current_seq >= total {
            dialect::MissionState::MISSION_STATE_COMPLETE
        } else {
            dialect::MissionState::MISSION_STATE_NOT_STARTED
        };
        let (mission_id, fence_id, rally_points_id) = self.plan_ids();
        Msg::MISSION_CURRENT(dialect::MISSION_CURRENT_DATA {
            seq: self.current_seq,
            total,
            mission_state: state,
            mission_mode: u8::from(self.mode == Mode::Mission),
            mission_id,
            fence_id,
            rally_points_id,
        })
    }

    /// Seconds since boot in simulated time.
    pub fn sim_time(&self) -> f64 {
        self.sim_time
    }
}

/// MAV_CMD_NAV_LAST: commands up to this id are navigation commands (ArduPilot's `is_nav_cmd`).
const MAV_CMD_NAV_LAST: u16 = 95;

fn real(sim: Duration, speedup: f64) -> Duration {
    Duration::from_secs_f64(sim.as_secs_f64() / speedup.max(1e-9))
}

mod commands;
mod failsafe;
mod fence;
mod flight;
mod protocol;

#[cfg(test)]
mod tests;
