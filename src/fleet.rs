//! What a scenario or fleet file holds, validated, in the file's own coordinates: the planning
//! data (turned into a local-frame [`Scenario`] once a frame is known), the fleet's MAVLink
//! system ids and the bridge's settings. Plain data, built by `io::scenario_file`; the bridge
//! takes it from here, so it never depends on the file format.

use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::link::LinkAddress;
use crate::scenario::{
    capability_allows, Dynamics, PlannerConfig, Scenario, TimingConstraint, Vehicle, Waypoint, Zone,
};

/// How positions in a document are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coordinates {
    /// Metres east and north in a local frame.
    Local,
    /// `[lat, lon]` in degrees; stored internally as points (x = lon, y = lat).
    Wgs84,
}

impl Coordinates {
    /// A raw document point in the local frame (`frame` is needed for wgs84).
    pub fn to_local(self, frame: Option<&LocalFrame>, raw: Point) -> Point {
        match (self, frame) {
            (Coordinates::Wgs84, Some(f)) => {
                let enu = f.to_enu(LatLonAlt::new(raw.y, raw.x, f.origin().alt_m));
                Point::new(enu.x, enu.y)
            }
            _ => raw,
        }
    }
}

/// A validated document: the planning problem in the file's own coordinates, plus what the
/// bridge needs (system ids, links, mission settings).
#[derive(Debug, Clone)]
pub struct Document {
    pub planner: PlannerConfig,
    pub coordinates: Coordinates,
    pub origin: Option<LatLonAlt>,
    pub bridge: Option<BridgeSettings>,
    pub vehicles: Vec<FleetVehicle>,
    /// Waypoints with raw positions.
    pub waypoints: Vec<Waypoint>,
    /// Zones with raw vertices.
    pub zones: Vec<Zone>,
    pub timing: Vec<TimingConstraint>,
    /// Vehicle kinds for systems heard but not configured (`[bridge] accept_unknown`).
    pub profiles: Vec<Profile>,
    /// The operating area with raw vertices (an inclusion fence, e.g. from a QGC plan).
    pub area: Option<Polygon>,
    /// What imported files held that is not used (the CLI prints it).
    pub notes: Vec<String>,
}

/// A kind of vehicle (`[[profile]]`): what an unconfigured system that is accepted flies like.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub id: String,
    pub speed: f64,
    pub capabilities: Option<Vec<String>>,
    pub dynamics: Dynamics,
}

impl Profile {
    /// A fleet vehicle of this profile for MAVLink system `system`, named `<profile>-<system>`.
    pub fn vehicle(&self, system: u8) -> FleetVehicle {
        FleetVehicle {
            id: format!("{}-{system}", self.id),
            system_id: Some(system),
            link: None,
            start: None,
            speed: self.speed,
            capabilities: self.capabilities.clone(),
            dynamics: self.dynamics,
        }
    }

    /// A fleet vehicle of this profile for system `system` of the link `link` named `name`
    /// (its own system-id space), named `<profile>-<link name>-<system>`.
    pub fn vehicle_on_link(&self, link: usize, name: &str, system: u8) -> FleetVehicle {
        FleetVehicle {
            id: format!("{}-{name}-{system}", self.id),
            link: Some(link),
            ..self.vehicle(system)
        }
    }
}

/// A fleet file ready for the bridge: a document with a `[bridge]` table whose every vehicle has
/// a system id. Checked once, where the file is read; the bridge takes it as it is.
#[derive(Debug, Clone)]
pub struct FleetConfig {
    pub doc: Document,
    pub bridge: BridgeSettings,
    /// The profile unknown systems are accepted as, if any.
    pub accept_unknown: Option<Profile>,
}

/// Why a document cannot run the bridge.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FleetError {
    #[error("a fleet file needs a [bridge] table")]
    NoBridgeTable,
    #[error("vehicle '{0}': a fleet file needs a system_id for every vehicle")]
    NoSystemId(String),
    #[error("[bridge] accept_unknown: no [[profile]] with id '{0}'")]
    UnknownProfile(String),
}

