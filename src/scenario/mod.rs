//! The planning problem as plain, validated data: vehicles, waypoints, no-fly zones and the
//! planner's options, in a local metric frame. Built by `io::scenario_file` (or by the bridge
//! from live positions); consumed by `plan`. No serde here: the file format lives in `io`.
//!
//! Owns the problem's types and their checks (`capability_allows`, `DEFAULT_MAX_ACCEL`) and
//! the seeded generator of random problems (`random`). May not touch files, sockets, the
//! clock, serde or `link` (tidy): it names `geometry` and, in `random`, the file format's
//! `DEFAULT_*` planner constants, so a random scenario plans as a file's would.

pub mod random;

use crate::geometry::{Point, Polygon};

/// Options of the allocation method. Every field is explicit; `io::scenario_file` documents
/// and applies the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Weight of the average completion time: J = t_max + alpha / N_V * sum of t_p.
    pub alpha: f64,
    /// Most waypoints one vehicle may take; `None` = all.
    pub n_max: Option<usize>,
    /// Sequences whose completion time exceeds this are pruned; `None` = no pruning.
    pub t_max: Option<f64>,
    /// Clearance kept from every no-fly zone (metres).
    pub margin: f64,
    /// Every vehicle must take at least one waypoint.
    pub every_vehicle_used: bool,
    /// Each vehicle's path ends back at its start; its cost includes the way back.
    pub return_to_start: bool,
    /// Relative MIP gap at which HiGHS may stop.
    pub mip_gap: f64,
    /// Wall-clock limit of the whole plan (seconds): cost estimation, the engine, the pool's
    /// polish and the MILP solves all end by then.
    pub time_limit_s: f64,
    /// Largest angle one chord of a rounded, inflated zone corner spans (degrees).
    pub arc_step_deg: f64,
    /// How vehicles may wait to meet timing constraints.
    pub wait: WaitMode,
    /// Detailed trajectories, deconfliction and loop A; `None` = allocation only.
    pub detail: Option<DetailConfig>,
    /// Which engine allocates (`auto` picks exact or the large-scale search).
    pub method: Method,
    /// Most columns the exact engine may enumerate (all vehicles together); above it `auto`
    /// uses the large-scale search and `exact` refuses.
    pub max_columns: usize,
    /// Seed of the large-scale search's random choices.
    pub seed: u64,
    /// Limits and knobs of the large-scale search.
    pub search: SearchConfig,
}

/// Which allocation engine plans a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// `Exact` when its columns fit `max_columns` and 64 candidates per vehicle, else `Lns`.
    Auto,
    /// The paper's method: every column, then the MILP on HiGHS.
    Exact,
    /// Regret insertion, adaptive large-neighbourhood search and the pooled set-partitioning
    /// polish: anytime, memory-bounded, no limit on the waypoints.
    Lns,
    /// The paper's greedy baseline.
    Greedy,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Auto => "auto",
            Method::Exact => "exact",
            Method::Lns => "lns",
            Method::Greedy => "greedy",
        }
    }
}

/// Stopping rules and pool of the large-scale search (`[planner]` keys in the file).
#[derive(Debug, Clone, PartialEq)]
pub struct SearchConfig {
    /// Most search iterations; `None` = until the time limit or the stall rule.
    pub iterations: Option<u64>,
    /// Stop after this many iterations without a better plan; `None` = never (use the whole
    /// time limit).
    pub stall_iterations: Option<u64>,
    /// Most distinct routes kept in the pool for the set-partitioning polish.
    pub pool_size: usize,
    /// Run the set-partitioning polish (HiGHS over the pool).
    pub polish: bool,
}

/// How the timing MILP lets a vehicle wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// The paper's formulation (its Eqs. 5 to 9): a vehicle may only delay its start (VT_p).
    /// The two waypoints of a constraint with a positive gap then need two vehicles.
    StartDelay,
    /// The generalisation: a start delay plus a loiter at any constrained waypoint, so one
    /// vehicle may serve both ends of a constraint. Never worse than `StartDelay`.
    Loiter,
}

impl WaitMode {
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::StartDelay => "start_delay",
            WaitMode::Loiter => "loiter",
        }
    }
}

