//! The bridge as one sans-IO state machine: fed every received frame and `now`, it discovers
//! the configured vehicles, requests their position streams, plans once they report positions
//! (or when the start-up wait ends), uploads each vehicle its own mission (and the fence),
//! starts the missions, tracks which targets were reached, and replans the unvisited targets
//! among the survivors when a vehicle goes silent, is given up, or joins late. It returns the
//! messages to send (addressed by link and system id, [`Address`]) and its next deadline;
//! `bridge::run` does the I/O.
//!
//! A vehicle is known by its link and system id when it has a link of its own (`link =
//! "<name>"`), else by its system id on whichever link it is heard (`roster`): one system id
//! may be two vehicles on two named links.
//!
//! Per vehicle the work is a `bridge::pipeline::Pipeline` (upload, read-back, fence, start
//! sequence of the vehicle's family, each with bounded retries); liveness is the fleet monitor's
//! alone. `planning` turns the live fleet into a planning problem (solved off the loop) and the
//! plan into missions; `operator` takes fences and targets uploaded by a ground station.
//!
//! Owns the live fleet's state, each part in its own type: `roster` which vehicle a (link,
//! system id) is and where operators are heard, `ledger` the targets and visits,
//! `airspace` the zones and fence, `jobs` the plan in flight and the last applied plan,
//! `replan_due` the replan asked for, `tasking` a vehicle's newest mission and targets,
//! `status_text` its STATUSTEXT, `progress` what its reports credit, `withhold` a lost vehicle's
//! reach, `outbox` the ordered records, frames, events and actions. May not touch sockets or
//! files, or read the clock outside `PlanJob::solve` (which the runner calls off the loop):
//! `now` comes in with every input.

mod airspace;
mod anytime;
mod audit;
mod clock;
mod credit;
mod incomplete;
mod jobs;
mod ledger;
mod operator;
mod outbox;
mod phase;
mod planning;
mod progress;
mod replan_due;
mod resume;
mod roster;
mod standing;
mod status_text;
mod tasking;
#[cfg(test)]
mod tests;
mod view;
mod withhold;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use super::events::{Event, EventKind, IncompleteAt, Trigger};
use super::journal::JournalRecord;
use super::pipeline::{Pipeline, PipelineConfig, PipelineEvent};
use crate::fleet::{BridgeSettings, Document, FleetConfig, FleetVehicle, OnFinish, Profile};
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::geometry::Point;
use crate::mavlink::autopilot::{self, Family, Hold};
use crate::mavlink::command::CommandCall;
use crate::mavlink::dialect::{self, MavAutopilot, MavCmd, MavSeverity};
use crate::mavlink::fleet::{FleetEvent, FleetMonitor, VehicleKey};
use crate::mavlink::items::MissionItem;
use crate::mavlink::server::{ItemRequests, MissionServer, ServerConfig};
pub use crate::mavlink::Address;
use crate::mavlink::{Endpoint, Msg, RetryConfig, COMP_AUTOPILOT, COMP_MISSIONPLANNER};
use crate::scenario::Zone;
pub use audit::AssignmentGap;
use phase::Phase;

pub use planning::{zones_as_fence, PlanJob, PlanOutcome};
pub use resume::ResumeError;
pub use view::{
    FleetView, TargetState, TargetView, UploadedItem, UploadedView, VehicleView, ZoneView,
};

/// Work the core asks its runner to do away from the event loop.
#[derive(Debug)]
pub enum Action {
    /// Solve this job (`PlanJob::solve`) and feed the outcome to `Bridge::on_plan_result`.
    Plan(PlanJob),
}

/// Least clearance the bridge keeps from every zone, whatever `[planner] margin` says: corner
/// points on a zone's edge would otherwise land up to a centimetre inside it once rounded to
/// the 1e-7 degree integers of MISSION_ITEM_INT.
pub const MIN_CLEARANCE_M: f64 = 1.0;
/// GLOBAL_POSITION_INT interval requested from every vehicle (5 Hz).
const POSITION_INTERVAL_US: f32 = 200_000.0;
/// MAVLink message id of GLOBAL_POSITION_INT, for SET_MESSAGE_INTERVAL.
const GLOBAL_POSITION_INT_ID: f32 = 33.0;