impl FleetConfig {
    pub fn new(doc: Document) -> Result<Self, FleetError> {
        let bridge = doc.bridge.clone().ok_or(FleetError::NoBridgeTable)?;
        if let Some(v) = doc.vehicles.iter().find(|v| v.system_id.is_none()) {
            return Err(FleetError::NoSystemId(v.id.clone()));
        }
        let accept_unknown = match &bridge.accept_unknown {
            None => None,
            Some(id) => Some(
                doc.profiles
                    .iter()
                    .find(|p| &p.id == id)
                    .cloned()
                    .ok_or_else(|| FleetError::UnknownProfile(id.clone()))?,
            ),
        };
        Ok(Self {
            doc,
            bridge,
            accept_unknown,
        })
    }
}

impl Document {
    /// The planning problem in the local frame, with the given starts (one per vehicle, local).
    pub fn scenario(&self, frame: Option<&LocalFrame>, starts: &[Point]) -> Scenario {
        let c = self.coordinates;
        let local_polygon = |p: &Polygon| {
            let vs: Vec<Point> = p.vertices().iter().map(|&v| c.to_local(frame, v)).collect();
            // A simple polygon stays simple under the (locally affine) map to the local frame.
            Polygon::new(vs).unwrap_or_else(|_| p.clone())
        };
        Scenario {
            planner: self.planner.clone(),
            vehicles: self
                .vehicles
                .iter()
                .zip(starts)
                .map(|(v, &start)| Vehicle {
                    id: v.id.clone(),
                    start,
                    speed: v.speed,
                    capabilities: v.capabilities.clone(),
                    dynamics: v.dynamics,
                    velocity: Point::new(0.0, 0.0),
                })
                .collect(),
            waypoints: self
                .waypoints
                .iter()
                .map(|w| Waypoint {
                    id: w.id.clone(),
                    pos: c.to_local(frame, w.pos),
                    kind: w.kind.clone(),
                })
                .collect(),
            zones: self
                .zones
                .iter()
                .map(|z| Zone {
                    id: z.id.clone(),
                    polygon: local_polygon(&z.polygon),
                })
                .collect(),
            timing: self.timing.clone(),
            area: self.area.as_ref().map(local_polygon),
        }
    }
}

/// A vehicle of a fleet file: the planning data plus its MAVLink system id; its start comes
/// from its position reports when the bridge runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetVehicle {
    pub id: String,
    pub system_id: Option<u8>,
    /// The `[bridge] links` entry (its index) whose system-id space `system_id` belongs to
    /// (`link = "<name>"`): the vehicle is heard and addressed only there. `None`: its system
    /// id is unique among the vehicles without a link, and it may be heard on any link.
    pub link: Option<usize>,
    /// Raw start as written in the file, if any.
    pub start: Option<Point>,
    pub speed: f64,
    pub capabilities: Option<Vec<String>>,
    pub dynamics: Dynamics,
}

impl FleetVehicle {
    pub fn can_serve(&self, waypoint: &Waypoint) -> bool {
        capability_allows(self.capabilities.as_deref(), waypoint.kind.as_deref())
    }
}

/// What a vehicle does after its last target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnFinish {
    Rtl,
    Loiter,
    Land,
}

/// Until when the targets a lost vehicle may reach unheard are kept out of replans (besides
/// until it is heard again, and at most `withhold_s`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WithholdUntil {
    /// Until its speed times the time since it was last heard covers the path, along its
    /// mission, to the farthest of them: by then a vehicle still flying has passed them all,
    /// and one that is gone never will (default: a dead vehicle's targets are not left late).
    FlownPast,
    /// Until it is heard again (or `withhold_s`): a vehicle flying on unheard never has a
    /// target flown twice, at the price of waiting `withhold_s` for a vehicle that is gone.
    Heard,
}

/// One link of the bridge: where, how it signs, and its name if it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    pub address: LinkAddress,
    /// `name = "radio1"`: the link is a system-id space of its own, which vehicles name with
    /// `link = "radio1"`. `None` (default): no vehicle can name it.
    pub name: Option<String>,
    /// `signing = "sign" | "required"` with its key; `None` = "off" (default).
    pub signing: Option<crate::link::LinkSigning>,
}

impl LinkConfig {
    /// An unsigned link.
    pub fn plain(address: LinkAddress) -> Self {
        Self {
            address,
            name: None,
            signing: None,
        }
    }
}

