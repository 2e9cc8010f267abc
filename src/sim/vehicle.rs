//! A simulated multicopter as a sans-IO state machine: HEARTBEAT at 1 Hz, GLOBAL_POSITION_INT
//! at 5 Hz, MISSION_CURRENT at 1 Hz; a mission server for MISSION and FENCE; COMMAND_LONG for
//! mode, arm, takeoff, mission start, set-current and message intervals, each answered with
//! COMMAND_ACK; and flight of the uploaded mission at its speed, reporting
//! MISSION_ITEM_REACHED. Simulated time runs `speedup` times faster than `now`; message rates
//! stay in real time.
//!
//! With `ardupilot` it behaves like the ArduCopter SITL observed on the wire (see the
//! research notes): no position stream until asked with SET_MESSAGE_INTERVAL, zero
//! latitude/longitude until the GPS is ready, uploads refused with NO_SPACE just after boot,
//! arming refused until a position estimate exists, items requested with MISSION_REQUEST,
//! seq 0 reserved for home, and no AUTO start from the ground without a takeoff item.
//! Flight modes use ArduCopter's numbers (AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9) in both
//! flavours.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use crate::geodesy::{deg_to_e7, LatLonAlt, LocalFrame};
use crate::mavlink::dialect::{self, MavCmd, MavResult};
use crate::mavlink::items::{self, MissionItem};
use crate::mavlink::server::{MissionServer, ServerConfig};
use crate::mavlink::{Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT};

pub const MODE_AUTO: u32 = 3;
pub const MODE_GUIDED: u32 = 4;
pub const MODE_LOITER: u32 = 5;
pub const MODE_RTL: u32 = 6;
pub const MODE_LAND: u32 = 9;

/// Everything that makes one simulated vehicle.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub system_id: u8,
    pub home: LatLonAlt,
    /// Cruise and climb speed, m/s.
    pub speed_m_s: f64,
    /// Simulated seconds per real second.
    pub speedup: f64,
    pub ardupilot: bool,
    /// ArduPilot flavour: simulated time until the GPS reports a position.
    pub gps_ready_after: Duration,
    /// ArduPilot flavour: simulated time during which uploads get NO_SPACE.
    pub uploads_refused_for: Duration,
    /// ArduPilot flavour: simulated time during which arming is refused.
    pub arming_refused_for: Duration,
    /// Distance at which a waypoint counts as reached, m.
    pub acceptance_radius_m: f64,
}

impl SimConfig {
    /// Defaults: 10 m/s, real time, 1 m acceptance; ArduPilot delays as observed (GPS after
    /// 2 s, uploads refused for 1 s, arming refused for 3 s) when the flavour is on.
    pub fn new(system_id: u8, home: LatLonAlt) -> Self {
        Self {
            system_id,
            home,
            speed_m_s: 10.0,
            speedup: 1.0,
            ardupilot: false,
            gps_ready_after: Duration::from_secs(2),
            uploads_refused_for: Duration::from_secs(1),
            arming_refused_for: Duration::from_secs(3),
            acceptance_radius_m: 1.0,
        }
    }
}

/// What the vehicle is doing with its mission.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Activity {
    Idle,
    /// Flying the mission item at `seq`; `hold_until` is the simulated time a wait ends.
    Mission {
        seq: u16,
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
    boot: Instant,
    last_update: Instant,
    /// Simulated seconds since boot.
    sim_time: f64,
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    armed: bool,
    mode: u32,
    activity: Activity,
    current_seq: u16,
    server: MissionServer,
    position_interval: Option<Duration>,
    next_heartbeat: Instant,
    next_position: Instant,
    next_mission_current: Instant,
    queue: VecDeque<Msg>,
    /// Mission seqs reached, in order (for tests and logs).
    reached: Vec<u16>,
}

/// Real-time period of HEARTBEAT and MISSION_CURRENT.
const ONE_HZ: Duration = Duration::from_secs(1);
/// Default position stream period (5 Hz).
const POSITION_PERIOD: Duration = Duration::from_millis(200);
/// Largest simulated step between updates (keeps waypoint capture exact at high speed-up).
const MAX_STEP_S: f64 = 0.05;