#[derive(Debug)]
struct VehicleState {
    id: String,
    /// Its system id, and its link if it has one of its own (`roster`).
    key: VehicleKey,
    /// What it is and flies like (from the fleet file, or its profile when it was accepted).
    spec: FleetVehicle,
    /// From HEARTBEAT.autopilot; decides the mission layout and the start sequence.
    family: Family,
    position: Option<LatLonAlt>,
    /// Last reported ground velocity (east, north, m/s).
    velocity: Point,
    airborne: bool,
    /// Where it was when first planned (its home), local frame.
    home: Option<Point>,
    stream: Option<CommandCall>,
    /// Its newest mission and the targets of it.
    tasking: tasking::Tasking,
    /// The mission it holds (its last accepted upload) and what its reports credit.
    progress: progress::Progress,
    /// Its latest HEARTBEAT's mode is the one that flies the stored mission.
    in_mission_mode: Option<bool>,
    /// Left its mission or came back: waiting until then for the MISSION_CURRENT that says what
    /// it passed, before the replan of that trigger.
    awaiting: Option<(Trigger, Instant)>,
    pipeline: Pipeline,
    /// Its STATUSTEXT reassembly and the last text logged.
    status_text: status_text::StatusText,
    /// Heard, in the plans, or given up.
    standing: standing::Standing,
    /// Frames claiming this vehicle from another peer of its link (see `handle_suspect_frame`).
    suspect_frames: u64,
    /// After a restart: reading back the mission the journal says it was flying.
    recovery: Option<resume::Recovery>,
    /// Lost: the targets it may reach unheard, kept out of replans (`withhold`).
    withheld: Option<withhold::Withheld>,
}

impl VehicleState {
    fn new(spec: FleetVehicle, pipeline: PipelineConfig) -> Self {
        let key = roster::Roster::key_of(&spec);
        Self {
            id: spec.id.clone(),
            key,
            spec,
            family: Family::Generic,
            suspect_frames: 0,
            position: None,
            velocity: Point::new(0.0, 0.0),
            airborne: false,
            home: None,
            stream: None,
            tasking: tasking::Tasking::default(),
            progress: progress::Progress::default(),
            in_mission_mode: None,
            awaiting: None,
            pipeline: Pipeline::new(pipeline, Endpoint::new(key.system, COMP_AUTOPILOT)),
            status_text: status_text::StatusText::default(),
            standing: standing::Standing::default(),
            recovery: None,
            withheld: None,
        }
    }
}

/// The bridge as a sans-IO state machine: feed it frames ([`Bridge::handle_frame`]) and
/// deadlines ([`Bridge::handle_timeout`] at [`Bridge::poll_timeout`]), then take what it puts
/// out: frames ([`Bridge::poll_transmit`]), events, journal records and plan jobs
/// ([`Bridge::poll_action`], solved anywhere and fed back with [`Bridge::on_plan_result`]).
///
/// ```
/// use std::path::Path;
/// use std::time::{Duration, Instant};
/// use mavfleet::bridge::core::Bridge;
/// use mavfleet::fleet::FleetConfig;
/// use mavfleet::io::scenario_file::{read, Source};
/// use mavfleet::mavlink::{dialect, Msg};
///
/// let fleet = "coordinates = \"local\"\n[bridge]\nlinks = [\"udpin:127.0.0.1:0\"]\n\
///     [planner]\nalpha = 0.1\n[[vehicle]]\nid = \"uav1\"\nsystem_id = 1\nspeed = 10.0\n\
///     [[waypoint]]\nid = \"t1\"\npos = [50.0, 0.0]\n";
/// let doc = read(Source::text(fleet, Path::new("fleet.toml"))).unwrap();
/// let t0 = Instant::now();
/// let mut bridge = Bridge::new(FleetConfig::new(doc).unwrap(), t0);
/// // An ArduCopter's heartbeat: the bridge discovers it and asks for its position stream.
/// let beat = Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
///     mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
///     autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
///     ..Default::default()
/// });
/// bridge.handle_frame(1, 1, 0, &beat, t0 + Duration::from_millis(10));
/// let out: Vec<_> = std::iter::from_fn(|| bridge.poll_transmit()).collect();
/// // Addressed to system 1 on link 0, where it was heard.
/// assert!(!out.is_empty() && out.iter().all(|(to, _)| (to.link, to.system) == (0, 1)));
/// let names: Vec<&str> = std::iter::from_fn(|| bridge.poll_event()).map(|e| e.kind.name()).collect();
/// assert_eq!(names, ["operators", "vehicle_discovered"]);
/// assert!(bridge.poll_timeout().is_some(), "its next deadline");
/// ```
pub struct Bridge {
    me: Endpoint,
    doc: Document,
    settings: BridgeSettings,
    /// Unknown systems join as this profile (`[bridge] accept_unknown`).
    accept_unknown: Option<Profile>,
    pipeline_config: PipelineConfig,
    retry: RetryConfig,
    clock: clock::Clock,
    phase: Phase,
    frame: Option<LocalFrame>,
    fleet: FleetMonitor,
    vehicles: Vec<VehicleState>,
    /// Which vehicle a (link, system id) is, and where each operator was heard.
    roster: roster::Roster,
    /// The targets and their visits (added to, never shrunk; a visit is never undone).
    targets: ledger::Ledger,
    /// The zones in force and the fence built from them.
    airspace: airspace::Airspace,
    /// Systems heard that are no fleet vehicle and were not accepted (logged once each).
    ignored: BTreeSet<VehicleKey>,
    /// Answers operators' fence and mission uploads addressed to the bridge.
    server: MissionServer,
    replan_due: replan_due::ReplanDue,
    /// The plan being solved by the runner and the last one applied.
    jobs: jobs::Jobs,
    /// Records, frames, events and actions, in order (frames behind records).
    outbox: outbox::Outbox,
    /// The frame's origin is in the journal.
    journaled_origin: bool,
    /// Vehicles a resumed bridge keeps on the missions they fly: the resume plan leaves them
    /// and their targets out (set only while that plan's problem is built).
    scope: Option<Vec<usize>>,
}

