//! Vehicle side of the mission protocol as a sans-IO state machine: accepts uploads of
//! MISSION, FENCE and RALLY plans (requesting each item in turn, resending requests on silence
//! and cancelling after the retries), serves downloads, clears. Used by the simulated vehicles
//! and by the bridge, which accepts fences and targets from an operator's ground station.
//!
//! Autopilots' conventions are options: items requested with the legacy MISSION_REQUEST (40)
//! (ArduPilot always, PX4 for seq 0), seq 0 of a mission reported as home on download and uploads
//! refused with NO_SPACE for a while after boot (ArduPilot), the active item reported `current`
//! (PX4); and each autopilot's answers to wrong, busy and oversized transfers, its capacity,
//! plan ids, retry timing, item checks and storage form ([`Rules`], `server/rules.rs`). The
//! upload side lives in `server/upload.rs`.
//!
//! Owns the vehicle side's state: the stored plan of each kind, the upload being received and
//! the checks [`Rules`] give it. May not touch the ground-station side (`transfer` is named only
//! by the tests), a link or the clock: it is fed messages and `now`, and which autopilot it
//! imitates is the `Rules` its owner passes (the protocol's reading by default).

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use super::dialect::{self, MavMissionResult, MavSeverity};
use super::items::MissionItem;
use super::{Endpoint, MavlinkVersion, MissionKind, Msg, RetryConfig};

mod rules;
mod upload;

pub use rules::{
    plan_crc32, plan_hash, ItemCheck, PlanCheck, PlanIds, Protocol, Refusal, Rules, StoredForm,
    Timing,
};

/// Which message asks for the next item of an upload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ItemRequests {
    /// MISSION_REQUEST_INT (51), as the spec asks.
    Int,
    /// The deprecated MISSION_REQUEST (40) for every item, as ArduPilot does.
    Legacy,
    /// MISSION_REQUEST for seq 0 and MISSION_REQUEST_INT after it, as PX4 v1.15 does.
    LegacyFirst,
}

/// Behaviour switches of a server.
#[derive(Debug, Clone, Copy)]
pub struct ServerConfig {
    pub me: Endpoint,
    pub retry: RetryConfig,
    pub requests: ItemRequests,
    /// The owner decides each completed upload (`ServerEvent::UploadReceived`, then
    /// `accept_upload` or `refuse_upload`) before it is acknowledged; otherwise it is stored
    /// and acknowledged at once, as an autopilot does.
    pub confirm_uploads: bool,
    /// One upload at a time per sender (a ground station among several); otherwise one at a
    /// time in all, and another sender is DENIED meanwhile (ArduPilot and PX4).
    pub per_sender: bool,
    /// Largest plan accepted; a MISSION_COUNT above it is answered NO_SPACE at once (the
    /// capacity of every kind unless [`Rules`] say otherwise).
    pub max_items: u16,
    /// Seq 0 of a mission is the home position on download (ArduPilot).
    pub home_slot: bool,
}

/// Something the owner of the server should know about.
#[derive(Debug, Clone, PartialEq)]
pub enum ServerEvent {
    /// A complete upload replaced the stored plan of this kind.
    PlanReplaced {
        kind: MissionKind,
        from: Endpoint,
        items: usize,
    },
    Cleared {
        kind: MissionKind,
    },
    /// An upload was abandoned after the retries (the sender was told).
    UploadAbandoned {
        kind: MissionKind,
        from: Endpoint,
    },
    /// A MISSION_COUNT above `max_items` was answered NO_SPACE.
    UploadTooLarge {
        kind: MissionKind,
        from: Endpoint,
        count: u16,
    },
    /// With `confirm_uploads`: a complete upload (or a clear, as no items) awaits the owner's
    /// decision.
    UploadReceived {
        kind: MissionKind,
        from: Endpoint,
        items: Vec<MissionItem>,
    },
    /// A STATUSTEXT the autopilot sends with an answer (ArduPilot "Need mavlink2 for item
    /// transfer", PX4 "Operation timeout"...), for the owner to send.
    Text {
        severity: MavSeverity,
        text: String,
    },
}

#[derive(Debug)]
struct Receiving {
    from: Endpoint,
    kind: MissionKind,
    count: u16,
    items: Vec<MissionItem>,
    /// When the next request is repeated or the upload given up, whichever is first.
    deadline: Instant,
    /// The last request sent (timing by silence) and the last item received.
    requested_at: Instant,
    heard_at: Instant,
    retries: u32,
}

