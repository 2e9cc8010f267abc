//! The default of every optional key that has one, written once: `planner.rs` and `bridge.rs`
//! apply these constants, README's scenario and fleet file examples show them to users, and a
//! unit test (`tests/defaults.rs`) checks README against them and that writing a default out
//! changes nothing. Defined elsewhere: `max_accel` ([`crate::scenario::DEFAULT_MAX_ACCEL`]),
//! `[bridge] system_id` ([`crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID`]) and the `replan_*` keys
//! ([`crate::plan::replan::ReplanConfig`]'s `Default`). Keys whose absence means "not set"
//! (`n_max`, `t_max`, `iterations`, `dt`, `separation`, `altitude_step`, `min_turn_radius`,
//! `accept_unknown`, `target_type`, `operators`, `tlog`, `state`) have no constant: README says
//! what leaving each out means.

/// `[planner] margin`: no clearance kept from the zones.
pub const DEFAULT_MARGIN: f64 = 0.0;
/// `[planner] every_vehicle_used`: a vehicle may stay home.
pub const DEFAULT_EVERY_VEHICLE_USED: bool = false;
/// `[planner] return_to_start`: paths end at their last waypoint.
pub const DEFAULT_RETURN_TO_START: bool = false;
/// Default relative MIP gap: small enough that "optimal" means optimal for our sizes.
pub const DEFAULT_MIP_GAP: f64 = 1e-6;
/// Default wall-clock limit of a whole plan.
pub const DEFAULT_TIME_LIMIT_S: f64 = 30.0;
/// `[planner] method`: the engine chosen by the problem's size.
pub const DEFAULT_METHOD: &str = "auto";
/// Default column budget of the exact engine (see ARCHITECTURE.md "Column budget": about
/// 1 KB per column from enumeration to the solved MILP, so the exact path peaks near 300 MB).
pub const DEFAULT_MAX_COLUMNS: usize = 300_000;
/// `[planner] seed`: the seed of the large-scale search.
pub const DEFAULT_SEED: u64 = 0;
/// Default number of search iterations without a better plan after which the search stops
/// (0 = never stop on a stall).
pub const DEFAULT_STALL_ITERATIONS: u64 = 20_000;
/// Default number of distinct routes the search keeps for the set-partitioning polish.
pub const DEFAULT_POOL_SIZE: usize = 20_000;
/// `[planner] polish`: the set-partitioning polish runs over the pool.
pub const DEFAULT_POLISH: bool = true;
/// Default chord angle for rounded corners of inflated zones.
pub const DEFAULT_ARC_STEP_DEG: f64 = 15.0;
/// `[planner] wait`: vehicles may wait at constrained waypoints (never worse than start delays).
pub const DEFAULT_WAIT: &str = "loiter";
/// `[planner] trajectories`: the detailed stage runs.
pub const DEFAULT_TRAJECTORIES: bool = true;
/// `[planner] deconflict`: conflicts are resolved by delaying a start.
pub const DEFAULT_DECONFLICT: &str = "delay";
/// Default relative difference between detailed and estimated times that triggers loop A.
pub const DEFAULT_REPLAN_TOLERANCE: f64 = 0.05;
/// `[planner] replan_candidates`: allocations loop A judges with detailed times.
pub const DEFAULT_REPLAN_CANDIDATES: usize = 3;

/// `[bridge] signing` (and a link's own): links neither sign nor check signatures.
pub const DEFAULT_SIGNING: &str = "off";
/// `[bridge] heartbeat_timeout_s`: tolerates one lost heartbeat, not two in a row.
pub const DEFAULT_HEARTBEAT_TIMEOUT_S: f64 = 3.0;
/// `[bridge] unheard_flight_s`: how long a lost vehicle may fly its mission unheard.
pub const DEFAULT_UNHEARD_FLIGHT_S: f64 = 5.0;
/// `[bridge] withhold_s`: how long a lost vehicle's reachable targets wait for it.
pub const DEFAULT_WITHHOLD_S: f64 = 30.0;
/// `[bridge] withhold_until`: withheld targets go back once the lost vehicle's reach is flown
/// past.
pub const DEFAULT_WITHHOLD_UNTIL: &str = "flown_past";
/// `[bridge] replan_settle_s`: long enough for losses detected together (vehicles killed at
/// once, whose last frames were sent in the same burst), short against any replan budget.
pub const DEFAULT_REPLAN_SETTLE_S: f64 = 0.3;
/// `[bridge] startup_timeout_s`: long enough for freshly booted PX4s, which report no position
/// for about 30 s (research notes 9.2); vehicles heard later join at a replan.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 60.0;
/// `[bridge] altitude_m`: the mission altitude above home.
pub const DEFAULT_ALTITUDE_M: f64 = 30.0;
/// `[bridge] on_finish`: vehicles return to launch.
pub const DEFAULT_ON_FINISH: &str = "rtl";
/// `[bridge] start`: vehicles are armed, take off and start after the upload.
pub const DEFAULT_START: bool = true;
/// `[bridge] upload_fence`: the zones are uploaded as an exclusion fence.
pub const DEFAULT_UPLOAD_FENCE: bool = true;
/// `[bridge] step_timeout_s`: the mission and command protocols' step timeout.
pub const DEFAULT_STEP_TIMEOUT_S: f64 = 1.5;
/// `[bridge] retries`: retries per protocol step.
pub const DEFAULT_RETRIES: u32 = 5;
/// `[bridge] operator_may_clear`: an empty operator fence keeps the configured zones.
pub const DEFAULT_OPERATOR_MAY_CLEAR: bool = false;
/// `[bridge] link_stats_s`: the period of the `link_stats` events.
pub const DEFAULT_LINK_STATS_S: f64 = 10.0;
/// `[bridge] max_fence_vertices`: a fence of 1,000 vertices kept the bridge planning for over a
/// minute; 500 leaves room for detailed zones and bounds the work of one upload.
pub const DEFAULT_MAX_FENCE_VERTICES: i64 = 500;
/// `[bridge] attempts`: refused upload or arming attempts before a vehicle is given up.
pub const DEFAULT_ATTEMPTS: u32 = 8;
/// `[bridge] backoff_s`: the back-off after a refusal, times the attempt.
pub const DEFAULT_BACKOFF_S: f64 = 0.5;
/// `[bridge] arm_timeout_s`: how long a vehicle that refuses arming is asked again (ArduCopter
/// refuses for seconds after boot, longer on a loaded machine: research notes 9.1).
pub const DEFAULT_ARM_TIMEOUT_S: f64 = 60.0;
/// `[bridge] arm_retry_s`: the pause between arming attempts while the vehicle refuses.
pub const DEFAULT_ARM_RETRY_S: f64 = 1.0;
/// `[bridge] replan`: local repair, then sub-team, then full, while `replan_budget_s` lasts.
pub const DEFAULT_REPLAN: &str = "auto";

/// Largest `[bridge]` duration (s) or distance (m): a million (over eleven days, 1000 km).
pub const MAX_BRIDGE_VALUE: f64 = 1e6;