impl Bridge {
    /// A bridge for a validated fleet configuration.
    pub fn new(config: FleetConfig, now: Instant) -> Self {
        let FleetConfig {
            doc,
            bridge: settings,
            accept_unknown,
        } = config;
        let me = Endpoint::new(settings.system_id, COMP_MISSIONPLANNER);
        let retry = RetryConfig {
            step_timeout: Duration::from_secs_f64(settings.step_timeout_s),
            retries: settings.retries,
        };
        let pipeline = PipelineConfig {
            me,
            retry,
            attempts: settings.attempts,
            backoff: Duration::from_secs_f64(settings.backoff_s),
            arm_timeout: Duration::from_secs_f64(settings.arm_timeout_s),
            arm_retry: Duration::from_secs_f64(settings.arm_retry_s),
            armed_confirm: Duration::from_secs_f64(settings.heartbeat_timeout_s),
        };
        // FleetConfig checked that every vehicle has a system id, and the file that each
        // (link, system id) is one vehicle's.
        let vehicles: Vec<VehicleState> = doc
            .vehicles
            .iter()
            .map(|v| VehicleState::new(v.clone(), pipeline))
            .collect();
        let mut roster = roster::Roster::new(&settings.links);
        for (i, v) in vehicles.iter().enumerate() {
            roster.add(v.key, i);
        }
        let targets = ledger::Ledger::new(&doc.waypoints);
        let mut bridge = Self {
            me,
            accept_unknown,
            pipeline_config: pipeline,
            retry,
            clock: clock::Clock::new(now),
            phase: Phase::WaitingForFleet {
                until: now + Duration::from_secs_f64(settings.startup_timeout_s),
            },
            frame: doc.origin.map(LocalFrame::new),
            fleet: FleetMonitor::new(Duration::from_secs_f64(settings.heartbeat_timeout_s)),
            vehicles,
            roster,
            targets,
            airspace: airspace::Airspace::new(doc.zones.clone()),
            ignored: BTreeSet::new(),
            server: MissionServer::new(ServerConfig {
                me,
                retry,
                requests: ItemRequests::Int,
                home_slot: false,
                // Operator uploads are validated before they are acknowledged, one per
                // operator at a time, and never larger than a fence may be.
                confirm_uploads: true,
                per_sender: true,
                max_items: u16::try_from(settings.max_fence_vertices).unwrap_or(u16::MAX),
            }),
            replan_due: replan_due::ReplanDue::new(Duration::from_secs_f64(
                settings.replan_settle_s,
            )),
            jobs: jobs::Jobs::default(),
            outbox: outbox::Outbox::default(),
            journaled_origin: false,
            scope: None,
            settings,
            doc,
        };
        let systems = bridge.settings.operators.clone();
        bridge.emit(now, EventKind::Operators { systems });
        bridge
    }