#[derive(Debug, Default, Clone)]
struct Stored {
    items: Vec<MissionItem>,
    opaque_id: u32,
}

#[derive(Debug)]
pub struct MissionServer {
    cfg: ServerConfig,
    rules: Rules,
    plans: HashMap<MissionKind, Stored>,
    /// Uploads in progress (at most one per sender, or one in all).
    receiving: Vec<Receiving>,
    /// Complete uploads awaiting the owner's decision.
    awaiting: Vec<(Endpoint, MissionKind, Vec<MissionItem>)>,
    /// The last completed upload (sender, kind, count), to re-acknowledge a repeated last item.
    last_completed: Option<(Endpoint, MissionKind, u16)>,
    refuse_uploads_until: Option<Instant>,
    home: Option<(i32, i32, f32)>,
    /// The item reported with `current = 1` on download (PX4 marks its active item).
    reported_current: Option<(MissionKind, u16)>,
    queue: VecDeque<Msg>,
    events: VecDeque<ServerEvent>,
}

impl MissionServer {
    /// A server by the spec's rules (`cfg.max_items` for every kind, `cfg.retry`).
    pub fn new(cfg: ServerConfig) -> Self {
        Self::with_rules(cfg, Rules::spec(cfg.max_items, cfg.retry))
    }

