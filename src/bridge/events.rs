//! Every decision the bridge takes, as plain data. `io::events` writes them as JSON lines.

pub use crate::plan::replan::Tier;
/// Why the bridge planned. Written `startup`, `vehicle_lost:<id>`, `vehicle_returned:<id>`,
/// `vehicle_joined:<id>`, `gave_up:<id>`, `left_mission:<id>`, `stale_mission:<id>`,
/// `fence_received`, `targets_received`, `resumed`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Trigger {
    Startup,
    VehicleLost(String),
    /// A lost vehicle is heard again while some open target has no live vehicle.
    VehicleReturned(String),
    /// A configured vehicle first heard after the startup plan, or heard again after it was
    /// given up.
    VehicleJoined(String),
    /// A vehicle refused its mission or its start too often.
    GaveUp(String),
    /// A vehicle stopped flying its mission (a failsafe, a pilot) with targets left on it.
    LeftMission(String),
    /// A vehicle's mission still holds a target that was reached meanwhile (by another
    /// vehicle, or by itself under the mission it held before).
    StaleMission(String),
    FenceReceived,
    TargetsReceived,
    /// A bridge resumed from its journal plans the work no vehicle is flying any more.
    Resumed,
    /// A lost vehicle was not heard again within `withhold_s`: the targets it might have
    /// reached unheard are planned.
    WithholdExpired(String),
    /// A vehicle's mission would not have flown targets its plan gave it (`MissionIncomplete`).
    MissionIncomplete(String),
}

/// Where a mission lacking an assigned target was caught.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IncompleteAt {
    /// Building it: its path does not pass the target; nothing was uploaded.
    Build,
    /// Its read-back: what was sent has no waypoint at the target; it was not started.
    Upload,
}

impl IncompleteAt {
    pub fn as_str(self) -> &'static str {
        match self {
            IncompleteAt::Build => "build",
            IncompleteAt::Upload => "upload",
        }
    }
}

/// Why withheld targets went back to the plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// The vehicle was heard again and said (or did not say in time) what it passed.
    Heard,
    /// `withhold_s` passed without it.
    Expired,
}

impl Release {
    pub fn as_str(self) -> &'static str {
        match self {
            Release::Heard => "heard",
            Release::Expired => "expired",
        }
    }
}

impl std::fmt::Display for Trigger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Trigger::Startup => write!(f, "startup"),
            Trigger::VehicleLost(v) => write!(f, "vehicle_lost:{v}"),
            Trigger::VehicleReturned(v) => write!(f, "vehicle_returned:{v}"),
            Trigger::VehicleJoined(v) => write!(f, "vehicle_joined:{v}"),
            Trigger::GaveUp(v) => write!(f, "gave_up:{v}"),
            Trigger::LeftMission(v) => write!(f, "left_mission:{v}"),
            Trigger::StaleMission(v) => write!(f, "stale_mission:{v}"),
            Trigger::FenceReceived => write!(f, "fence_received"),
            Trigger::TargetsReceived => write!(f, "targets_received"),
            Trigger::Resumed => write!(f, "resumed"),
            Trigger::WithholdExpired(v) => write!(f, "withhold_expired:{v}"),
            Trigger::MissionIncomplete(v) => write!(f, "mission_incomplete:{v}"),
        }
    }
}