/// The bridge's own settings (the `[bridge]` table), defaults applied by `io::scenario_file`.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeSettings {
    pub links: Vec<LinkConfig>,
    /// The bridge's MAVLink system id (component MAV_COMP_ID_MISSIONPLANNER). Default 245.
    pub system_id: u8,
    /// Silence after which a vehicle is lost. Default 3 s.
    pub heartbeat_timeout_s: f64,
    /// How far, in seconds of flight from its last reported position, a vehicle may go on
    /// flying its mission unheard: its GCS failsafe timeout (ArduCopter `FS_GCS_TIMEOUT`,
    /// default 5 s). Default 5 s.
    pub unheard_flight_s: f64,
    /// How long the targets a lost vehicle could have reached unheard (`unheard_flight_s`)
    /// are kept out of replans, waiting for it to be heard again and say whether it passed
    /// them; 0 = handed on at once. Default 30 s.
    pub withhold_s: f64,
    /// Whether withheld targets go back once the vehicle's reach is flown past, or only when
    /// it is heard (or at `withhold_s`). Default flown_past.
    pub withhold_until: WithholdUntil,
    /// How long a replan waits after the first event that asks for it, so that events
    /// arriving together (vehicles lost at once, a burst of operator uploads) make one replan
    /// instead of a plan superseded by the next. Default 0.3 s.
    pub replan_settle_s: f64,
    /// The start-up plan's time limit; `None` = 2 s plus 3 ms per vehicle. Never more than
    /// `[planner] time_limit_s`, whose rest the search goes on for while the fleet flies.
    pub startup_plan_s: Option<f64>,
    /// How long to wait for the configured vehicles before planning with those present.
    /// Default 60 s (PX4 reports no position for about 30 s after boot).
    pub startup_timeout_s: f64,
    /// Mission altitude above home. Default 30 m.
    pub altitude_m: f64,
    /// Default rtl.
    pub on_finish: OnFinish,
    /// Arm, take off and start after upload. Default true.
    pub start: bool,
    /// Upload the zones to every vehicle as an exclusion fence. Default true.
    pub upload_fence: bool,
    /// Mission protocol step timeout. Default 1.5 s.
    pub step_timeout_s: f64,
    /// Mission protocol retries per step. Default 5.
    pub retries: u32,
    /// Type given to targets uploaded by an operator; `None` = untyped (any vehicle).
    pub target_type: Option<String>,
    /// Attempts at a refused upload or command before the vehicle is given up. Default 8.
    pub attempts: u32,
    /// Back-off after a refusal, times the attempt number. Default 0.5 s.
    pub backoff_s: f64,
    /// How long arming is retried while the vehicle refuses it (STATUSTEXT reasons are
    /// logged), before the vehicle is given up. Default 60 s.
    pub arm_timeout_s: f64,
    /// Pause between arming attempts. Default 1 s.
    pub arm_retry_s: f64,
    /// A `[[profile]]` id: systems heard but not configured join as vehicles of that profile
    /// (named `<profile>-<system id>`); `None` (default) = they are ignored.
    pub accept_unknown: Option<String>,
    /// The system ids allowed to upload fences and targets to the bridge. Default none: every
    /// operator upload is refused until some are configured.
    pub operators: Vec<u8>,
    /// An empty fence upload also removes the configured zones (default false: only the
    /// operators' own).
    pub operator_may_clear: bool,
    /// Most vertices an operator's fence may have (a circle counts 16); also the most items of
    /// one operator upload. Default 500.
    pub max_fence_vertices: usize,
    /// Period of the `link_stats` events. Default 10 s.
    pub link_stats_s: f64,
    /// Record every frame in and out to this `.tlog` file (resolved against the fleet
    /// file's directory); `None` (default) = no log.
    pub tlog: Option<std::path::PathBuf>,
    /// How replans are made: tier policy (`replan`, default auto), latency budget
    /// (`replan_budget_s`, 1 s), least gain of an upgrade (`replan_min_gain`, 1%), sub-team
    /// size (`replan_subteam`, 3) and share of the budget (`replan_subteam_share`, 0.05).
    pub replan: crate::plan::replan::ReplanConfig,
    /// The journal (`[bridge] state`, an SQLite file resolved against the fleet file's
    /// directory) every decision is committed to before it is acted on, and `--resume` reads;
    /// `None` (default) = no journal.
    pub state: Option<std::path::PathBuf>,
}

/// The bridge's default MAVLink system id (MAVSDK's ground-station default).
pub const DEFAULT_BRIDGE_SYSTEM_ID: u8 = 245;