impl SimVehicle {
    pub fn new(cfg: SimConfig, now: Instant) -> Self {
        let me = Endpoint::new(cfg.system_id, COMP_AUTOPILOT);
        let mut server = MissionServer::new(ServerConfig {
            me,
            retry: RetryConfig::GROUND_STATION,
            legacy_requests: cfg.ardupilot,
            home_slot: cfg.ardupilot,
        });
        if cfg.ardupilot {
            server.refuse_uploads_until(now + real(cfg.uploads_refused_for, cfg.speedup));
        }
        Self {
            frame: LocalFrame::new(cfg.home),
            me,
            boot: now,
            last_update: now,
            sim_time: 0.0,
            pos: Vector3::zeros(),
            vel: Vector3::zeros(),
            armed: false,
            mode: if cfg.ardupilot { 0 } else { MODE_LOITER },
            activity: Activity::Idle,
            current_seq: 0,
            server,
            position_interval: (!cfg.ardupilot).then_some(POSITION_PERIOD),
            next_heartbeat: now,
            next_position: now,
            next_mission_current: now,
            queue: VecDeque::new(),
            reached: Vec::new(),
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

    pub fn mode(&self) -> u32 {
        self.mode
    }

    /// Mission seqs reached so far, in order.
    pub fn reached(&self) -> &[u16] {
        &self.reached
    }

    pub fn mission(&self) -> &[MissionItem] {
        self.server.items(MissionKind::Mission)
    }

    pub fn fence(&self) -> &[MissionItem] {
        self.server.items(MissionKind::Fence)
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
        if self.is_moving() {
            t = t.min(self.last_update + Duration::from_millis(20));
        }
        if let Some(s) = self.server.poll_timeout() {
            t = t.min(s);
        }
        t
    }

    fn is_moving(&self) -> bool {
        self.activity != Activity::Idle
    }

    fn gps_ready(&self) -> bool {
        !self.cfg.ardupilot || self.sim_time >= self.cfg.gps_ready_after.as_secs_f64()
    }

    // MISSION_SET_CURRENT is superseded by a command but ground stations still send it.
    #[allow(deprecated)]
    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        self.update(now);
        self.server.handle_message(from, msg, now);
        match msg {
            Msg::COMMAND_LONG(c) if self.me.accepts(c.target_system, c.target_component) => {
                self.on_command(from, c)
            }
            Msg::MISSION_SET_CURRENT(s) if self.me.accepts(s.target_system, s.target_component) => {
                self.set_current(s.seq);
            }
            _ => {}
        }
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        self.update(now);
        self.server.handle_timeout(now);
        while self.server.poll_event().is_some() {}
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + ONE_HZ;
            self.queue.push_back(self.heartbeat());
        }
        if let Some(period) = self.position_interval {
            if now >= self.next_position {
                self.next_position = now + period;
                self.queue.push_back(self.global_position());
            }
        }
        if now >= self.next_mission_current {
            self.next_mission_current = now + ONE_HZ;
            self.queue.push_back(self.mission_current());
        }
    }

