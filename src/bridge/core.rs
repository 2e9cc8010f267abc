//! The bridge as one sans-IO state machine: fed every received frame and `now`, it discovers
//! the configured vehicles, requests their position streams, plans once they report positions
//! (or when the start-up wait ends), uploads each vehicle its own mission (and the fence),
//! starts the missions, tracks which targets were reached, and replans the unvisited targets
//! among the survivors when a vehicle goes silent. It returns the messages to send (addressed
//! by system id) and its next deadline; `bridge::run` does the I/O.
//!
//! Per vehicle the work is a small pipeline of steps, each a protocol engine with bounded
//! retries: position stream request, mission upload, fence upload, mode, arm, start (or set
//! current in flight). A refused upload or arm is retried with a growing back-off; a vehicle
//! that never succeeds is reported and the others go on.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::events::{Event, EventKind};
use super::mission::{self, BuiltMission, MissionSpec};
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::geometry::Point;
use crate::io::scenario_file::{Coordinates, Document};
use crate::mavlink::command::{CommandCall, CommandOutcome};
use crate::mavlink::dialect::{self, MavAutopilot, MavCmd, MavResult};
use crate::mavlink::fleet::{FleetEvent, FleetMonitor};
use crate::mavlink::items::{
    fence_items, fence_regions, FenceRegion, MissionItem, CMD_NAV_WAYPOINT,
};
use crate::mavlink::server::{MissionServer, ServerConfig, ServerEvent};
use crate::mavlink::transfer::{Download, Outcome, Transfer, Upload};
use crate::mavlink::{
    Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT, COMP_MISSIONPLANNER,
};
use crate::plan::{self, CostMethod, PlanOptions};
use crate::scenario::{
    BridgeSettings, Scenario, TimingConstraint, TimingFirst, Vehicle, Waypoint, Zone,
};

/// ArduCopter's GUIDED mode number, used with DO_SET_MODE before arming.
const MODE_GUIDED: f32 = 4.0;
/// Least clearance the bridge keeps from every zone, whatever `[planner] margin` says: corner
/// points on a zone's edge would otherwise land up to a centimetre inside it once rounded to
/// the 1e-7 degree integers of MISSION_ITEM_INT.
pub const MIN_CLEARANCE_M: f64 = 1.0;
/// GLOBAL_POSITION_INT interval requested from every vehicle (5 Hz).
const POSITION_INTERVAL_US: f32 = 200_000.0;

#[derive(Debug)]
enum Step {
    Idle,
    Upload {
        engine: Upload,
        kind: MissionKind,
        started: Instant,
    },
    /// Reading the plan back to compare it with what was uploaded.
    Verify {
        engine: Download,
        kind: MissionKind,
        started: Instant,
    },
    Command {
        call: CommandCall,
        stage: Stage,
    },
    /// Waiting before retrying `next`.
    Backoff {
        until: Instant,
        next: Box<Pending>,
    },
    Flying,
    Failed,
}

/// The protocol engine a step runs, driven the same way whatever it is.
impl Step {
    fn poll_timeout(&self) -> Option<Instant> {
        match self {
            Step::Upload { engine, .. } => engine.poll_timeout(),
            Step::Verify { engine, .. } => engine.poll_timeout(),
            Step::Command { call, .. } => call.poll_timeout(),
            Step::Backoff { until, .. } => Some(*until),
            Step::Idle | Step::Flying | Step::Failed => None,
        }
    }

    fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        match self {
            Step::Upload { engine, .. } => engine.handle_message(from, msg, now),
            Step::Verify { engine, .. } => engine.handle_message(from, msg, now),
            Step::Command { call, .. } => call.handle_message(from, msg),
            _ => {}
        }
    }

    fn handle_timeout(&mut self, now: Instant) {
        match self {
            Step::Upload { engine, .. } => engine.handle_timeout(now),
            Step::Verify { engine, .. } => engine.handle_timeout(now),
            Step::Command { call, .. } => call.handle_timeout(now),
            _ => {}
        }
    }

    fn poll_transmit(&mut self) -> Option<Msg> {
        match self {
            Step::Upload { engine, .. } => engine.poll_transmit(),
            Step::Verify { engine, .. } => engine.poll_transmit(),
            Step::Command { call, .. } => call.poll_transmit(),
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
enum Pending {
    Upload(MissionKind),
    Command(Stage),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Guided,
    Arm,
    SetCurrent,
    Start,
}

#[derive(Debug)]
struct VehicleState {
    id: String,
    system: u8,
    discovered: bool,
    alive: bool,
    autopilot: Option<MavAutopilot>,
    position: Option<LatLonAlt>,
    /// Last reported ground velocity (east, north, m/s).
    velocity: Point,
    airborne: bool,
    /// Where it was when first planned (its home), local frame.
    home: Option<Point>,
    stream: Option<CommandCall>,
    mission: Option<BuiltMission>,
    /// Target indices of its current mission, in order.
    assigned: Vec<usize>,
    step: Step,
    attempts: u32,
    /// Refused its mission or start too often: left out of plans until it is lost and returns.
    given_up: bool,
}

#[derive(Debug, Clone)]
struct Target {
    waypoint: Waypoint,
    visited: Option<(String, f64)>,
}

pub struct Bridge {
    me: Endpoint,
    doc: Document,
    settings: BridgeSettings,
    retry: RetryConfig,
    started: Instant,
    startup_until: Instant,
    planned: bool,
    frame: Option<LocalFrame>,
    fleet: FleetMonitor,
    vehicles: Vec<VehicleState>,
    targets: Vec<Target>,
    zones: Vec<Zone>,
    /// The zones as exclusion fence items, uploaded after each mission when configured.
    fence: Vec<MissionItem>,
    ignored: Vec<u8>,
    /// Answers operators' fence and mission uploads addressed to the bridge.
    server: MissionServer,
    /// Operator targets received so far (to number new ones).
    received_targets: usize,
    replan_due: Option<(String, Instant)>,
    out: VecDeque<(u8, Msg)>,
    events: VecDeque<Event>,
    done: bool,
}

impl Bridge {
    /// A bridge for a validated fleet document (it must have a `[bridge]` table).
    pub fn new(doc: Document, now: Instant) -> Option<Self> {
        let settings = doc.bridge.clone()?;
        let me = Endpoint::new(settings.system_id, COMP_MISSIONPLANNER);
        let retry = RetryConfig {
            step_timeout: Duration::from_secs_f64(settings.step_timeout_s),
            retries: settings.retries,
        };
        let vehicles = doc
            .vehicles
            .iter()
            .map(|v| VehicleState {
                id: v.id.clone(),
                system: v.system_id.unwrap_or(0),
                discovered: false,
                alive: false,
                autopilot: None,
                position: None,
                velocity: Point::new(0.0, 0.0),
                airborne: false,
                home: None,
                stream: None,
                mission: None,
                assigned: Vec::new(),
                step: Step::Idle,
                attempts: 0,
                given_up: false,
            })
            .collect();
        let targets = doc
            .waypoints
            .iter()
            .map(|w| Target {
                waypoint: w.clone(),
                visited: None,
            })
            .collect();
        Some(Self {
            me,
            retry,
            started: now,
            startup_until: now + Duration::from_secs_f64(settings.startup_timeout_s),
            planned: false,
            frame: doc.origin.map(LocalFrame::new),
            fleet: FleetMonitor::new(Duration::from_secs_f64(settings.heartbeat_timeout_s)),
            vehicles,
            targets,
            zones: doc.zones.clone(),
            fence: Vec::new(),
            ignored: Vec::new(),
            server: MissionServer::new(ServerConfig {
                me,
                retry,
                legacy_requests: false,
                home_slot: false,
            }),
            received_targets: 0,
            replan_due: None,
            out: VecDeque::new(),
            events: VecDeque::new(),
            done: false,
            settings,
            doc,
        })
    }

    pub fn identity(&self) -> Endpoint {
        self.me
    }

    /// Next message to send and the system it is for.
    pub fn poll_transmit(&mut self) -> Option<(u8, Msg)> {
        self.out.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// True once every target has been visited.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Targets visited so far: (target id, vehicle id, seconds after start).
    pub fn visited(&self) -> Vec<(String, String, f64)> {
        self.targets
            .iter()
            .filter_map(|t| {
                t.visited
                    .as_ref()
                    .map(|(v, at)| (t.waypoint.id.clone(), v.clone(), *at))
            })
            .collect()
    }

    /// The mission each vehicle currently holds (vehicle id, items).
    pub fn missions(&self) -> Vec<(String, Vec<MissionItem>)> {
        self.vehicles
            .iter()
            .filter_map(|v| v.mission.as_ref().map(|m| (v.id.clone(), m.items.clone())))
            .collect()
    }

    /// The link a system was last heard on.
    pub fn link_of(&self, system: u8) -> Option<usize> {
        self.fleet.get(system).map(|v| v.link)
    }

    pub fn frame(&self) -> Option<&LocalFrame> {
        self.frame.as_ref()
    }

    fn emit(&mut self, now: Instant, kind: EventKind) {
        self.events.push_back(Event {
            t: (now - self.started).as_secs_f64(),
            kind,
        });
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        let mut t: Vec<Instant> = Vec::new();
        if !self.planned {
            t.push(self.startup_until);
        }
        t.extend(self.fleet.poll_timeout());
        t.extend(self.replan_due.as_ref().map(|(_, at)| *at));
        t.extend(self.server.poll_timeout());
        for v in &self.vehicles {
            t.extend(v.stream.as_ref().and_then(|c| c.poll_timeout()));
            t.extend(v.step.poll_timeout());
        }
        t.into_iter().min()
    }

    pub fn handle_frame(
        &mut self,
        system: u8,
        component: u8,
        link: usize,
        msg: &Msg,
        now: Instant,
    ) {
        if let Some(ev) = self.fleet.on_frame(link, system, component, msg, now) {
            self.on_fleet_event(ev, msg, now);
        }
        let from = Endpoint::new(system, component);
        let Some(i) = self.vehicles.iter().position(|v| v.system == system) else {
            // Not a fleet vehicle: perhaps an operator's ground station talking to us.
            self.server.handle_message(from, msg, now);
            self.after_server(now);
            return;
        };
        match msg {
            Msg::GLOBAL_POSITION_INT(p) if p.lat != 0 || p.lon != 0 => {
                // Zero lat/lon means "no GPS yet" on ArduPilot: ignored.
                let v = &mut self.vehicles[i];
                v.position = Some(LatLonAlt::new(
                    e7_to_deg(p.lat),
                    e7_to_deg(p.lon),
                    f64::from(p.relative_alt) / 1000.0,
                ));
                v.airborne = p.relative_alt > 1000;
                // GLOBAL_POSITION_INT: vx north, vy east, cm/s.
                v.velocity = Point::new(f64::from(p.vy) / 100.0, f64::from(p.vx) / 100.0);
            }
            // Only for the mission we started: reports about an older mission's items must not
            // mark the new mission's targets.
            Msg::MISSION_ITEM_REACHED(r) if matches!(self.vehicles[i].step, Step::Flying) => {
                self.on_reached(i, r.seq, now)
            }
            // MISSION_CURRENT (1 Hz) backs up a lost MISSION_ITEM_REACHED: every target item
            // before the current one has been passed.
            Msg::MISSION_CURRENT(c)
                if matches!(self.vehicles[i].step, Step::Flying)
                    && self.vehicles[i]
                        .mission
                        .as_ref()
                        .is_some_and(|m| usize::from(c.total) == m.items.len()) =>
            {
                let passed: Vec<u16> = self.vehicles[i]
                    .mission
                    .iter()
                    .flat_map(|m| m.target_seqs.iter().map(|&(_, s)| s))
                    .filter(|&s| s < c.seq)
                    .collect();
                for s in passed {
                    self.on_reached(i, s, now);
                }
            }
            _ => {}
        }
        let v = &mut self.vehicles[i];
        if let Some(c) = v.stream.as_mut() {
            c.handle_message(from, msg);
        }
        v.step.handle_message(from, msg, now);
        self.advance(i, now);
        self.maybe_plan(now);
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        self.server.handle_timeout(now);
        self.after_server(now);
        for ev in self.fleet.check(now) {
            self.on_fleet_event(ev, &Msg::default_heartbeat(), now);
        }
        for i in 0..self.vehicles.len() {
            let v = &mut self.vehicles[i];
            if let Some(c) = v.stream.as_mut() {
                c.handle_timeout(now);
            }
            v.step.handle_timeout(now);
            self.advance(i, now);
        }
        if !self.planned && now >= self.startup_until {
            let missing: Vec<String> = self
                .vehicles
                .iter()
                .filter(|v| v.position.is_none())
                .map(|v| v.id.clone())
                .collect();
            for vehicle in missing {
                self.emit(now, EventKind::VehicleMissing { vehicle });
            }
            self.plan_now("startup", now);
        }
        if let Some((trigger, at)) = self.replan_due.clone() {
            if now >= at {
                self.replan_due = None;
                self.plan_now(&trigger, now);
            }
        }
        self.maybe_plan(now);
    }

    fn on_fleet_event(&mut self, ev: FleetEvent, msg: &Msg, now: Instant) {
        match ev {
            FleetEvent::Discovered { system, .. } => {
                let Some(i) = self.vehicles.iter().position(|v| v.system == system) else {
                    if !self.ignored.contains(&system) {
                        self.ignored.push(system);
                        self.emit(now, EventKind::VehicleIgnored { system });
                    }
                    return;
                };
                let autopilot = match msg {
                    Msg::HEARTBEAT(h) => Some(h.autopilot),
                    _ => None,
                };
                let me = self.me;
                let retry = self.retry;
                let v = &mut self.vehicles[i];
                v.discovered = true;
                v.alive = true;
                v.autopilot = autopilot;
                // ArduPilot streams nothing until asked.
                let target = Endpoint::new(system, COMP_AUTOPILOT);
                let params = [33.0, POSITION_INTERVAL_US, 0.0, 0.0, 0.0, 0.0, 0.0];
                v.stream = Some(CommandCall::new(
                    me,
                    target,
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    params,
                    retry,
                    now,
                ));
                let (vehicle, autopilot) = (
                    v.id.clone(),
                    format!(
                        "{:?}",
                        v.autopilot.unwrap_or(MavAutopilot::MAV_AUTOPILOT_GENERIC)
                    ),
                );
                self.emit(
                    now,
                    EventKind::VehicleDiscovered {
                        vehicle,
                        system,
                        autopilot,
                    },
                );
            }
            FleetEvent::Lost { system } => {
                let Some(i) = self.vehicles.iter().position(|v| v.system == system) else {
                    return;
                };
                self.vehicles[i].alive = false;
                self.vehicles[i].step = Step::Idle;
                let unvisited: Vec<String> = self.vehicles[i]
                    .assigned
                    .iter()
                    .filter(|&&t| self.targets[t].visited.is_none())
                    .map(|&t| self.targets[t].waypoint.id.clone())
                    .collect();
                let vehicle = self.vehicles[i].id.clone();
                self.emit(
                    now,
                    EventKind::VehicleLost {
                        vehicle: vehicle.clone(),
                        unvisited,
                    },
                );
                if self.planned && !self.done {
                    self.replan_due = Some((format!("vehicle_lost:{vehicle}"), now));
                }
            }
            FleetEvent::Returned { system } => {
                if let Some(i) = self.vehicles.iter().position(|v| v.system == system) {
                    // Re-admitted at the next replan; at once when some open target has no
                    // live vehicle (e.g. every vehicle seemed lost at the same time).
                    self.vehicles[i].alive = true;
                    self.vehicles[i].given_up = false;
                    let vehicle = self.vehicles[i].id.clone();
                    self.emit(
                        now,
                        EventKind::VehicleReturned {
                            vehicle: vehicle.clone(),
                        },
                    );
                    if self.planned && !self.done && self.replan_due.is_none() && self.orphaned() {
                        self.replan_due = Some((format!("vehicle_returned:{vehicle}"), now));
                    }
                }
            }
        }
    }

    /// True when an unvisited target is assigned to no live vehicle other than the returned ones
    /// (a vehicle that returns keeps nothing: its old assignment may have been handed on).
    fn orphaned(&self) -> bool {
        (0..self.targets.len())
            .filter(|&t| self.targets[t].visited.is_none())
            .any(|t| {
                !self.vehicles.iter().any(|v| {
                    v.alive
                        && !v.given_up
                        && v.assigned.contains(&t)
                        && !matches!(v.step, Step::Idle)
                })
            })
    }

    /// Sends the server's replies and acts on completed operator uploads.
    fn after_server(&mut self, now: Instant) {
        while let Some(m) = self.server.poll_transmit() {
            if let Some(to) = crate::mavlink::target_system(&m) {
                self.out.push_back((to, m));
            }
        }
        while let Some(ev) = self.server.poll_event() {
            let ServerEvent::PlanReplaced { kind, from, .. } = ev else {
                continue;
            };
            let items = self.server.items(kind).to_vec();
            match kind {
                MissionKind::Fence => self.on_fence(from.system, &items, now),
                MissionKind::Mission => self.on_new_targets(from.system, &items, now),
                MissionKind::Rally => {}
            }
        }
    }

    /// A raw document point for a geodetic degE7 position.
    fn raw_point(&mut self, lat_e7: i32, lon_e7: i32) -> Point {
        let (lat, lon) = (e7_to_deg(lat_e7), e7_to_deg(lon_e7));
        match self.doc.coordinates {
            Coordinates::Wgs84 => Point::new(lon, lat),
            Coordinates::Local => {
                // Without a frame yet, the first geodetic position received becomes the origin.
                let frame = *self
                    .frame
                    .get_or_insert_with(|| LocalFrame::new(LatLonAlt::new(lat, lon, 0.0)));
                let e = frame.to_enu(LatLonAlt::new(lat, lon, frame.origin().alt_m));
                Point::new(e.x, e.y)
            }
        }
    }

    /// A new fence replaces the zone set; the remaining work is re-planned around it.
    fn on_fence(&mut self, from_system: u8, items: &[MissionItem], now: Instant) {
        let regions = match fence_regions(items) {
            Ok(r) => r,
            Err(e) => {
                self.emit(
                    now,
                    EventKind::PlanFailed {
                        trigger: "fence_received".into(),
                        reason: e.to_string(),
                    },
                );
                return;
            }
        };
        let mut zones = Vec::new();
        for (k, r) in regions.iter().enumerate() {
            let vertices: Vec<Point> = match r {
                FenceRegion::Polygon {
                    inclusion: false,
                    vertices,
                } => vertices
                    .iter()
                    .map(|&(la, lo)| self.raw_point(la, lo))
                    .collect(),
                FenceRegion::Circle {
                    inclusion: false,
                    centre,
                    radius_m,
                } => {
                    // A circumscribed 16-gon keeps at least the radius everywhere.
                    let c = self.raw_point(centre.0, centre.1);
                    let local = self.doc.coordinates == Coordinates::Local;
                    let steps = 16;
                    let r_out =
                        f64::from(*radius_m) / (std::f64::consts::PI / f64::from(steps)).cos();
                    (0..steps)
                        .map(|j| {
                            let a = std::f64::consts::TAU * f64::from(j) / f64::from(steps);
                            let (de, dn) = (r_out * a.cos(), r_out * a.sin());
                            if local {
                                Point::new(c.x + de, c.y + dn)
                            } else {
                                // Metres to degrees near the centre (raw wgs84 points are (lon, lat)).
                                let m_per_deg_lat = 111_320.0;
                                let m_per_deg_lon = m_per_deg_lat * c.y.to_radians().cos();
                                Point::new(c.x + de / m_per_deg_lon, c.y + dn / m_per_deg_lat)
                            }
                        })
                        .collect()
                }
                // Inclusion regions bound the flight area; the planner only avoids exclusions.
                _ => continue,
            };
            match crate::geometry::Polygon::new(vertices) {
                Ok(polygon) => zones.push(Zone {
                    id: format!("fence{}", k + 1),
                    polygon,
                }),
                Err(e) => {
                    self.emit(
                        now,
                        EventKind::PlanFailed {
                            trigger: "fence_received".into(),
                            reason: format!("fence region {}: {e}", k + 1),
                        },
                    );
                    return;
                }
            }
        }
        let names = zones.iter().map(|z| z.id.clone()).collect();
        self.zones = zones;
        self.emit(
            now,
            EventKind::FenceReceived {
                from_system,
                zones: names,
            },
        );
        if self.planned && !self.done {
            self.replan_due = Some(("fence_received".into(), now));
        }
    }

    /// Waypoints uploaded to the bridge become new targets.
    fn on_new_targets(&mut self, from_system: u8, items: &[MissionItem], now: Instant) {
        let mut ids = Vec::new();
        for it in items
            .iter()
            .filter(|it| it.command == CMD_NAV_WAYPOINT && (it.x != 0 || it.y != 0))
        {
            self.received_targets += 1;
            let id = format!("op{}", self.received_targets);
            let pos = self.raw_point(it.x, it.y);
            self.targets.push(Target {
                waypoint: Waypoint {
                    id: id.clone(),
                    pos,
                    kind: self.settings.target_type.clone(),
                },
                visited: None,
            });
            ids.push(id);
        }
        if ids.is_empty() {
            return;
        }
        self.done = false;
        self.emit(
            now,
            EventKind::TargetsReceived {
                from_system,
                targets: ids,
            },
        );
        if self.planned {
            self.replan_due = Some(("targets_received".into(), now));
        }
    }

    fn on_reached(&mut self, i: usize, seq: u16, now: Instant) {
        let Some(m) = &self.vehicles[i].mission else {
            return;
        };
        let Some(&(t, _)) = m.target_seqs.iter().find(|(_, s)| *s == seq) else {
            return;
        };
        if self.targets[t].visited.is_some() {
            return;
        }
        let vehicle = self.vehicles[i].id.clone();
        let at = (now - self.started).as_secs_f64();
        self.targets[t].visited = Some((vehicle.clone(), at));
        let target = self.targets[t].waypoint.id.clone();
        self.emit(now, EventKind::TargetReached { vehicle, target });
        if self.targets.iter().all(|t| t.visited.is_some()) && !self.done {
            self.done = true;
            self.emit(now, EventKind::AllTargetsVisited { mission_time: at });
        }
    }

    /// The document's timing constraints for a plan of the `open` targets made at `now`, whose
    /// time 0 is `now`: a constraint whose later end was visited is met and dropped; one whose
    /// earlier end was visited becomes "not before that visit + gap" (a fixed time, negative
    /// once it lies in the past); one naming a target that is not open (blocked by a fence) is
    /// left out with that target. Visit times are the bridge's clock (wall time): against a
    /// simulator running faster than real time the fixed times are conservative.
    fn open_timing(&self, open: &[usize], now: Instant) -> Vec<TimingConstraint> {
        let elapsed = (now - self.started).as_secs_f64();
        let find = |id: &str| self.targets.iter().position(|t| t.waypoint.id == id);
        let is_open = |t: usize| open.contains(&t);
        self.doc
            .timing
            .iter()
            .filter_map(|c| {
                let then = find(&c.then)?;
                if !is_open(then) {
                    return None;
                }
                let first = match &c.first {
                    TimingFirst::Waypoint(id) => {
                        let a = find(id)?;
                        match &self.targets[a].visited {
                            Some((_, at)) => TimingFirst::At(at - elapsed),
                            None if is_open(a) => TimingFirst::Waypoint(id.clone()),
                            None => return None,
                        }
                    }
                    TimingFirst::At(t) => TimingFirst::At(t - elapsed),
                };
                Some(TimingConstraint { first, ..c.clone() })
            })
            .collect()
    }

    /// Plans once every configured vehicle reports a position.
    fn maybe_plan(&mut self, now: Instant) {
        if !self.planned && self.vehicles.iter().all(|v| v.position.is_some()) {
            self.plan_now("startup", now);
        }
    }

    /// Plans the unvisited targets among the live vehicles with positions and starts uploads.
    fn plan_now(&mut self, trigger: &str, now: Instant) {
        self.planned = true;
        let t0 = std::time::Instant::now();
        if self.frame.is_none() {
            self.frame = self
                .vehicles
                .iter()
                .find_map(|v| v.position)
                .map(|p| LocalFrame::new(LatLonAlt::new(p.lat_deg, p.lon_deg, 0.0)));
        }
        let Some(frame) = self.frame else {
            self.emit(
                now,
                EventKind::PlanFailed {
                    trigger: trigger.into(),
                    reason: "no vehicle reported a position".into(),
                },
            );
            return;
        };
        let coords = self.doc.coordinates;
        self.fence = zones_as_fence(coords, &frame, &self.zones);
        let raw_to_local = |p: Point| coords.to_local(Some(&frame), p);
        let mut usable: Vec<usize> = (0..self.vehicles.len())
            .filter(|&i| {
                self.vehicles[i].alive
                    && !self.vehicles[i].given_up
                    && self.vehicles[i].position.is_some()
            })
            .collect();
        let mut open: Vec<usize> = (0..self.targets.len())
            .filter(|&t| self.targets[t].visited.is_none())
            .collect();
        let position_local = |p: LatLonAlt| {
            let e = frame.to_enu(LatLonAlt::new(p.lat_deg, p.lon_deg, frame.origin().alt_m));
            Point::new(e.x, e.y)
        };
        let mut planner = self.doc.planner.clone();
        planner.margin = planner.margin.max(MIN_CLEARANCE_M);
        let scenario = Scenario {
            planner,
            vehicles: usable
                .iter()
                .map(|&i| {
                    let fv = &self.doc.vehicles[i];
                    Vehicle {
                        id: fv.id.clone(),
                        start: self.vehicles[i]
                            .position
                            .map(position_local)
                            .unwrap_or(Point::new(0.0, 0.0)),
                        speed: fv.speed,
                        capabilities: fv.capabilities.clone(),
                        dynamics: fv.dynamics,
                        velocity: self.vehicles[i].velocity,
                    }
                })
                .collect(),
            waypoints: open
                .iter()
                .map(|&t| {
                    let w = &self.targets[t].waypoint;
                    Waypoint {
                        id: w.id.clone(),
                        pos: raw_to_local(w.pos),
                        kind: w.kind.clone(),
                    }
                })
                .collect(),
            zones: self
                .zones
                .iter()
                .map(|z| {
                    let vs: Vec<Point> = z
                        .polygon
                        .vertices()
                        .iter()
                        .map(|&p| raw_to_local(p))
                        .collect();
                    Zone {
                        id: z.id.clone(),
                        polygon: crate::geometry::Polygon::new(vs)
                            .unwrap_or_else(|_| z.polygon.clone()),
                    }
                })
                .collect(),
            timing: self.open_timing(&open, now),
        };
        // Targets a new fence put inside a zone are reported and kept for a later plan.
        let obstacles = plan::obstacles(&scenario);
        let blocked: Vec<usize> = (0..scenario.waypoints.len())
            .filter(|&k| {
                obstacles.classify(scenario.waypoints[k].pos) != crate::geometry::PointClass::Free
            })
            .collect();
        let mut scenario = scenario;
        for &k in blocked.iter().rev() {
            let w = scenario.waypoints.remove(k);
            open.remove(k);
            self.emit(
                now,
                EventKind::TargetBlocked {
                    target: w.id,
                    reason: "inside a no-fly zone or its margin".into(),
                },
            );
        }
        // A constraint on a blocked target waits with that target for a later plan.
        let planned_ids: Vec<String> = scenario.waypoints.iter().map(|w| w.id.clone()).collect();
        scenario.timing.retain(|c| {
            let named = |id: &String| planned_ids.contains(id);
            named(&c.then)
                && match &c.first {
                    TimingFirst::Waypoint(id) => named(id),
                    TimingFirst::At(_) => true,
                }
        });
        // A vehicle a new fence encloses cannot be planned for: reported and left out.
        let stuck: Vec<usize> = (0..scenario.vehicles.len())
            .filter(|&k| {
                obstacles.classify(scenario.vehicles[k].start) != crate::geometry::PointClass::Free
            })
            .collect();
        for &k in stuck.iter().rev() {
            let v = scenario.vehicles.remove(k);
            usable.remove(k);
            self.emit(
                now,
                EventKind::VehicleBlocked {
                    vehicle: v.id,
                    reason: "inside a no-fly zone or its margin".into(),
                },
            );
        }
        if scenario.vehicles.is_empty() {
            self.emit(
                now,
                EventKind::PlanFailed {
                    trigger: trigger.into(),
                    reason: "no live vehicle with a position".into(),
                },
            );
            return;
        }
        let options = PlanOptions {
            method: scenario.planner.method,
            costs: CostMethod::Dp,
        };
        let p = match plan::plan(&scenario, &options) {
            Ok(p) => p,
            Err(e) => {
                self.emit(
                    now,
                    EventKind::PlanFailed {
                        trigger: trigger.into(),
                        reason: e.to_string(),
                    },
                );
                return;
            }
        };
        for &i in &usable {
            if self.vehicles[i].home.is_none() {
                self.vehicles[i].home = self.vehicles[i].position.map(position_local);
            }
        }
        let mut summary = Vec::new();
        for (k, &i) in usable.iter().enumerate() {
            let vp = &p.vehicles[k];
            let start = scenario.vehicles[k].start;
            let path = if vp.path.is_empty() {
                vec![start]
            } else {
                vp.path.clone()
            };
            // The detailed stage's waits and altitude layer, when it ran, else the allocation's.
            let detail = p.detail.as_ref().and_then(|d| d.vehicles[k].as_ref());
            let (start_delay, waits, layer) = match detail {
                Some(d) => (d.start_delay, d.loiter.as_slice(), d.altitude_offset),
                None => (vp.start_delay, vp.loiter.as_slice(), 0.0),
            };
            let targets: Vec<(usize, Point, f32)> = vp
                .waypoints
                .iter()
                .zip(waits)
                .map(|(&w, &wait)| (open[w], scenario.waypoints[w].pos, wait as f32))
                .collect();
            let last = *path.last().unwrap_or(&start);
            let home = self.vehicles[i].home.unwrap_or(start);
            let way_home = plan::shortest_path(&scenario, last, home);
            let ardupilot =
                self.vehicles[i].autopilot == Some(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
            let spec = MissionSpec {
                altitude_m: (self.settings.altitude_m + layer) as f32,
                start_delay_s: start_delay as f32,
                on_finish: self.settings.on_finish,
                home_slot: ardupilot,
                // A grounded vehicle without targets gets only its finish: no takeoff, no start.
                takeoff: !self.vehicles[i].airborne && !vp.waypoints.is_empty(),
            };
            let built = mission::build(&frame, &path, &targets, way_home.as_deref(), spec);
            summary.push((
                self.vehicles[i].id.clone(),
                vp.waypoints
                    .iter()
                    .map(|&w| scenario.waypoints[w].id.clone())
                    .collect(),
            ));
            let v = &mut self.vehicles[i];
            v.assigned = targets.iter().map(|(t, _, _)| *t).collect();
            v.mission = Some(built);
            v.attempts = 0;
            self.begin(i, Pending::Upload(MissionKind::Mission), now);
        }
        let latency_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.emit(
            now,
            EventKind::Plan {
                trigger: trigger.into(),
                vehicles: summary,
                mission_time: p.mission_time,
                objective: p.objective,
                solve_ms: p.stats.total_ms,
                latency_ms,
            },
        );
        if trigger != "startup" {
            self.emit(
                now,
                EventKind::Replan {
                    trigger: trigger.into(),
                    latency_ms,
                },
            );
        }
    }

    /// Starts step `next` for vehicle i.
    fn begin(&mut self, i: usize, next: Pending, now: Instant) {
        let me = self.me;
        let retry = self.retry;
        let target = Endpoint::new(self.vehicles[i].system, COMP_AUTOPILOT);
        let v = &mut self.vehicles[i];
        match next {
            Pending::Upload(kind) => {
                let items = match kind {
                    MissionKind::Fence => self.fence.clone(),
                    _ => v
                        .mission
                        .as_ref()
                        .map(|m| m.items.clone())
                        .unwrap_or_default(),
                };
                let n = items.len();
                v.step = Step::Upload {
                    engine: Upload::new(me, target, kind, items, retry, now),
                    kind,
                    started: now,
                };
                let vehicle = v.id.clone();
                self.emit(
                    now,
                    EventKind::UploadStarted {
                        vehicle,
                        kind: kind.as_str(),
                        items: n,
                    },
                );
            }
            Pending::Command(stage) => {
                let first = v.mission.as_ref().map_or(0, |m| m.first_seq);
                let (cmd, params) = match stage {
                    Stage::Guided => (
                        MavCmd::MAV_CMD_DO_SET_MODE,
                        [1.0, MODE_GUIDED, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                    Stage::Arm => (
                        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                    Stage::SetCurrent => (
                        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                        [f32::from(first), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                    Stage::Start => (
                        MavCmd::MAV_CMD_MISSION_START,
                        [f32::from(first), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                };
                v.step = Step::Command {
                    call: CommandCall::new(me, target, cmd, params, retry, now),
                    stage,
                };
            }
        }
    }

    /// Moves vehicle i's pipeline on when its current step has ended.
    fn advance(&mut self, i: usize, now: Instant) {
        if let Some(c) = &self.vehicles[i].stream {
            if c.outcome().is_some() {
                self.vehicles[i].stream = None;
            }
        }
        while let Some(m) = self.vehicles[i]
            .stream
            .as_mut()
            .and_then(|c| c.poll_transmit())
        {
            self.out.push_back((self.vehicles[i].system, m));
        }
        loop {
            let system = self.vehicles[i].system;
            while let Some(m) = self.vehicles[i].step.poll_transmit() {
                self.out.push_back((system, m));
            }
            if !self.step_finished(i, now) {
                return;
            }
        }
    }

    /// Handles the end of the current step; true when a new step began (to flush it too).
    fn step_finished(&mut self, i: usize, now: Instant) -> bool {
        let (me, retry) = (self.me, self.retry);
        let v = &mut self.vehicles[i];
        let vehicle = v.id.clone();
        match &v.step {
            Step::Upload {
                engine,
                kind,
                started,
            } => {
                let (kind, started) = (*kind, *started);
                let Some(outcome) = engine.outcome().cloned() else {
                    return false;
                };
                match outcome {
                    Ok(_) => {
                        // Read the plan back: an accepted upload is not proof of what was stored
                        // (ArduPilot's mission uploads are not atomic).
                        let target = Endpoint::new(v.system, COMP_AUTOPILOT);
                        let engine = Download::new(me, target, kind, retry, now);
                        v.step = Step::Verify {
                            engine,
                            kind,
                            started,
                        };
                    }
                    Err(e) => {
                        self.retry_or_fail(i, Pending::Upload(kind), e.to_string(), now, true)
                    }
                }
                true
            }
            Step::Verify {
                engine,
                kind,
                started,
            } => {
                let (kind, started) = (*kind, *started);
                let Some(outcome) = engine.outcome().cloned() else {
                    return false;
                };
                let expected: &[MissionItem] = match kind {
                    MissionKind::Fence => &self.fence,
                    _ => v.mission.as_ref().map_or(&[], |m| &m.items),
                };
                // ArduPilot reports home at seq 0 of a mission, not what we sent there.
                let skip = usize::from(
                    kind == MissionKind::Mission
                        && v.autopilot == Some(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA),
                );
                let verified = match outcome {
                    Ok(Outcome::Items(got)) => {
                        let same = got.len() == expected.len()
                            && got.iter().zip(expected).skip(skip).all(|(a, b)| a == b);
                        same.then_some(true)
                    }
                    // A vehicle that cannot be read back is trusted on its acknowledgement.
                    _ => Some(false),
                };
                match verified {
                    None => {
                        let reason = "the plan read back differs from the upload".to_string();
                        self.retry_or_fail(i, Pending::Upload(kind), reason, now, true);
                    }
                    Some(verified) => {
                        v.attempts = 0;
                        let latency_ms = (now - started).as_secs_f64() * 1e3;
                        self.emit(
                            now,
                            EventKind::UploadDone {
                                vehicle,
                                kind: kind.as_str(),
                                latency_ms,
                                verified,
                            },
                        );
                        let next = match kind {
                            MissionKind::Mission
                                if self.settings.upload_fence && !self.zones.is_empty() =>
                            {
                                Some(Pending::Upload(MissionKind::Fence))
                            }
                            _ => self.start_stage(i),
                        };
                        self.then(i, next, now);
                    }
                }
                true
            }
            Step::Command { call, stage } => {
                let (stage, cmd) = (*stage, call.command());
                let Some(outcome) = call.outcome() else {
                    return false;
                };
                match outcome {
                    CommandOutcome::Acked(MavResult::MAV_RESULT_ACCEPTED) => {
                        v.attempts = 0;
                        let next = match stage {
                            Stage::Guided => Some(Pending::Command(Stage::Arm)),
                            Stage::Arm => Some(Pending::Command(Stage::Start)),
                            Stage::SetCurrent => Some(Pending::Command(Stage::Start)),
                            Stage::Start => None,
                        };
                        if stage == Stage::Start {
                            let first_seq = v.mission.as_ref().map_or(0, |m| m.first_seq);
                            v.step = Step::Flying;
                            self.emit(now, EventKind::MissionStarted { vehicle, first_seq });
                            return false;
                        }
                        self.then(i, next, now);
                    }
                    CommandOutcome::Acked(result) => {
                        let reason = format!("{cmd:?}: {result:?}");
                        self.retry_or_fail(i, Pending::Command(stage), reason, now, false);
                    }
                    CommandOutcome::TimedOut => {
                        self.retry_or_fail(
                            i,
                            Pending::Command(stage),
                            format!("{cmd:?}: no COMMAND_ACK"),
                            now,
                            false,
                        );
                    }
                }
                true
            }
            Step::Backoff { until, next } => {
                if now < *until {
                    return false;
                }
                let next = (**next).clone();
                self.begin(i, next, now);
                true
            }
            Step::Idle | Step::Flying | Step::Failed => false,
        }
    }

    /// The first start command for vehicle i, or `None` when the bridge does not start missions.
    fn start_stage(&self, i: usize) -> Option<Pending> {
        let v = &self.vehicles[i];
        if !self.settings.start || (!v.airborne && v.assigned.is_empty()) {
            return None;
        }
        // In flight a new mission must be pointed at its first item explicitly, or the autopilot
        // would go on at the old mission's index.
        Some(Pending::Command(if self.vehicles[i].airborne {
            Stage::SetCurrent
        } else {
            Stage::Guided
        }))
    }

    fn then(&mut self, i: usize, next: Option<Pending>, now: Instant) {
        match next {
            Some(n) => self.begin(i, n, now),
            None => self.vehicles[i].step = Step::Idle,
        }
    }

    fn retry_or_fail(
        &mut self,
        i: usize,
        what: Pending,
        reason: String,
        now: Instant,
        upload: bool,
    ) {
        let backoff_s = self.settings.backoff_s;
        let max_attempts = self.settings.attempts;
        let v = &mut self.vehicles[i];
        v.attempts += 1;
        let attempt = v.attempts;
        let final_attempt = attempt >= max_attempts || !v.alive;
        let vehicle = v.id.clone();
        if final_attempt {
            v.step = Step::Failed;
        } else {
            let backoff = Duration::from_secs_f64(backoff_s * f64::from(attempt));
            v.step = Step::Backoff {
                until: now + backoff,
                next: Box::new(what.clone()),
            };
        }
        let kind = match what {
            Pending::Upload(k) => k.as_str(),
            Pending::Command(_) => "command",
        };
        if final_attempt && self.vehicles[i].alive && !self.done {
            // A vehicle that never takes its mission must not keep targets: re-allocate them.
            self.vehicles[i].given_up = true;
            self.replan_due = Some((format!("gave_up:{vehicle}"), now));
        }
        if upload {
            self.emit(
                now,
                EventKind::UploadFailed {
                    vehicle,
                    kind,
                    reason,
                    attempt,
                    final_attempt,
                },
            );
        } else {
            self.emit(
                now,
                EventKind::CommandFailed {
                    vehicle,
                    command: kind.into(),
                    result: reason,
                    attempt,
                    final_attempt,
                },
            );
        }
    }
}

trait DefaultHeartbeat {
    fn default_heartbeat() -> Self;
}

impl DefaultHeartbeat for Msg {
    /// A placeholder message for fleet events raised by timeouts (only heartbeats matter there).
    fn default_heartbeat() -> Self {
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default())
    }
}

/// The zones of a document as exclusion fence items (geodetic).
pub fn zones_as_fence(coords: Coordinates, frame: &LocalFrame, zones: &[Zone]) -> Vec<MissionItem> {
    let regions: Vec<FenceRegion> = zones
        .iter()
        .map(|z| FenceRegion::Polygon {
            vertices: z
                .polygon
                .vertices()
                .iter()
                .map(|&p| {
                    let (lat, lon) = match coords {
                        Coordinates::Wgs84 => (p.y, p.x),
                        Coordinates::Local => {
                            let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
                            (g.lat_deg, g.lon_deg)
                        }
                    };
                    (
                        crate::geodesy::deg_to_e7(lat),
                        crate::geodesy::deg_to_e7(lon),
                    )
                })
                .collect(),
            inclusion: false,
        })
        .collect();
    fence_items(&regions)
}