/// One logged decision, `t` seconds after the bridge started.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t: f64,
    pub kind: EventKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    VehicleDiscovered {
        vehicle: String,
        system: u8,
        autopilot: String,
    },
    /// A system that is not in the fleet file (heard, ignored).
    VehicleIgnored {
        system: u8,
    },
    VehicleMissing {
        vehicle: String,
    },
    Plan {
        trigger: Trigger,
        vehicles: Vec<(String, Vec<String>)>,
        mission_time: f64,
        objective: f64,
        solve_ms: f64,
        latency_ms: f64,
    },
    PlanFailed {
        trigger: Trigger,
        reason: String,
    },
    /// A plan still being solved was overtaken by a newer trigger; its result will be dropped.
    PlanSuperseded {
        trigger: Trigger,
        by: Trigger,
    },
    UploadStarted {
        vehicle: String,
        kind: &'static str,
        items: usize,
    },
    /// Accepted; `verified` when the plan read back equals the upload.
    UploadDone {
        vehicle: String,
        kind: &'static str,
        latency_ms: f64,
        verified: bool,
    },
    UploadFailed {
        vehicle: String,
        kind: &'static str,
        reason: String,
        attempt: u32,
        final_attempt: bool,
    },
    CommandFailed {
        vehicle: String,
        command: String,
        result: String,
        attempt: u32,
        final_attempt: bool,
    },
    MissionStarted {
        vehicle: String,
        first_seq: u16,
    },
    TargetReached {
        vehicle: String,
        target: String,
    },
    VehicleLost {
        vehicle: String,
        unvisited: Vec<String>,
        /// Unvisited targets of the mission it holds that it may reach unheard: kept out of
        /// replans (`withhold`).
        withheld: Vec<String>,
    },
    /// A lost vehicle's withheld targets go back to the plans (those still unvisited).
    WithheldReleased {
        vehicle: String,
        targets: Vec<String>,
        reason: Release,
    },
    VehicleReturned {
        vehicle: String,
    },
    /// A vehicle's mission would not fly targets its plan assigned (`missing`): never started,
    /// the vehicle keeps no targets (holding if airborne), and the open work is planned again.
    MissionIncomplete {
        vehicle: String,
        missing: Vec<String>,
        at: IncompleteAt,
        reason: String,
    },
    /// A flying vehicle's HEARTBEAT says it left its mission's mode (a failsafe's RTL, a pilot)
    /// while targets of it are not known to be visited.
    VehicleLeftMission {
        vehicle: String,
        unvisited: Vec<String>,
    },
    /// A replan applied: its tier, the time from trigger to missions built, J of the routes
    /// being flown (on the new problem, open targets unserved; `None` without a previous
    /// plan) and of the chosen ones, the vehicles whose missions changed, and every tier tried
    /// (tier, its J or `None` when it gave nothing, milliseconds).
    Replan {
        trigger: Trigger,
        tier: Tier,
        latency_ms: f64,
        objective_before: Option<f64>,
        objective_after: f64,
        touched: Vec<String>,
        tried: Vec<(Tier, Option<f64>, f64)>,
    },
    AllTargetsVisited {
        mission_time: f64,
    },
    /// Restarted from the journal: `records` replayed, `visited` targets already done.
    Resuming {
        records: usize,
        visited: usize,
    },
    /// What a resumed bridge found a vehicle flying: `adopted` when it flies the mission the
    /// journal gave it (not re-uploaded, not restarted; `counted` are targets before its
    /// current item that the journal had not recorded), else why it is replanned.
    VehicleResumed {
        vehicle: String,
        adopted: bool,
        current_seq: Option<u16>,
        counted: Vec<String>,
        reason: String,
    },
    /// The resume is over: vehicles kept on their missions, targets planned anew.
    Resumed {
        adopted: Vec<String>,
        open: Vec<String>,
    },
    /// An operator uploaded a fence to the bridge: the new zone set.
    FenceReceived {
        from_system: u8,
        zones: Vec<String>,
    },
    /// An operator uploaded waypoints to the bridge: new targets.
    TargetsReceived {
        from_system: u8,
        targets: Vec<String>,
    },
    /// A target left out of a plan (inside a zone, or no vehicle can reach it); kept for later.
    TargetBlocked {
        target: String,
        reason: String,
    },
    /// A vehicle left out of a plan (its position is inside a zone).
    VehicleBlocked {
        vehicle: String,
        reason: String,
    },
    /// A STATUSTEXT from a fleet vehicle (e.g. why it refuses to arm).
    VehicleStatus {
        vehicle: String,
        /// MAV_SEVERITY name, lower case: "critical", "warning", "info", ...
        severity: &'static str,
        text: String,
    },
    /// A vehicle that was given up while flying is told to stop its old mission.
    VehicleHeld {
        vehicle: String,
        /// "loiter", "rtl" or "land" (after `[bridge] on_finish`).
        hold: &'static str,
        /// The COMMAND_ACK result, or why none came.
        result: String,
    },
    /// Who may change the plan (logged at start-up: none means operator uploads are refused).
    Operators {
        systems: Vec<u8>,
    },
    /// An upload or clear from a ground station was refused; nothing changed.
    OperatorRefused {
        system: u8,
        component: u8,
        link: usize,
        /// e.g. "fence upload", "mission clear".
        what: String,
        /// The MAV_MISSION_RESULT the sender was told.
        result: &'static str,
        reason: String,
    },
    /// Frames claiming a fleet vehicle came from another peer than the one it was discovered
    /// on, while that one still speaks; they were not taken as the vehicle's. Logged at the
    /// 1st, 10th, 100th, ... such frame of a vehicle.
    SpoofSuspected {
        vehicle: String,
        system: u8,
        link: usize,
        from: String,
        known: String,
        count: u64,
    },
    /// What a link decoded and what its signing accepted and dropped, so far (every
    /// `[bridge] link_stats_s` and when the bridge stops).
    LinkStats {
        link: usize,
        frames: u64,
        bad_crc: u64,
        signed_ok: u64,
        unsigned_accepted: u64,
        unsigned_dropped: u64,
        bad_signature: u64,
        replayed: u64,
    },
    /// A link failed and is being reopened.
    LinkError {
        link: usize,
        error: String,
    },
}