    /// A server by an autopilot's rules.
    pub fn with_rules(cfg: ServerConfig, rules: Rules) -> Self {
        Self {
            cfg,
            rules,
            plans: HashMap::new(),
            receiving: Vec::new(),
            awaiting: Vec::new(),
            last_completed: None,
            refuse_uploads_until: None,
            home: None,
            reported_current: None,
            queue: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    pub fn rules(&self) -> &Rules {
        &self.rules
    }

    /// Uploads before `until` are refused with NO_SPACE (ArduPilot right after boot).
    pub fn refuse_uploads_until(&mut self, until: Instant) {
        self.refuse_uploads_until = Some(until);
    }

    /// The home position reported at seq 0 with `home_slot` (degE7, degE7, m).
    pub fn set_home(&mut self, lat_e7: i32, lon_e7: i32, alt_m: f32) {
        self.home = Some((lat_e7, lon_e7, alt_m));
    }

    /// The stored plan of a kind.
    pub fn items(&self, kind: MissionKind) -> &[MissionItem] {
        self.plans.get(&kind).map_or(&[], |p| &p.items)
    }

    /// The id of the stored plan of a kind (MISSION_CURRENT mission_id / fence_id /
    /// rally_points_id); 0 for none or when the rules keep no ids.
    pub fn opaque_id(&self, kind: MissionKind) -> u32 {
        self.plans.get(&kind).map_or(0, |p| p.opaque_id)
    }

    /// The stored plan of a kind, for tests that corrupt it (the storage form is the rules').
    #[cfg(test)]
    pub(crate) fn items_mut(&mut self, kind: MissionKind) -> Option<&mut Vec<MissionItem>> {
        self.plans.get_mut(&kind).map(|p| &mut p.items)
    }

    /// Downloads report `current = 1` on this item of this kind and 0 on every other item.
    pub fn report_current(&mut self, current: Option<(MissionKind, u16)>) {
        self.reported_current = current;
    }

    pub fn poll_transmit(&mut self) -> Option<Msg> {
        self.queue.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<ServerEvent> {
        self.events.pop_front()
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        self.receiving.iter().map(|r| r.deadline).min()
    }

    pub fn is_receiving(&self) -> bool {
        !self.receiving.is_empty()
    }

    /// Whether an upload of this kind is in progress (from anyone).
    pub fn is_receiving_kind(&self, kind: MissionKind) -> bool {
        self.receiving.iter().any(|r| r.kind == kind)
    }

    /// Stores an upload the owner accepts (`confirm_uploads`) and acknowledges it.
    pub fn accept_upload(&mut self, from: Endpoint, kind: MissionKind) {
        if let Some(k) = self
            .awaiting
            .iter()
            .position(|(f, k, _)| *f == from && *k == kind)
        {
            let (_, _, items) = self.awaiting.remove(k);
            self.commit(from, kind, items);
        }
    }

    /// Refuses an upload the owner rejects, with the MAV_MISSION_RESULT the sender is told;
    /// nothing stored changes.
    pub fn refuse_upload(&mut self, from: Endpoint, kind: MissionKind, result: MavMissionResult) {
        if let Some(k) = self
            .awaiting
            .iter()
            .position(|(f, k, _)| *f == from && *k == kind)
        {
            self.awaiting.remove(k);
            self.ack(from, kind.to_mav(), result, 0);
        }
    }

    /// A message as if it came in a MAVLink 2 frame.
    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        self.handle_frame(from, msg, MavlinkVersion::V2, now);
    }

    /// A message and the MAVLink version of the frame that carried it (ArduPilot refuses
    /// fence and rally transfers over MAVLink 1).
    // MISSION_REQUEST is deprecated but is what ArduPilot sends and still must be served.
    #[allow(deprecated)]
    pub fn handle_frame(
        &mut self,
        from: Endpoint,
        msg: &Msg,
        version: MavlinkVersion,
        now: Instant,
    ) {
        let Some((mission_type, ts, tc)) = mission_addressing(msg) else {
            return;
        };
        if !self.cfg.me.accepts(ts, tc) {
            return;
        }
        let kind = MissionKind::from_mav(mission_type);
        if let Some(kind) = kind {
            if self.needs_mavlink2(kind, msg, version) {
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Need mavlink2 for item transfer",
                );
                self.ack(
                    from,
                    mission_type,
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    0,
                );
                return;
            }
        }
        match (msg, kind) {
            (Msg::MISSION_COUNT(c), Some(kind)) => self.on_count(from, kind, c.count, now),
            (Msg::MISSION_ITEM_INT(it), Some(kind)) => {
                self.on_item(from, kind, MissionItem::from_data(it), now)
            }
            (Msg::MISSION_REQUEST_LIST(_), Some(kind)) => self.on_request_list(from, kind),
            (Msg::MISSION_REQUEST_INT(r), Some(kind)) => {
                self.on_request_item(from, kind, r.seq, true)
            }
            (Msg::MISSION_REQUEST(r), Some(kind)) => self.on_request_item(from, kind, r.seq, false),
            (Msg::MISSION_CLEAR_ALL(_), _) => self.on_clear(from, mission_type, kind),
            // A ground station cancelling its own upload (ArduPilot has no explicit cancel).
            (Msg::MISSION_ACK(a), _)
                if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
                    && self.rules.protocol != Protocol::ArduPilot =>
            {
                self.receiving.retain(|r| r.from != from);
            }
            _ => {}
        }
    }

    /// ArduPilot's `mavlink2_requirement_met`: transfers other than missions need MAVLink 2.
    #[allow(deprecated)]
    fn needs_mavlink2(&self, kind: MissionKind, msg: &Msg, version: MavlinkVersion) -> bool {
        self.rules.protocol == Protocol::ArduPilot
            && kind != MissionKind::Mission
            && version == MavlinkVersion::V1
            && matches!(
                msg,
                Msg::MISSION_COUNT(_)
                    | Msg::MISSION_REQUEST_LIST(_)
                    | Msg::MISSION_REQUEST_INT(_)
                    | Msg::MISSION_REQUEST(_)
            )
    }

    fn on_request_list(&mut self, from: Endpoint, kind: MissionKind) {
        match self.rules.protocol {
            // "someone is uploading a mission; reject fetching of points until done".
            Protocol::ArduPilot if self.is_receiving_kind(kind) => {
                self.ack(from, kind.to_mav(), MavMissionResult::MAV_MISSION_DENIED, 0);
                return;
            }
            Protocol::Px4 if self.is_receiving() => {
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    "Mission download request ignored, already active",
                );
                return;
            }
            _ => {}
        }
        let stored = self.plans.get(&kind).cloned().unwrap_or_default();
        self.queue
            .push_back(Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
                count: stored.items.len() as u16,
                target_system: from.system,
                target_component: from.component,
                mission_type: kind.to_mav(),
                opaque_id: stored.opaque_id,
            }));
    }

    fn on_request_item(&mut self, from: Endpoint, kind: MissionKind, seq: u16, int: bool) {
        // ArduPilot denies MISSION_REQUEST_INT during an upload of the kind; its handler of
        // the legacy MISSION_REQUEST does not check.
        if int && self.rules.protocol == Protocol::ArduPilot && self.is_receiving_kind(kind) {
            self.ack(from, kind.to_mav(), MavMissionResult::MAV_MISSION_DENIED, 0);
            return;
        }
        self.serve_item(from, kind, seq);
    }

    fn on_clear(
        &mut self,
        from: Endpoint,
        mission_type: dialect::MavMissionType,
        kind: Option<MissionKind>,
    ) {
        let kinds: Vec<MissionKind> = match kind {
            Some(k) => vec![k],
            None => vec![MissionKind::Mission, MissionKind::Fence, MissionKind::Rally],
        };
        match self.rules.protocol {
            // `success = success && !receiving`.
            Protocol::ArduPilot if kinds.iter().any(|&k| self.is_receiving_kind(k)) => {
                self.ack(from, mission_type, MavMissionResult::MAV_MISSION_ERROR, 0);
                return;
            }
            Protocol::Px4 if self.is_receiving() => {
                self.text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "WPM: IGN CLEAR CMD: Busy",
                );
                return;
            }
            _ => {}
        }
        if self.cfg.confirm_uploads {
            // A clear is an upload of nothing, for the owner to decide.
            for k in kinds {
                self.complete(from, k, Vec::new());
            }
            return;
        }
        for k in kinds {
            self.plans.remove(&k);
            self.events.push_back(ServerEvent::Cleared { kind: k });
        }
        self.ack(
            from,
            mission_type,
            MavMissionResult::MAV_MISSION_ACCEPTED,
            0,
        );
    }

    #[allow(deprecated)]
    fn request(&mut self, to: Endpoint, kind: MissionKind, seq: u16) {
        let legacy = match self.cfg.requests {
            ItemRequests::Int => false,
            ItemRequests::Legacy => true,
            ItemRequests::LegacyFirst => seq == 0,
        };
        let msg = if legacy {
            Msg::MISSION_REQUEST(dialect::MISSION_REQUEST_DATA {
                seq,
                target_system: to.system,
                target_component: to.component,
                mission_type: kind.to_mav(),
            })
        } else {
            Msg::MISSION_REQUEST_INT(dialect::MISSION_REQUEST_INT_DATA {
                seq,
                target_system: to.system,
                target_component: to.component,
                mission_type: kind.to_mav(),
            })
        };
        self.queue.push_back(msg);
    }

    fn serve_item(&mut self, to: Endpoint, kind: MissionKind, seq: u16) {
        let Some(mut item) = self
            .plans
            .get(&kind)
            .and_then(|p| p.items.get(usize::from(seq)))
            .copied()
        else {
            self.ack(
                to,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                0,
            );
            return;
        };
        if self.cfg.home_slot && kind == MissionKind::Mission && seq == 0 {
            let (lat, lon, alt) = self.home.unwrap_or((0, 0, 0.0));
            item.x = lat;
            item.y = lon;
            item.z = alt;
        }
        if let Some((k, _)) = self.reported_current.filter(|&(k, _)| k == kind) {
            item.current = u8::from(self.reported_current == Some((k, seq)));
        }
        if let Some(m) = item.to_msg(to, kind) {
            self.queue.push_back(m);
        }
    }

    fn ack(
        &mut self,
        to: Endpoint,
        mission_type: dialect::MavMissionType,
        result: MavMissionResult,
        opaque_id: u32,
    ) {
        self.queue
            .push_back(Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
                target_system: to.system,
                target_component: to.component,
                mavtype: result,
                mission_type,
                opaque_id,
            }));
    }

    fn text(&mut self, severity: MavSeverity, text: impl Into<String>) {
        self.events.push_back(ServerEvent::Text {
            severity,
            text: text.into(),
        });
    }
}

/// The mission type and target of a mission-protocol message; `None` for any other message.
#[allow(deprecated)]
fn mission_addressing(msg: &Msg) -> Option<(dialect::MavMissionType, u8, u8)> {
    Some(match msg {
        Msg::MISSION_COUNT(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_ITEM_INT(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_REQUEST_LIST(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_REQUEST_INT(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_REQUEST(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_CLEAR_ALL(m) => (m.mission_type, m.target_system, m.target_component),
        Msg::MISSION_ACK(m) => (m.mission_type, m.target_system, m.target_component),
        _ => return None,
    })
}

#[cfg(test)]
mod tests;