    pub fn identity(&self) -> Endpoint {
        self.me
    }

    /// Next message to send, and the link and system it is for.
    /// None while a journal record of the step is waiting for `poll_record`.
    pub fn poll_transmit(&mut self) -> Option<(Address, Msg)> {
        self.outbox.poll_transmit()
    }

    pub fn poll_event(&mut self) -> Option<Event> {
        self.outbox.poll_event()
    }

    /// Next decision to append to the journal. The runner commits every pending record before
    /// it sends the frames of the same step (ARCHITECTURE.md, "records before frames").
    pub fn poll_record(&mut self) -> Option<JournalRecord> {
        self.outbox.poll_record()
    }

    /// From now on decisions are queued for `poll_record` (a bridge without a journal queues
    /// none, so nothing piles up).
    pub fn enable_journal(&mut self) {
        self.outbox.enable_journal();
    }

    fn record(&mut self, r: JournalRecord) {
        self.outbox.record(r);
    }

    /// Next piece of work for the runner (a plan to solve off the event loop).
    pub fn poll_action(&mut self) -> Option<Action> {
        self.outbox.poll_action()
    }

    /// Every zone in force: the configured ones and the operators'.
    fn all_zones(&self) -> Vec<Zone> {
        self.airspace.zones()
    }

    /// True once every target has been visited.
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Planned (or tried to): the start-up wait is over.
    fn planned(&self) -> bool {
        !matches!(self.phase, Phase::WaitingForFleet { .. })
    }

    /// Work is left for a replan to do.
    fn replanning_pays(&self) -> bool {
        self.phase == Phase::Flying
    }

    /// Heard lately (the fleet monitor's liveness: the one source of it).
    fn alive(&self, i: usize) -> bool {
        self.fleet
            .get(self.vehicles[i].key)
            .is_some_and(|f| f.liveness.is_alive())
    }

    /// Heard, reporting a position, and not given up: it can be planned for.
    fn ready(&self, i: usize) -> bool {
        let v = &self.vehicles[i];
        self.alive(i) && v.position.is_some() && !v.standing.is_given_up()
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
            .filter_map(|v| v.tasking.mission().map(|m| (v.id.clone(), m.items.clone())))
            .collect()
    }

    /// The links a frame for vehicle i goes out on: its own, else the one it was last heard
    /// on; every link while it is on none (never heard).
    fn links_of(&self, i: usize) -> std::ops::Range<usize> {
        let key = self.vehicles[i].key;
        match key.link.or_else(|| self.fleet.get(key).map(|f| f.link)) {
            Some(link) => link..link + 1,
            None => 0..self.roster.links(),
        }
    }

    /// Queues `msg` for vehicle i (`links_of`).
    fn send_to(&mut self, i: usize, msg: Msg) {
        let (links, system) = (self.links_of(i), self.vehicles[i].key.system);
        self.outbox.send_on(links, system, msg);
    }

    pub fn frame(&self) -> Option<&LocalFrame> {
        self.frame.as_ref()
    }