impl EventKind {
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::VehicleDiscovered { .. } => "vehicle_discovered",
            EventKind::VehicleIgnored { .. } => "vehicle_ignored",
            EventKind::VehicleMissing { .. } => "vehicle_missing",
            EventKind::Plan { .. } => "plan",
            EventKind::PlanFailed { .. } => "plan_failed",
            EventKind::PlanSuperseded { .. } => "plan_superseded",
            EventKind::UploadStarted { .. } => "upload_started",
            EventKind::UploadDone { .. } => "upload_done",
            EventKind::UploadFailed { .. } => "upload_failed",
            EventKind::CommandFailed { .. } => "command_failed",
            EventKind::MissionStarted { .. } => "mission_started",
            EventKind::TargetReached { .. } => "target_reached",
            EventKind::VehicleLost { .. } => "vehicle_lost",
            EventKind::VehicleReturned { .. } => "vehicle_returned",
            EventKind::WithheldReleased { .. } => "withheld_released",
            EventKind::MissionIncomplete { .. } => "mission_incomplete",
            EventKind::VehicleLeftMission { .. } => "vehicle_left_mission",
            EventKind::Replan { .. } => "replan",
            EventKind::AllTargetsVisited { .. } => "all_targets_visited",
            EventKind::Resuming { .. } => "resuming",
            EventKind::VehicleResumed { .. } => "vehicle_resumed",
            EventKind::Resumed { .. } => "resumed",
            EventKind::LinkError { .. } => "link_error",
            EventKind::VehicleBlocked { .. } => "vehicle_blocked",
            EventKind::FenceReceived { .. } => "fence_received",
            EventKind::TargetsReceived { .. } => "targets_received",
            EventKind::TargetBlocked { .. } => "target_blocked",
            EventKind::VehicleStatus { .. } => "vehicle_status",
            EventKind::VehicleHeld { .. } => "vehicle_held",
            EventKind::Operators { .. } => "operators",
            EventKind::OperatorRefused { .. } => "operator_refused",
            EventKind::SpoofSuspected { .. } => "spoof_suspected",
            EventKind::LinkStats { .. } => "link_stats",
        }
    }
}