/// How conflicts between timed trajectories are resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Deconfliction {
    /// Report conflicts only.
    None,
    /// Delay the start of one vehicle of each conflicting pair until the pair is separated.
    Delay,
    /// Re-plan one trajectory of each conflicting pair so that it yields: it keeps a separation
    /// behind the other along the other's heading through the encounter (slowing down where
    /// needed); what cannot be re-planned falls back to delays.
    Redesign,
    /// Give conflicting vehicles different altitude layers `altitude_step` apart.
    Altitude,
}

impl Deconfliction {
    pub fn as_str(self) -> &'static str {
        match self {
            Deconfliction::None => "none",
            Deconfliction::Delay => "delay",
            Deconfliction::Redesign => "redesign",
            Deconfliction::Altitude => "altitude",
        }
    }
}

/// Options of the detailed-trajectory stage (loops A and B). Defaults in `io::scenario_file`.
#[derive(Debug, Clone, PartialEq)]
pub struct DetailConfig {
    /// Time step of the trajectories (seconds); `None` = the longest estimated completion
    /// time / 100.
    pub dt: Option<f64>,
    /// Minimum distance between any two vehicles (metres); `None` = no separation check.
    pub separation: Option<f64>,
    pub deconfliction: Deconfliction,
    /// Vertical distance between altitude layers (metres); `None` = `separation`.
    pub altitude_step: Option<f64>,
    /// Loop A runs when a detailed completion time differs from its estimate by more than this
    /// fraction.
    pub replan_tolerance: f64,
    /// How many of the best allocations loop A re-evaluates with detailed times.
    pub replan_candidates: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub id: String,
    pub start: Point,
    /// Maximum (cruise) speed, metres per second, > 0.
    pub speed: f64,
    /// Waypoint types this vehicle can serve; `None` = every type.
    pub capabilities: Option<Vec<String>>,
    pub dynamics: Dynamics,
    /// Velocity at the start (east, north, m/s): zero in files, the reported one in the bridge.
    pub velocity: Point,
}

/// What a vehicle's airframe allows; used by the detailed trajectories.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// Largest acceleration (m/s²), > 0.
    pub max_accel: f64,
    /// Fixed-wing: the tightest turn radius (metres); `None` = a multirotor that may hover.
    pub min_turn_radius: Option<f64>,
}

/// ArduCopter's default waypoint acceleration (WPNAV_ACCEL = 250 cm/s²).
pub const DEFAULT_MAX_ACCEL: f64 = 2.5;

impl Default for Dynamics {
    fn default() -> Self {
        Self {
            max_accel: DEFAULT_MAX_ACCEL,
            min_turn_radius: None,
        }
    }
}

impl Vehicle {
    /// A waypoint without a type may be served by anyone; a typed one needs the capability.
    pub fn can_serve(&self, waypoint: &Waypoint) -> bool {
        capability_allows(self.capabilities.as_deref(), waypoint.kind.as_deref())
    }
}

/// The capability rule: no capability list serves everything, an untyped waypoint is served by
/// everyone, otherwise the type must be in the list.
pub fn capability_allows(capabilities: Option<&[String]>, kind: Option<&str>) -> bool {
    match (capabilities, kind) {
        (None, _) | (_, None) => true,
        (Some(caps), Some(kind)) => caps.iter().any(|c| c == kind),
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    pub id: String,
    pub pos: Point,
    /// The waypoint's type (e.g. "strike", "recon"); `None` = any vehicle may serve it.
    pub kind: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    pub id: String,
    pub polygon: Polygon,
}

/// The earlier end of a timing constraint.
#[derive(Debug, Clone, PartialEq)]
pub enum TimingFirst {
    /// A waypoint of the scenario, by id.
    Waypoint(String),
    /// A fixed mission time (seconds), e.g. when the bridge replans after `first` was visited.
    At(f64),
}

/// "`first` is visited at least `gap` (and at most `max_gap`) before `then`".
#[derive(Debug, Clone, PartialEq)]
pub struct TimingConstraint {
    /// How the constraint is named in messages (e.g. "timing 1 (wp4 -> wp1)").
    pub label: String,
    pub first: TimingFirst,
    /// A waypoint id.
    pub then: String,
    pub gap: f64,
    pub max_gap: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub planner: PlannerConfig,
    pub vehicles: Vec<Vehicle>,
    pub waypoints: Vec<Waypoint>,
    pub zones: Vec<Zone>,
    pub timing: Vec<TimingConstraint>,
    /// The operating area (an inclusion geofence): every start, waypoint and leg lies inside
    /// it, at least `margin` from its edge; `None` = unbounded.
    pub area: Option<Polygon>,
}