    fn emit(&mut self, now: Instant, kind: EventKind) {
        self.outbox.emit(Event {
            t: self.clock.run_s(now),
            kind,
        });
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        let mut t: Vec<Instant> = Vec::new();
        match self.phase {
            Phase::WaitingForFleet { until } => t.push(until),
            Phase::Resuming { until, grace } => {
                t.extend([Some(until), grace].into_iter().flatten())
            }
            _ => {}
        }
        t.extend(self.fleet.poll_timeout());
        t.extend(self.replan_due.deadline());
        t.extend(self.server.poll_timeout());
        for v in &self.vehicles {
            t.extend(v.stream.as_ref().and_then(|c| c.poll_timeout()));
            t.extend(v.pipeline.poll_timeout());
            t.extend(v.recovery.as_ref().and_then(|r| r.poll_timeout()));
            t.extend(v.awaiting.as_ref().map(|(_, at)| *at));
            t.extend(v.withheld.as_ref().map(|w| w.deadline()));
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
        let key = self.roster.key(Address::new(link, system));
        if let Some(ev) = self.fleet.on_frame(key, link, component, msg, now) {
            self.on_fleet_event(ev, msg, now);
        }
        let from = Endpoint::new(system, component);
        let Some(i) = self.roster.get(key) else {
            // Not a fleet vehicle: perhaps an operator's ground station talking to us.
            self.roster.heard_operator(system, link);
            if !self.operator_allowed(from, link, msg, now) {
                return;
            }
            self.server.handle_message(from, msg, now);
            self.after_server(now);
            self.settle(None, now);
            return;
        };
        self.on_vehicle_message(i, msg, now);
        self.recovery_message(i, from, msg, now);
        let v = &mut self.vehicles[i];
        if let Some(c) = v.stream.as_mut() {
            c.handle_message(from, msg);
        }
        v.pipeline.handle_message(from, msg, now);
        self.after_pipeline(i, now);
        self.settle(Some(i), now);
    }

    /// The tail every frame and timeout ends with, in this order: the start-up plan once every
    /// vehicle is ready (`maybe_plan`); a vehicle just `heard` that no plan includes yet asks
    /// for a replan (`check_join`, after the start-up plan so that it never replans a fleet
    /// still unplanned); the resume ends once every journalled mission is judged
    /// (`maybe_end_resume`, last: ending the resume plans what no adopted vehicle holds, with
    /// what this call heard already counted). Each step is idempotent: running the tail twice
    /// changes nothing.
    fn settle(&mut self, heard: Option<usize>, now: Instant) {
        self.maybe_plan(now);
        if let Some(i) = heard {
            self.check_join(i, now);
        }
        self.maybe_end_resume(now);
    }

    /// What a fleet vehicle's own reports change: heartbeat state, position, its reasons, and
    /// progress through the mission it holds (`credit`).
    fn on_vehicle_message(&mut self, i: usize, msg: &Msg, now: Instant) {
        match msg {
            // Other components of the vehicle (cameras, gimbals) say AUTOPILOT_INVALID.
            Msg::HEARTBEAT(h) if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID => {
                let v = &mut self.vehicles[i];
                v.family = Family::from_heartbeat(h.autopilot);
                v.pipeline
                    .on_armed(autopilot::heartbeat_armed(h.base_mode), now);
                self.on_progress_message(i, msg, now);
            }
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
            Msg::STATUSTEXT(t) => self.on_status_text(i, t, now),
            // Credited to the mission the report is about (`progress`). MISSION_CURRENT (1 Hz)
            // backs up a lost MISSION_ITEM_REACHED: every target item before it was passed.
            Msg::MISSION_ITEM_REACHED(_) | Msg::MISSION_CURRENT(_) => {
                self.on_progress_message(i, msg, now)
            }
            _ => {}
        }
    }

    /// A vehicle's STATUSTEXT is its reason (why it refuses to arm, why a mission is invalid):
    /// kept for the next failure report and logged once per change. Texts longer than 50 bytes
    /// come in chunks of one `id` (MAVLink 2); the chunk that is not full ends the text.
    fn on_status_text(&mut self, i: usize, t: &dialect::STATUSTEXT_DATA, now: Instant) {
        let v = &mut self.vehicles[i];
        let Some(text) = v.status_text.receive(t.id, &t.text[..]) else {
            return;
        };
        v.pipeline.on_status(text.clone());
        if !v.status_text.changed(&text) {
            return;
        }
        let vehicle = v.id.clone();
        self.emit(
            now,
            EventKind::VehicleStatus {
                vehicle,
                severity: severity_name(t.severity),
                text,
            },
        );
    }

    /// A frame the link judged suspect: it claims `system` from a peer (`peers.0`) other than
    /// the one that system speaks from on that link (`peers.1`). For the fleet vehicle of that
    /// link and system id it is not taken (not its position, progress or answers) and is
    /// counted; from anyone else (two ground stations with one system id) it is handled as
    /// usual.
    pub fn handle_suspect_frame(
        &mut self,
        system: u8,
        component: u8,
        link: usize,
        msg: &Msg,
        peers: (&str, &str),
        now: Instant,
    ) {
        let Some(i) = self.roster.find(Address::new(link, system)) else {
            self.handle_frame(system, component, link, msg, now);
            return;
        };
        let v = &mut self.vehicles[i];
        v.suspect_frames += 1;
        let count = v.suspect_frames;
        // The 1st, 10th, 100th, ...: a flood is seen without flooding the log.
        if count == 10u64.pow(count.ilog10()) {
            let vehicle = v.id.clone();
            self.emit(
                now,
                EventKind::SpoofSuspected {
                    vehicle,
                    system,
                    link,
                    from: peers.0.to_string(),
                    known: peers.1.to_string(),
                    count,
                },
            );
        }
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        self.server.handle_timeout(now);
        self.after_server(now);
        for ev in self.fleet.check(now) {
            self.on_fleet_event(ev, &Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default()), now);
        }
        for i in 0..self.vehicles.len() {
            let v = &mut self.vehicles[i];
            if let Some(c) = v.stream.as_mut() {
                c.handle_timeout(now);
            }
            v.pipeline.handle_timeout(now);
            self.after_pipeline(i, now);
            self.recovery_timeout(i, now);
        }
        self.awaiting_timeouts(now);
        self.withhold_timeouts(now);
        self.maybe_end_resume(now);
        if let Phase::WaitingForFleet { until } = self.phase {
            if now >= until {
                let missing: Vec<String> = (0..self.vehicles.len())
                    .filter(|&i| !self.ready(i))
                    .map(|i| self.vehicles[i].id.clone())
                    .collect();
                for vehicle in missing {
                    self.emit(now, EventKind::VehicleMissing { vehicle });
                }
                self.plan_now(Trigger::Startup, now);
            }
        }
        // A resumed bridge plans once it knows what the vehicles fly (`end_resume`).
        if !matches!(self.phase, Phase::Resuming { .. }) {
            if let Some(trigger) = self.replan_due.take_due(now) {
                self.plan_now(trigger, now);
            }
        }
        self.maybe_improve(now);
        self.settle(None, now);
    }