/// The summary line's text of an event (what `mavfleet bridge` prints), after its time and
/// name: the one description of each event for people (the JSON line is `io::events`).
impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self {
            Self::VehicleDiscovered {
                vehicle,
                system,
                autopilot,
            } => format!("{vehicle} (system {system}, {autopilot})"),
            Self::VehicleIgnored { system } => format!("system {system} is not in the fleet file"),
            Self::VehicleMissing { vehicle } => {
                format!("{vehicle} did not report a position in time; planning without it")
            }
            Self::Plan {
                trigger,
                vehicles,
                mission_time,
                latency_ms,
                ..
            } => {
                let a: Vec<String> = vehicles
                    .iter()
                    .map(|(v, t)| {
                        format!(
                            "{v}: {}",
                            if t.is_empty() {
                                "-".into()
                            } else {
                                t.join(",")
                            }
                        )
                    })
                    .collect();
                format!("[{trigger}] est. mission time {mission_time:.1} s, planned in {latency_ms:.1} ms; {}", a.join("  "))
            }
            Self::PlanFailed { trigger, reason } => format!("[{trigger}] {reason}"),
            Self::PlanSuperseded { trigger, by } => {
                format!("[{trigger}] overtaken by {by}; its result will be dropped")
            }
            Self::UploadStarted {
                vehicle,
                kind,
                items,
            } => format!("{vehicle}: {kind} of {items} items"),
            Self::UploadDone {
                vehicle,
                kind,
                latency_ms,
                verified,
            } => format!(
                "{vehicle}: {kind} accepted{} after {latency_ms:.0} ms",
                if *verified {
                    " and read back identical"
                } else {
                    " (not read back)"
                }
            ),
            Self::UploadFailed {
                vehicle,
                kind,
                reason,
                attempt,
                final_attempt,
            } => {
                format!(
                    "{vehicle}: {kind} attempt {attempt} failed: {reason}{}",
                    if *final_attempt { " (giving up)" } else { "" }
                )
            }
            Self::CommandFailed {
                vehicle,
                result,
                attempt,
                final_attempt,
                ..
            } => {
                format!(
                    "{vehicle}: attempt {attempt}: {result}{}",
                    if *final_attempt { " (giving up)" } else { "" }
                )
            }
            Self::MissionStarted { vehicle, first_seq } => {
                format!("{vehicle} from item {first_seq}")
            }
            Self::TargetReached { vehicle, target } => format!("{target} by {vehicle}"),
            Self::VehicleLost {
                vehicle,
                unvisited,
                withheld,
            } => {
                let mut s = format!("{vehicle}; unvisited: {}", unvisited.join(","));
                if !withheld.is_empty() {
                    s += &format!("; withheld: {}", withheld.join(","));
                }
                s
            }
            Self::MissionIncomplete {
                vehicle,
                missing,
                at,
                reason,
            } => format!(
                "{vehicle}: not flown, lacks {} ({}: {reason}); replanning",
                missing.join(","),
                at.as_str()
            ),
            Self::WithheldReleased {
                vehicle,
                targets,
                reason,
            } => format!("{vehicle} ({}): {}", reason.as_str(), targets.join(",")),
            Self::VehicleReturned { vehicle } => vehicle.clone(),
            Self::VehicleLeftMission { vehicle, unvisited } => {
                format!("{vehicle}; unvisited: {}", unvisited.join(","))
            }
            Self::Replan {
                trigger,
                tier,
                latency_ms,
                objective_before,
                objective_after,
                touched,
                ..
            } => {
                let before = objective_before.map_or("-".into(), |j| format!("{j:.1}"));
                let who = if touched.is_empty() {
                    "no mission changed".to_string()
                } else {
                    format!("missions changed: {}", touched.join(","))
                };
                format!(
                    "{trigger}: {} in {latency_ms:.1} ms, J {before} -> {objective_after:.1}, {who}",
                    tier.as_str()
                )
            }
            Self::AllTargetsVisited { mission_time } => format!("after {mission_time:.1} s"),
            Self::Resuming { records, visited } => {
                format!("{records} journal records, {visited} targets visited")
            }
            Self::VehicleResumed {
                vehicle,
                adopted: true,
                current_seq,
                counted,
                ..
            } => format!(
                "{vehicle} kept on its mission at item {}{}",
                current_seq.map_or("?".into(), |s| s.to_string()),
                if counted.is_empty() {
                    String::new()
                } else {
                    format!("; passed meanwhile: {}", counted.join(","))
                }
            ),
            Self::VehicleResumed {
                vehicle, reason, ..
            } => format!("{vehicle} replanned: {reason}"),
            Self::Resumed { adopted, open } => format!(
                "kept {}; planning {}",
                if adopted.is_empty() { "none".into() } else { adopted.join(",") },
                if open.is_empty() { "nothing".into() } else { open.join(",") }
            ),
            Self::LinkError { link, error } => format!("link {link}: {error} (reopening)"),
            Self::FenceReceived { from_system, zones } => format!(
                "from system {from_system}: {} zone(s) {}",
                zones.len(),
                zones.join(",")
            ),
            Self::TargetsReceived {
                from_system,
                targets,
            } => format!("from system {from_system}: {}", targets.join(",")),
            Self::TargetBlocked { target, reason } => {
                format!("{target}: {reason} (kept for later)")
            }
            Self::VehicleBlocked { vehicle, reason } => {
                format!("{vehicle}: {reason} (left out of this plan)")
            }
            Self::VehicleStatus {
                vehicle,
                severity,
                text,
            } => format!("{vehicle} [{severity}] {text}"),
            Self::VehicleHeld {
                vehicle,
                hold,
                result,
            } => format!("{vehicle} told to {hold} instead of its old mission: {result}"),
            Self::Operators { systems } if systems.is_empty() => {
                "none configured: fence and target uploads are refused".into()
            }
            Self::Operators { systems } => {
                let list: Vec<String> = systems.iter().map(|s| s.to_string()).collect();
                format!("systems {} may upload fences and targets", list.join(", "))
            }
            Self::OperatorRefused {
                system,
                what,
                result,
                reason,
                ..
            } => format!("system {system}: {what} refused ({result}): {reason}"),
            Self::SpoofSuspected {
                vehicle,
                from,
                known,
                count,
                ..
            } => format!("{vehicle}: frame {count} from {from}, the vehicle is at {known}; ignored"),
            Self::LinkStats {
                link,
                frames,
                signed_ok,
                unsigned_dropped,
                bad_signature,
                replayed,
                ..
            } => format!(
                "link {link}: {frames} frames, {signed_ok} signed; dropped {unsigned_dropped} unsigned, \
                 {bad_signature} badly signed, {replayed} replayed"
            ),
        };
        f.write_str(&what)
    }
}

/// A short line for people: time, name, then what happened.
impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:8.2}s  {:<20} {}", self.t, self.kind.name(), self.kind)
    }
}