    fn on_command(&mut self, from: Endpoint, c: &dialect::COMMAND_LONG_DATA) {
        let result = match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm(c.param1 > 0.5),
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(c.param2 as u32),
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if self.armed && self.mode == MODE_GUIDED {
                    self.activity = Activity::ClimbTo(f64::from(c.param7).max(1.0));
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_MISSION_START => self.start_mission(c.param1 as u16),
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                self.set_current(c.param1 as u16);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                if c.param1 as u32 == 33 {
                    self.position_interval =
                        (c.param2 > 0.0).then(|| Duration::from_micros(c.param2 as u64));
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_UNSUPPORTED
                }
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(MODE_RTL),
            MavCmd::MAV_CMD_NAV_LAND => self.set_mode(MODE_LAND),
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

    fn arm(&mut self, arm: bool) -> MavResult {
        if !arm {
            self.armed = false;
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if self.cfg.ardupilot && self.sim_time < self.cfg.arming_refused_for.as_secs_f64() {
            self.status_text("PreArm: Need Position Estimate");
            return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
        }
        if self.cfg.ardupilot && self.mode == MODE_AUTO {
            self.status_text("Arm: Mode not armable");
            return MavResult::MAV_RESULT_DENIED;
        }
        self.armed = true;
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn set_mode(&mut self, mode: u32) -> MavResult {
        match mode {
            MODE_AUTO => self.start_mission(0),
            MODE_GUIDED | MODE_LOITER => {
                self.mode = mode;
                if matches!(
                    self.activity,
                    Activity::Mission { .. } | Activity::ReturnHome
                ) {
                    self.activity = Activity::Idle;
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MODE_RTL => {
                self.mode = mode;
                self.activity = Activity::ReturnHome;
                MavResult::MAV_RESULT_ACCEPTED
            }
            MODE_LAND => {
                self.mode = mode;
                self.activity = Activity::Landing;
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// The first seq a mission starts at: 1 with ArduPilot's home slot, else 0.
    fn first_seq(&self) -> u16 {
        u16::from(self.cfg.ardupilot)
    }

    fn start_mission(&mut self, from_seq: u16) -> MavResult {
        let n = self.mission().len() as u16;
        let start = if from_seq == 0 {
            self.first_seq()
        } else {
            from_seq
        };
        if start >= n {
            return MavResult::MAV_RESULT_DENIED;
        }
        if self.cfg.ardupilot {
            if !self.armed {
                return MavResult::MAV_RESULT_DENIED;
            }
            let on_ground = self.pos.z < 0.5;
            let takeoff_first = self
                .mission()
                .get(usize::from(start))
                .is_some_and(|it| it.command == items::CMD_NAV_TAKEOFF);
            if on_ground && !takeoff_first {
                self.status_text("Auto: Missing Takeoff Cmd");
                return MavResult::MAV_RESULT_DENIED;
            }
        }
        self.mode = MODE_AUTO;
        self.set_current(start);
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn set_current(&mut self, seq: u16) {
        self.current_seq = seq;
        if self.mode == MODE_AUTO && usize::from(seq) < self.mission().len() {
            self.activity = Activity::Mission {
                seq,
                hold_until: None,
            };
        }
        self.queue.push_back(self.mission_current());
    }

    fn status_text(&mut self, text: &str) {
        let mut bytes = [0u8; 50];
        for (b, c) in bytes.iter_mut().zip(text.bytes()) {
            *b = c;
        }
        self.queue
            .push_back(Msg::STATUSTEXT(dialect::STATUSTEXT_DATA {
                severity: dialect::MavSeverity::MAV_SEVERITY_WARNING,
                text: bytes.into(),
                id: 0,
                chunk_seq: 0,
            }));
    }

    /// Advances the simulation to `now` in bounded steps.
    fn update(&mut self, now: Instant) {
        if now <= self.last_update {
            return;
        }
        let mut remaining = (now - self.last_update).as_secs_f64() * self.cfg.speedup;
        self.last_update = now;
        while remaining > 0.0 {
            let dt = remaining.min(MAX_STEP_S);
            remaining -= dt;
            self.sim_time += dt;
            self.step(dt);
        }
        if self.cfg.ardupilot && self.gps_ready() {
            let home = self.cfg.home;
            self.server.set_home(
                deg_to_e7(home.lat_deg),
                deg_to_e7(home.lon_deg),
                home.alt_m as f32,
            );
        }
    }

    fn step(&mut self, dt: f64) {
        self.vel = Vector3::zeros();
        match self.activity {
            Activity::Idle => {}
            Activity::ClimbTo(z) => {
                if self.fly_towards(Vector3::new(self.pos.x, self.pos.y, z), dt) {
                    self.activity = Activity::Idle;
                }
            }
            Activity::ReturnHome => {
                let above_home = Vector3::new(0.0, 0.0, self.pos.z);
                if self.fly_towards(above_home, dt) {
                    self.activity = Activity::Landing;
                }
            }
            Activity::Landing => {
                if self.fly_towards(Vector3::new(self.pos.x, self.pos.y, 0.0), dt) {
                    self.activity = Activity::Idle;
                    self.armed = false;
                }
            }
            Activity::Mission { seq, hold_until } => self.step_mission(seq, hold_until, dt),
        }
    }

    fn step_mission(&mut self, seq: u16, hold_until: Option<f64>, dt: f64) {
        if !self.armed {
            self.activity = Activity::Idle;
            return;
        }
        let Some(item) = self.mission().get(usize::from(seq)).copied() else {
            self.activity = Activity::Idle;
            return;
        };
        let target = self.item_position(&item);
        let done = match item.command {
            items::CMD_NAV_TAKEOFF => {
                self.fly_towards(Vector3::new(self.pos.x, self.pos.y, f64::from(item.z)), dt)
            }
            items::CMD_NAV_WAYPOINT => self.fly_towards(target, dt),
            items::CMD_NAV_LOITER_TIME | items::CMD_NAV_DELAY => {
                let arrived = item.command == items::CMD_NAV_DELAY || self.fly_towards(target, dt);
                match (arrived, hold_until) {
                    (false, _) => false,
                    (true, None) => {
                        let until = self.sim_time + f64::from(item.param1.max(0.0));
                        self.activity = Activity::Mission {
                            seq,
                            hold_until: Some(until),
                        };
                        false
                    }
                    (true, Some(until)) => self.sim_time >= until,
                }
            }
            items::CMD_NAV_RETURN_TO_LAUNCH => {
                self.mark_reached(seq);
                self.mode = MODE_RTL;
                self.activity = Activity::ReturnHome;
                return;
            }
            items::CMD_NAV_LAND => {
                self.mark_reached(seq);
                self.mode = MODE_LAND;
                self.activity = Activity::Landing;
                return;
            }
            items::CMD_NAV_LOITER_UNLIM => {
                if self.fly_towards(target, dt) {
                    self.mark_reached(seq);
                    self.mode = MODE_LOITER;
                    self.activity = Activity::Idle;
                }
                return;
            }
            // Non-navigation items (DO_*) complete at once.
            _ => true,
        };
        if done {
            self.mark_reached(seq);
            let next = seq + 1;
            self.current_seq = next;
            self.queue.push_back(self.mission_current());
            self.activity = if usize::from(next) < self.mission().len() {
                Activity::Mission {
                    seq: next,
                    hold_until: None,
                }
            } else {
                Activity::Idle
            };
        }
    }

    fn mark_reached(&mut self, seq: u16) {
        self.reached.push(seq);
        self.queue.push_back(Msg::MISSION_ITEM_REACHED(
            dialect::MISSION_ITEM_REACHED_DATA { seq },
        ));
    }

    /// Where an item is, in our frame; items without a position (0, 0) stay where we are.
    fn item_position(&self, item: &MissionItem) -> Vector3<f64> {
        if item.x == 0 && item.y == 0 {
            return Vector3::new(self.pos.x, self.pos.y, f64::from(item.z));
        }
        let lla = LatLonAlt::new(
            f64::from(item.x) / 1e7,
            f64::from(item.y) / 1e7,
            self.cfg.home.alt_m,
        );
        let mut p = self.frame.to_enu(lla);
        p.z = f64::from(item.z);
        p
    }

    /// Moves at most speed * dt towards `target`; true once within the acceptance radius.
    fn fly_towards(&mut self, target: Vector3<f64>, dt: f64) -> bool {
        let d = target - self.pos;
        let dist = d.norm();
        let step = self.cfg.speed_m_s * dt;
        if dist <= step {
            self.pos = target;
        } else {
            self.pos += d * (step / dist);
            self.vel = d * (self.cfg.speed_m_s / dist);
        }
        (target - self.pos).norm() <= self.cfg.acceptance_radius_m
    }

    fn heartbeat(&self) -> Msg {
        let mut base = dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base |= dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
            custom_mode: self.mode,
            mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
            autopilot: if self.cfg.ardupilot {
                dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
            } else {
                dialect::MavAutopilot::MAV_AUTOPILOT_GENERIC
            },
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
        Msg::MISSION_CURRENT(dialect::MISSION_CURRENT_DATA {
            seq: self.current_seq,
            total,
            mission_state: state,
            mission_mode: u8::from(self.mode == MODE_AUTO),
            mission_id: 0,
            fence_id: 0,
            rally_points_id: 0,
        })
    }

    /// Seconds since boot in simulated time.
    pub fn sim_time(&self) -> f64 {
        self.sim_time
    }

    /// Real time since boot.
    pub fn uptime(&self, now: Instant) -> Duration {
        now - self.boot
    }
}

fn real(sim: Duration, speedup: f64) -> Duration {
    Duration::from_secs_f64(sim.as_secs_f64() / speedup.max(1e-9))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::items::{CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT};
    use crate::mavlink::transfer::{Transfer, Upload};

    const GCS: Endpoint = Endpoint::new(245, 190);
    const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

    fn command(cmd: MavCmd, p1: f32, p2: f32, p7: f32, sys: u8) -> Msg {
        Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: p7,
            command: cmd,
            target_system: sys,
            target_component: 1,
            confirmation: 0,
        })
    }

    /// Delivers everything between the vehicle and a transfer engine at `now`.
    fn exchange(v: &mut SimVehicle, t: &mut impl Transfer, now: Instant) {
        for _ in 0..1000 {
            let mut moved = false;
            while let Some(m) = t.poll_transmit() {
                v.handle_message(GCS, &m, now);
                moved = true;
            }
            while let Some(m) = v.poll_transmit() {
                t.handle_message(v.me, &m, now);
                moved = true;
            }
            if !moved {
                return;
            }
        }
    }

    fn acks(v: &mut SimVehicle) -> Vec<(MavCmd, MavResult)> {
        std::iter::from_fn(|| v.poll_transmit())
            .filter_map(|m| match m {
                Msg::COMMAND_ACK(a) => Some((a.command, a.result)),
                _ => None,
            })
            .collect()
    }

    fn mission(frame: &LocalFrame, home_slot: bool) -> Vec<MissionItem> {
        let at = |e: f64, n: f64| {
            let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        };
        let mut items = Vec::new();
        if home_slot {
            items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, 0, 0, 0.0));
        }
        items.push(MissionItem::global(
            items.len() as u16,
            CMD_NAV_TAKEOFF,
            0,
            0,
            20.0,
        ));
        let (a, b) = at(100.0, 0.0);
        items.push(MissionItem::global(
            items.len() as u16,
            CMD_NAV_WAYPOINT,
            a,
            b,
            20.0,
        ));
        let (a, b) = at(100.0, 100.0);
        items.push(MissionItem::global(
            items.len() as u16,
            CMD_NAV_WAYPOINT,
            a,
            b,
            20.0,
        ));
        items.push(MissionItem::global(
            items.len() as u16,
            CMD_NAV_RETURN_TO_LAUNCH,
            0,
            0,
            0.0,
        ));
        items
    }

    /// Runs the vehicle for `secs` of real time in 20 ms steps.
    fn fly(v: &mut SimVehicle, now: &mut Instant, secs: f64) -> Vec<Msg> {
        let mut out = Vec::new();
        let end = *now + Duration::from_secs_f64(secs);
        while *now < end {
            *now += Duration::from_millis(20);
            v.handle_timeout(*now);
            out.extend(std::iter::from_fn(|| v.poll_transmit()));
        }
        out
    }

    #[test]
    fn flies_an_uploaded_mission_and_reports_every_item() {
        let t0 = Instant::now();
        let mut cfg = SimConfig::new(5, HOME);
        cfg.speedup = 10.0;
        let mut v = SimVehicle::new(cfg, t0);
        let frame = LocalFrame::new(HOME);
        let mut up = Upload::new(
            GCS,
            v.me,
            MissionKind::Mission,
            mission(&frame, false),
            RetryConfig::GROUND_STATION,
            t0,
        );
        exchange(&mut v, &mut up, t0);
        assert!(matches!(up.outcome(), Some(Ok(_))));
        for (cmd, p1, p2) in [
            (MavCmd::MAV_CMD_DO_SET_MODE, 1.0, MODE_GUIDED as f32),
            (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
            (MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0),
        ] {
            v.handle_message(GCS, &command(cmd, p1, p2, 0.0, 5), t0);
            assert_eq!(acks(&mut v), vec![(cmd, MavResult::MAV_RESULT_ACCEPTED)]);
        }
        let mut now = t0;
        // About 20 + 100 + 100 + 141 + 20 m at 10 m/s, 10x faster: under 5 s of real time.
        let out = fly(&mut v, &mut now, 6.0);
        assert_eq!(v.reached(), &[0, 1, 2, 3]);
        let reached: Vec<u16> = out
            .iter()
            .filter_map(|m| match m {
                Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
                _ => None,
            })
            .collect();
        assert_eq!(reached, vec![0, 1, 2, 3]);
        assert!(
            v.position_enu().norm() < 1.5,
            "landed at home: {:?}",
            v.position_enu()
        );
        assert!(!v.is_armed(), "disarmed after landing");
        let positions = out
            .iter()
            .filter(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_)))
            .count();
        assert!(positions >= 25, "5 Hz position stream: {positions} in 6 s");
        assert!(
            out.iter()
                .filter(|m| matches!(m, Msg::HEARTBEAT(_)))
                .count()
                >= 5
        );
    }

    #[test]
    fn ardupilot_flavour_needs_asking_refuses_early_and_needs_a_takeoff_item() {
        let t0 = Instant::now();
        let mut cfg = SimConfig::new(6, HOME);
        cfg.ardupilot = true;
        let mut v = SimVehicle::new(cfg, t0);
        let mut now = t0;
        let out = fly(&mut v, &mut now, 0.5);
        assert!(
            !out.iter().any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_))),
            "no stream until asked"
        );
        v.handle_message(
            GCS,
            &command(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                33.0,
                200_000.0,
                0.0,
                6,
            ),
            now,
        );
        assert_eq!(
            acks(&mut v),
            vec![(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                MavResult::MAV_RESULT_ACCEPTED
            )]
        );
        let out = fly(&mut v, &mut now, 0.5);
        let zero = out
            .iter()
            .filter(|m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat == 0 && p.lon == 0))
            .count();
        assert!(zero >= 2, "zero position before the GPS is ready");
        // Upload at 1 s after boot is refused with NO_SPACE; arming is refused too.
        let frame = LocalFrame::new(HOME);
        let mut up = Upload::new(
            GCS,
            v.me,
            MissionKind::Mission,
            mission(&frame, true),
            RetryConfig::GROUND_STATION,
            t0 + Duration::from_millis(900),
        );
        exchange(&mut v, &mut up, t0 + Duration::from_millis(900));
        assert_eq!(up.outcome().unwrap().clone().unwrap_err().denial(), Some(4));
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 6),
            now,
        );
        assert_eq!(
            acks(&mut v),
            vec![(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            )]
        );
        let out = fly(&mut v, &mut now, 3.0);
        assert!(
            out.iter()
                .any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat != 0)),
            "GPS ready later"
        );
        // A mission without a takeoff item does not start from the ground.
        let mut no_takeoff = mission(&frame, true);
        no_takeoff.remove(1);
        for (i, it) in no_takeoff.iter_mut().enumerate() {
            it.seq = i as u16;
        }
        let mut up = Upload::new(
            GCS,
            v.me,
            MissionKind::Mission,
            no_takeoff,
            RetryConfig::GROUND_STATION,
            now,
        );
        exchange(&mut v, &mut up, now);
        assert!(matches!(up.outcome(), Some(Ok(_))));
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, MODE_GUIDED as f32, 0.0, 6),
            now,
        );
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 6),
            now,
        );
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0, 0.0, 6),
            now,
        );
        let results: Vec<MavResult> = acks(&mut v).into_iter().map(|(_, r)| r).collect();
        assert_eq!(
            results,
            vec![
                MavResult::MAV_RESULT_ACCEPTED,
                MavResult::MAV_RESULT_ACCEPTED,
                MavResult::MAV_RESULT_DENIED
            ]
        );
        // With the takeoff item it starts at seq 1 (seq 0 is home).
        let mut up = Upload::new(
            GCS,
            v.me,
            MissionKind::Mission,
            mission(&frame, true),
            RetryConfig::GROUND_STATION,
            now,
        );
        exchange(&mut v, &mut up, now);
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0, 0.0, 6),
            now,
        );
        assert_eq!(
            acks(&mut v),
            vec![(
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_ACCEPTED
            )]
        );
        fly(&mut v, &mut now, 2.0);
        assert_eq!(v.reached().first(), Some(&1));
    }

    #[test]
    fn commands_for_another_system_are_ignored() {
        let t0 = Instant::now();
        let mut v = SimVehicle::new(SimConfig::new(7, HOME), t0);
        v.handle_message(
            GCS,
            &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 8),
            t0,
        );
        assert!(acks(&mut v).is_empty());
        assert!(!v.is_armed());
    }
}