    /// Sends what vehicle i's position request and pipeline want sent, and acts on what the
    /// pipeline reports.
    fn after_pipeline(&mut self, i: usize, now: Instant) {
        let v = &mut self.vehicles[i];
        if v.stream.as_ref().is_some_and(|c| c.outcome().is_some()) {
            v.stream = None;
        }
        while let Some(m) = self.vehicles[i]
            .stream
            .as_mut()
            .and_then(|c| c.poll_transmit())
        {
            self.send_to(i, m);
        }
        while let Some(m) = self.vehicles[i].pipeline.poll_transmit() {
            self.on_sent(i, &m);
            self.send_to(i, m);
        }
        while let Some(ev) = self.vehicles[i].pipeline.poll_event() {
            self.on_pipeline_progress(i, &ev);
            let vehicle = self.vehicles[i].id.clone();
            match &ev {
                PipelineEvent::Accepted { .. } | PipelineEvent::Pointed { .. } => continue,
                PipelineEvent::GaveUp => {
                    self.give_up(i, now);
                    continue;
                }
                PipelineEvent::Incomplete { missing } => {
                    let reason = "the upload read back has no waypoint at them".to_string();
                    self.mission_incomplete(i, IncompleteAt::Upload, missing, reason, now);
                    continue;
                }
                PipelineEvent::UploadDone {
                    kind: crate::mavlink::MissionKind::Mission,
                    ..
                } => {
                    let vehicle = vehicle.clone();
                    self.record(JournalRecord::UploadDone { vehicle });
                }
                PipelineEvent::MissionStarted { .. } => {
                    let vehicle = vehicle.clone();
                    self.clock.mission_started(now);
                    let at_s = self.clock.run_s(now);
                    self.record(JournalRecord::MissionStarted { vehicle, at_s });
                }
                _ => {}
            }
            self.emit(now, EventKind::Pipeline { vehicle, event: ev });
        }
        // Holding commands go out at once.
        while let Some(m) = self.vehicles[i].pipeline.poll_transmit() {
            self.on_sent(i, &m);
            self.send_to(i, m);
        }
    }

    /// A vehicle that never takes its mission must not keep targets: they are re-allocated, and
    /// a flying vehicle is told to hold (or return, or land, after `on_finish`) instead of
    /// flying its old mission.
    fn give_up(&mut self, i: usize, now: Instant) {
        if !self.alive(i) {
            return;
        }
        let v = &mut self.vehicles[i];
        v.standing.give_up();
        let trigger = Trigger::GaveUp(v.id.clone());
        if v.airborne {
            let hold = finish_hold(self.settings.on_finish);
            v.pipeline.hold(v.family, hold, now);
        }
        if self.replanning_pays() {
            self.replan_due.ask(trigger, now);
        }
    }

    fn on_fleet_event(&mut self, ev: FleetEvent, msg: &Msg, now: Instant) {
        match ev {
            FleetEvent::Discovered { key, .. } => self.on_discovered(key, msg, now),
            FleetEvent::Lost { key } => {
                if let Some(i) = self.roster.get(key) {
                    self.on_lost(i, now);
                }
            }
            FleetEvent::Returned { key } => {
                if let Some(i) = self.roster.get(key) {
                    self.on_returned(i, now);
                }
            }
        }
    }

