//! Every decision the bridge takes, as plain data. `io::events` writes them as JSON lines.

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
        trigger: String,
        vehicles: Vec<(String, Vec<String>)>,
        mission_time: f64,
        objective: f64,
        solve_ms: f64,
        latency_ms: f64,
    },
    PlanFailed {
        trigger: String,
        reason: String,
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
    },
    VehicleReturned {
        vehicle: String,
    },
    Replan {
        trigger: String,
        latency_ms: f64,
    },
    AllTargetsVisited {
        mission_time: f64,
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
            EventKind::UploadStarted { .. } => "upload_started",
            EventKind::UploadDone { .. } => "upload_done",
            EventKind::UploadFailed { .. } => "upload_failed",
            EventKind::CommandFailed { .. } => "command_failed",
            EventKind::MissionStarted { .. } => "mission_started",
            EventKind::TargetReached { .. } => "target_reached",
            EventKind::VehicleLost { .. } => "vehicle_lost",
            EventKind::VehicleReturned { .. } => "vehicle_returned",
            EventKind::Replan { .. } => "replan",
            EventKind::AllTargetsVisited { .. } => "all_targets_visited",
            EventKind::LinkError { .. } => "link_error",
            EventKind::VehicleBlocked { .. } => "vehicle_blocked",
            EventKind::FenceReceived { .. } => "fence_received",
            EventKind::TargetsReceived { .. } => "targets_received",
            EventKind::TargetBlocked { .. } => "target_blocked",
        }
    }
}
