//! Every decision the bridge takes, as plain data. Each kind is described twice, here and
//! nowhere else: as data (`EventKind::describe`: its name and typed fields, which
//! `io::events` writes as the JSON line without naming any kind) and for people (`Display`,
//! the summary line). A pipeline's event is logged as it is (`EventKind::Pipeline`).
//!
//! Owns the vocabulary of what the bridge reports. May not touch serde, files or the clock: the
//! core stamps each event with its `now`, and `io::events` writes it.

use std::time::Duration;

use value::{described, fields, list};
pub use value::{Description, Field, Value};

pub use super::pipeline::PipelineEvent;
pub use crate::mavlink::autopilot::Hold;
pub use crate::mavlink::MissionKind;
pub use crate::plan::replan::Tier;

mod value;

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
    /// The longer search that follows a quick plan (the start-up plan within
    /// `startup_plan_s`, or a replan's local repair) found better routes.
    Improved,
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
    /// It would have flown past them by now (`withhold_until = "flown_past"`).
    FlownPast,
}

impl Release {
    pub fn as_str(self) -> &'static str {
        match self {
            Release::Heard => "heard",
            Release::Expired => "expired",
            Release::FlownPast => "flown_past",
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
            Trigger::Improved => write!(f, "improved"),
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
    /// A plan applied: why, who flies what, its estimated mission time and J, the planner's
    /// own time (`solve_ms`), the time to build or reuse its geometry (`geometry_ms`), and the
    /// time from the request to its missions built (`latency_ms`).
    Plan {
        trigger: Trigger,
        vehicles: Vec<(String, Vec<String>)>,
        mission_time: f64,
        objective: f64,
        solve_ms: f64,
        geometry_ms: f64,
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
    /// What a vehicle's pipeline reports, as it reports it: `upload_started`, `upload_done`
    /// (`verified` when the plan read back equals the upload), `upload_failed`,
    /// `command_failed`, `mission_started`, `vehicle_held`. The bridge acts on the others
    /// instead of logging them (`PipelineEvent::describe`).
    Pipeline {
        vehicle: String,
        event: PipelineEvent,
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
    /// plan) and of the chosen ones, the vehicles sent a new mission (re-uploaded; not those
    /// that fly on or already hold theirs), and every tier tried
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

/// A duration as the events write it, in milliseconds.
fn millis(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

impl EventKind {
    /// The event's name (`vehicle_lost`: the JSON line's `event`, the summary line's second
    /// column).
    pub fn name(&self) -> &'static str {
        self.describe().name
    }

    /// The event as data, its one description besides `Display`: `io::events` writes it as
    /// the JSON line (keys sorted there, with `t` and `event`).
    pub fn describe(&self) -> Description<'_> {
        match self {
            Self::VehicleDiscovered {
                vehicle,
                system,
                autopilot,
            } => described!("vehicle_discovered";
                "vehicle" => vehicle, "system_id" => *system, "autopilot" => autopilot),
            Self::VehicleIgnored { system } => {
                described!("vehicle_ignored"; "system_id" => *system)
            }
            Self::VehicleMissing { vehicle } => described!("vehicle_missing"; "vehicle" => vehicle),
            Self::Plan {
                trigger,
                vehicles,
                mission_time,
                objective,
                solve_ms,
                geometry_ms,
                latency_ms,
            } => described!("plan";
                "trigger" => trigger.to_string(),
                "assignments" => list(vehicles.iter().map(|(v, t)| Value::Record(
                    fields!["vehicle" => v, "targets" => t]))),
                "mission_time" => *mission_time, "objective" => *objective,
                "solve_ms" => *solve_ms, "geometry_ms" => *geometry_ms,
                "latency_ms" => *latency_ms),
            Self::PlanFailed { trigger, reason } => {
                described!("plan_failed"; "trigger" => trigger.to_string(), "reason" => reason)
            }
            Self::PlanSuperseded { trigger, by } => described!("plan_superseded";
                "trigger" => trigger.to_string(), "by" => by.to_string()),
            Self::Pipeline { vehicle, event } => {
                let mut d = event.describe();
                d.fields.insert(0, ("vehicle", vehicle.into()));
                d
            }
            Self::TargetReached { vehicle, target } => {
                described!("target_reached"; "vehicle" => vehicle, "target" => target)
            }
            Self::VehicleLost {
                vehicle,
                unvisited,
                withheld,
            } => described!("vehicle_lost";
                "vehicle" => vehicle, "unvisited" => unvisited, "withheld" => withheld),
            Self::WithheldReleased {
                vehicle,
                targets,
                reason,
            } => described!("withheld_released";
                "vehicle" => vehicle, "targets" => targets, "reason" => reason.as_str()),
            Self::VehicleReturned { vehicle } => {
                described!("vehicle_returned"; "vehicle" => vehicle)
            }
            Self::MissionIncomplete {
                vehicle,
                missing,
                at,
                reason,
            } => described!("mission_incomplete";
                "vehicle" => vehicle, "missing" => missing, "at" => at.as_str(),
                "reason" => reason),
            Self::VehicleLeftMission { vehicle, unvisited } => described!("vehicle_left_mission";
                "vehicle" => vehicle, "unvisited" => unvisited),
            Self::Replan {
                trigger,
                tier,
                latency_ms,
                objective_before,
                objective_after,
                touched,
                tried,
            } => described!("replan";
                "trigger" => trigger.to_string(), "tier" => tier.as_str(),
                "latency_ms" => *latency_ms, "j_before" => *objective_before,
                "j_after" => *objective_after, "vehicles_touched" => touched,
                "tiers_tried" => list(tried.iter().map(|(t, j, ms)| Value::Record(
                    fields!["tier" => t.as_str(), "j" => *j, "ms" => *ms])))),
            Self::AllTargetsVisited { mission_time } => {
                described!("all_targets_visited"; "mission_time" => *mission_time)
            }
            Self::Resuming { records, visited } => {
                described!("resuming"; "records" => *records, "visited" => *visited)
            }
            Self::VehicleResumed {
                vehicle,
                adopted,
                current_seq,
                counted,
                reason,
            } => described!("vehicle_resumed";
                "vehicle" => vehicle, "adopted" => *adopted, "current_seq" => *current_seq,
                "counted" => counted, "reason" => reason),
            Self::Resumed { adopted, open } => {
                described!("resumed"; "adopted" => adopted, "open" => open)
            }
            Self::FenceReceived { from_system, zones } => described!("fence_received";
                "from_system" => *from_system, "zones" => zones),
            Self::TargetsReceived {
                from_system,
                targets,
            } => described!("targets_received";
                "from_system" => *from_system, "targets" => targets),
            Self::TargetBlocked { target, reason } => {
                described!("target_blocked"; "target" => target, "reason" => reason)
            }
            Self::VehicleBlocked { vehicle, reason } => {
                described!("vehicle_blocked"; "vehicle" => vehicle, "reason" => reason)
            }
            Self::VehicleStatus {
                vehicle,
                severity,
                text,
            } => described!("vehicle_status";
                "vehicle" => vehicle, "severity" => *severity, "text" => text),
            Self::Operators { systems } => {
                described!("operators"; "systems" => list(systems.iter().copied()))
            }
            Self::OperatorRefused {
                system,
                component,
                link,
                what,
                result,
                reason,
            } => described!("operator_refused";
                "system_id" => *system, "component" => *component, "link" => *link,
                "what" => what, "result" => *result, "reason" => reason),
            Self::SpoofSuspected {
                vehicle,
                system,
                link,
                from,
                known,
                count,
            } => described!("spoof_suspected";
                "vehicle" => vehicle, "system_id" => *system, "link" => *link, "from" => from,
                "known" => known, "count" => *count),
            Self::LinkStats {
                link,
                frames,
                bad_crc,
                signed_ok,
                unsigned_accepted,
                unsigned_dropped,
                bad_signature,
                replayed,
            } => described!("link_stats";
                "link" => *link, "frames" => *frames, "bad_crc" => *bad_crc,
                "signed_ok" => *signed_ok, "unsigned_accepted" => *unsigned_accepted,
                "unsigned_dropped" => *unsigned_dropped, "bad_signature" => *bad_signature,
                "replayed" => *replayed),
            Self::LinkError { link, error } => {
                described!("link_error"; "link" => *link, "error" => error)
            }
        }
    }
}

impl PipelineEvent {
    /// The event as data, without the vehicle (`EventKind::Pipeline` adds it). The bridge logs
    /// `upload_started`, `upload_done`, `upload_failed`, `command_failed`, `mission_started` and
    /// `vehicle_held`; it acts on the others instead: `Accepted` and `Pointed` tell which
    /// mission the vehicle holds, `GaveUp` gives it up, `Incomplete` is `mission_incomplete`
    /// with the targets' names (here their indices).
    pub fn describe(&self) -> Description<'_> {
        match self {
            Self::UploadStarted { kind, items } => {
                described!("upload_started"; "mission_type" => kind.as_str(), "items" => *items)
            }
            Self::Accepted { kind } => {
                described!("upload_accepted"; "mission_type" => kind.as_str())
            }
            Self::Pointed { first_seq } => described!("mission_pointed"; "first_seq" => *first_seq),
            Self::UploadDone {
                kind,
                latency,
                verified,
            } => described!("upload_done";
                "mission_type" => kind.as_str(), "latency_ms" => millis(*latency),
                "verified" => *verified),
            Self::UploadFailed {
                kind,
                reason,
                attempt,
                final_attempt,
            } => described!("upload_failed";
                "mission_type" => kind.as_str(), "reason" => reason, "attempt" => *attempt,
                "final" => *final_attempt),
            Self::CommandFailed {
                command,
                reason,
                attempt,
                final_attempt,
            } => described!("command_failed";
                "command" => command, "result" => reason, "attempt" => *attempt,
                "final" => *final_attempt),
            Self::MissionStarted { first_seq } => {
                described!("mission_started"; "first_seq" => *first_seq)
            }
            Self::GaveUp => described!("gave_up";),
            Self::Incomplete { missing } => {
                described!("upload_incomplete"; "missing" => list(missing.iter().copied()))
            }
            Self::Held { hold, result } => {
                described!("vehicle_held"; "hold" => hold.as_str(), "result" => result)
            }
        }
    }
}

/// The summary of a pipeline's event for vehicle `vehicle` (its part of `EventKind`'s
/// `Display`).
fn pipeline_summary(vehicle: &str, event: &PipelineEvent) -> String {
    let giving_up = |last: bool| if last { " (giving up)" } else { "" };
    match event {
        PipelineEvent::UploadStarted { kind, items } => {
            format!("{vehicle}: {} of {items} items", kind.as_str())
        }
        PipelineEvent::Accepted { kind } => {
            format!("{vehicle}: {} accepted, reading it back", kind.as_str())
        }
        PipelineEvent::Pointed { first_seq } => format!("{vehicle} pointed at item {first_seq}"),
        PipelineEvent::UploadDone {
            kind,
            latency,
            verified,
        } => format!(
            "{vehicle}: {} accepted{} after {:.0} ms",
            kind.as_str(),
            if *verified {
                " and read back identical"
            } else {
                " (not read back)"
            },
            millis(*latency)
        ),
        PipelineEvent::UploadFailed {
            kind,
            reason,
            attempt,
            final_attempt,
        } => format!(
            "{vehicle}: {} attempt {attempt} failed: {reason}{}",
            kind.as_str(),
            giving_up(*final_attempt)
        ),
        PipelineEvent::CommandFailed {
            reason,
            attempt,
            final_attempt,
            ..
        } => format!(
            "{vehicle}: attempt {attempt}: {reason}{}",
            giving_up(*final_attempt)
        ),
        PipelineEvent::MissionStarted { first_seq } => format!("{vehicle} from item {first_seq}"),
        PipelineEvent::GaveUp => format!("{vehicle}: its mission never got flying; giving up"),
        PipelineEvent::Incomplete { missing } => format!(
            "{vehicle}: the mission read back lacks {} assigned target(s); not started",
            missing.len()
        ),
        PipelineEvent::Held { hold, result } => format!(
            "{vehicle} told to {} instead of its old mission: {result}",
            hold.as_str()
        ),
    }
}

/// The summary line's text of an event (what `mavfleet bridge` prints), after its time and
/// name: the one description of each event for people (`describe` is the one as data).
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
            Self::Pipeline { vehicle, event } => pipeline_summary(vehicle, event),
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