    fn on_discovered(&mut self, key: VehicleKey, msg: &Msg, now: Instant) {
        let known = self.roster.get(key);
        let Some(i) = known.or_else(|| self.accept(key)) else {
            if self.ignored.insert(key) {
                let system = key.system;
                self.emit(now, EventKind::VehicleIgnored { system });
            }
            return;
        };
        let system = key.system;
        let (me, retry) = (self.me, self.retry);
        let v = &mut self.vehicles[i];
        if let Msg::HEARTBEAT(h) = msg {
            v.family = Family::from_heartbeat(h.autopilot);
        }
        // ArduPilot streams nothing until asked.
        let target = Endpoint::new(system, COMP_AUTOPILOT);
        let params = [
            GLOBAL_POSITION_INT_ID,
            POSITION_INTERVAL_US,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ];
        v.stream = Some(CommandCall::new(
            me,
            target,
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            params,
            retry,
            now,
        ));
        let (vehicle, autopilot) = (v.id.clone(), v.family.as_str().to_string());
        self.emit(
            now,
            EventKind::VehicleDiscovered {
                vehicle,
                system,
                autopilot,
            },
        );
        self.begin_recovery(i, now);
    }

    /// An unconfigured system becomes a vehicle of the `accept_unknown` profile (it joins at
    /// the next plan once it reports a position): `<profile>-<system id>`, or on a named link
    /// (its own system-id space) `<profile>-<link name>-<system id>`, heard there only.
    fn accept(&mut self, key: VehicleKey) -> Option<usize> {
        let profile = self.accept_unknown.as_ref()?;
        let spec = match key.link.and_then(|l| Some((l, self.roster.name(l)?))) {
            Some((link, name)) => profile.vehicle_on_link(link, name, key.system),
            None => profile.vehicle(key.system),
        };
        let i = self.vehicles.len();
        let state = VehicleState::new(spec, self.pipeline_config);
        if state.key != key || !self.roster.add(key, i) {
            return None;
        }
        self.vehicles.push(state);
        Some(i)
    }

    /// After a restart: the accepted vehicle the journal names `id`, with system id `system`
    /// (on the named link its name says, else known by its system id alone).
    fn accept_as(&mut self, id: &str, system: u8) -> Option<usize> {
        let profile = self.accept_unknown.as_ref()?;
        let on_link = (0..self.roster.links()).find(|&l| {
            self.roster
                .name(l)
                .is_some_and(|name| profile.vehicle_on_link(l, name, system).id == id)
        });
        let key = match on_link {
            Some(l) => VehicleKey::on(Address::new(l, system)),
            None => VehicleKey::any_link(system),
        };
        self.accept(key)
    }

    /// A ready vehicle that no plan has included yet (first heard after the startup plan, or
    /// heard again after it was given up) makes the bridge replan at once, so it gets work.
    fn check_join(&mut self, i: usize, now: Instant) {
        let v = &self.vehicles[i];
        if !self.replanning_pays()
            || v.standing.is_planned()
            || self.replan_due.is_pending()
            || !self.ready(i)
        {
            return;
        }
        self.replan_due
            .ask(Trigger::VehicleJoined(v.id.clone()), now);
    }
}

/// How a vehicle that must stop its mission holds, after `on_finish`.
fn finish_hold(on_finish: OnFinish) -> Hold {
    match on_finish {
        OnFinish::Rtl => Hold::ReturnToLaunch,
        OnFinish::Loiter => Hold::Loiter,
        OnFinish::Land => Hold::Land,
    }
}

fn severity_name(s: MavSeverity) -> &'static str {
    match s {
        MavSeverity::MAV_SEVERITY_EMERGENCY => "emergency",
        MavSeverity::MAV_SEVERITY_ALERT => "alert",
        MavSeverity::MAV_SEVERITY_CRITICAL => "critical",
        MavSeverity::MAV_SEVERITY_ERROR => "error",
        MavSeverity::MAV_SEVERITY_WARNING => "warning",
        MavSeverity::MAV_SEVERITY_NOTICE => "notice",
        MavSeverity::MAV_SEVERITY_INFO => "info",
        MavSeverity::MAV_SEVERITY_DEBUG => "debug",
    }
}
