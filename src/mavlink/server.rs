//! Vehicle side of the mission protocol as a sans-IO state machine: accepts uploads of
//! MISSION, FENCE and RALLY plans (requesting each item in turn, resending requests on silence
//! and cancelling after the retries), serves downloads, clears. Used by the simulated vehicles
//! and by the bridge, which accepts fences and targets from an operator's ground station.
//!
//! Autopilots' conventions are options: items requested with the legacy MISSION_REQUEST (40)
//! (ArduPilot always, PX4 for seq 0), seq 0 of a mission reported as home on download and uploads
//! refused with NO_SPACE for a while after boot (ArduPilot), the active item reported `current`
//! (PX4). Owners that store items in their own form rewrite them through `items_mut`.

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use super::dialect::{self, MavMissionResult};
use super::items::MissionItem;
use super::{Endpoint, MissionKind, Msg, RetryConfig};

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
    /// Largest plan accepted; a MISSION_COUNT above it is answered NO_SPACE at once.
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
}

#[derive(Debug)]
struct Receiving {
    from: Endpoint,
    kind: MissionKind,
    count: u16,
    items: Vec<MissionItem>,
    deadline: Instant,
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
    pub fn new(cfg: ServerConfig) -> Self {
        Self {
            cfg,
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

    /// The stored plan of a kind, for an owner that stores items in its own form (simulated
    /// autopilots normalise what they were sent, as the real ones do).
    pub fn items_mut(&mut self, kind: MissionKind) -> Option<&mut Vec<MissionItem>> {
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
            self.queue.push_back(ack(from, kind.to_mav(), result, 0));
        }
    }

    fn slot(&self, from: Endpoint) -> Option<usize> {
        self.receiving.iter().position(|r| r.from == from)
    }

    /// A complete upload: decided by the owner, or stored at once.
    fn complete(&mut self, from: Endpoint, kind: MissionKind, items: Vec<MissionItem>) {
        if self.cfg.confirm_uploads {
            self.awaiting
                .retain(|(f, k, _)| !(*f == from && *k == kind));
            self.awaiting.push((from, kind, items.clone()));
            self.events
                .push_back(ServerEvent::UploadReceived { kind, from, items });
        } else {
            self.commit(from, kind, items);
        }
    }

    // MISSION_REQUEST is deprecated but is what ArduPilot sends and still must be served.
    #[allow(deprecated)]
    pub fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        match msg {
            Msg::MISSION_COUNT(c) if self.cfg.me.accepts(c.target_system, c.target_component) => {
                if let Some(kind) = MissionKind::from_mav(c.mission_type) {
                    self.on_count(from, kind, c.count, now);
                }
            }
            Msg::MISSION_ITEM_INT(it)
                if self.cfg.me.accepts(it.target_system, it.target_component) =>
            {
                if let Some(kind) = MissionKind::from_mav(it.mission_type) {
                    self.on_item(from, kind, MissionItem::from_data(it), now);
                }
            }
            Msg::MISSION_REQUEST_LIST(r)
                if self.cfg.me.accepts(r.target_system, r.target_component) =>
            {
                if let Some(kind) = MissionKind::from_mav(r.mission_type) {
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
            }
            Msg::MISSION_REQUEST_INT(r)
                if self.cfg.me.accepts(r.target_system, r.target_component) =>
            {
                if let Some(kind) = MissionKind::from_mav(r.mission_type) {
                    self.serve_item(from, kind, r.seq);
                }
            }
            Msg::MISSION_REQUEST(r) if self.cfg.me.accepts(r.target_system, r.target_component) => {
                if let Some(kind) = MissionKind::from_mav(r.mission_type) {
                    self.serve_item(from, kind, r.seq);
                }
            }
            Msg::MISSION_CLEAR_ALL(c)
                if self.cfg.me.accepts(c.target_system, c.target_component) =>
            {
                let kinds: Vec<MissionKind> = match MissionKind::from_mav(c.mission_type) {
                    Some(k) => vec![k],
                    None => vec![MissionKind::Mission, MissionKind::Fence, MissionKind::Rally],
                };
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
                self.queue.push_back(ack(
                    from,
                    c.mission_type,
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    0,
                ));
            }
            // A ground station cancelling its own upload.
            Msg::MISSION_ACK(a)
                if self.cfg.me.accepts(a.target_system, a.target_component)
                    && a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED =>
            {
                self.receiving.retain(|r| r.from != from);
            }
            _ => {}
        }
    }

    /// Re-requests items on silence; an upload silent through the retries is abandoned (a
    /// partial upload never holds a slot for long).
    pub fn handle_timeout(&mut self, now: Instant) {
        let mut k = 0;
        while k < self.receiving.len() {
            let r = &mut self.receiving[k];
            if now < r.deadline {
                k += 1;
                continue;
            }
            let (from, kind, seq) = (r.from, r.kind, r.items.len() as u16);
            if r.retries >= self.cfg.retry.retries {
                self.receiving.remove(k);
                self.queue.push_back(ack(
                    from,
                    kind.to_mav(),
                    MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    0,
                ));
                self.events
                    .push_back(ServerEvent::UploadAbandoned { kind, from });
                continue;
            }
            r.retries += 1;
            r.deadline = now + self.cfg.retry.step_timeout;
            self.request(from, kind, seq);
            k += 1;
        }
    }

    fn on_count(&mut self, from: Endpoint, kind: MissionKind, count: u16, now: Instant) {
        let busy = if self.cfg.per_sender {
            false
        } else {
            self.receiving.iter().any(|r| r.from != from)
        };
        if busy {
            // One transfer at a time; the same sender may restart its own.
            self.queue.push_back(ack(
                from,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_DENIED,
                0,
            ));
            return;
        }
        if self.refuse_uploads_until.is_some_and(|t| now < t) {
            self.queue.push_back(ack(
                from,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_NO_SPACE,
                0,
            ));
            return;
        }
        if count > self.cfg.max_items {
            self.queue.push_back(ack(
                from,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_NO_SPACE,
                0,
            ));
            self.events
                .push_back(ServerEvent::UploadTooLarge { kind, from, count });
            return;
        }
        // The same sender may restart its own upload.
        self.receiving.retain(|r| r.from != from);
        if count == 0 {
            self.complete(from, kind, Vec::new());
            return;
        }
        self.receiving.push(Receiving {
            from,
            kind,
            count,
            items: Vec::with_capacity(usize::from(count)),
            deadline: now + self.cfg.retry.step_timeout,
            retries: 0,
        });
        self.request(from, kind, 0);
    }

    fn on_item(&mut self, from: Endpoint, kind: MissionKind, item: MissionItem, now: Instant) {
        let slot = self.slot(from).filter(|&k| self.receiving[k].kind == kind);
        let Some(r) = slot.map(|k| &mut self.receiving[k]) else {
            // The final ACK was lost and the sender repeated its last item: acknowledge again.
            if let Some((f, k, count)) = self.last_completed {
                if f == from && k == kind && u32::from(item.seq) + 1 == u32::from(count) {
                    let id = self.plans.get(&kind).map_or(0, |p| p.opaque_id);
                    self.queue.push_back(ack(
                        from,
                        kind.to_mav(),
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                        id,
                    ));
                }
            }
            return;
        };
        let expected = r.items.len() as u16;
        if item.seq != expected {
            // Out of order or a duplicate: ask again for the one we need.
            self.request(from, kind, expected);
            return;
        }
        r.items.push(item);
        r.retries = 0;
        r.deadline = now + self.cfg.retry.step_timeout;
        if r.items.len() == usize::from(r.count) {
            let items = std::mem::take(&mut r.items);
            self.receiving.retain(|r| r.from != from);
            self.complete(from, kind, items);
        } else {
            self.request(from, kind, expected + 1);
        }
    }

    fn commit(&mut self, from: Endpoint, kind: MissionKind, items: Vec<MissionItem>) {
        let opaque_id = plan_id(&items);
        let n = items.len();
        self.last_completed = Some((from, kind, n as u16));
        self.plans.insert(kind, Stored { items, opaque_id });
        self.queue.push_back(ack(
            from,
            kind.to_mav(),
            MavMissionResult::MAV_MISSION_ACCEPTED,
            opaque_id,
        ));
        self.events.push_back(ServerEvent::PlanReplaced {
            kind,
            from,
            items: n,
        });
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
            self.queue.push_back(ack(
                to,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                0,
            ));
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
}

fn ack(
    to: Endpoint,
    mission_type: dialect::MavMissionType,
    result: MavMissionResult,
    opaque_id: u32,
) -> Msg {
    Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
        target_system: to.system,
        target_component: to.component,
        mavtype: result,
        mission_type,
        opaque_id,
    })
}

/// A plan id (FNV-1a over the items' fields), like PX4's CRC32 opaque id: equal plans, equal ids.
fn plan_id(items: &[MissionItem]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    };
    for it in items {
        eat(&it.seq.to_le_bytes());
        eat(&it.command.to_le_bytes());
        eat(&[it.frame, it.current, it.autocontinue]);
        for p in [it.param1, it.param2, it.param3, it.param4, it.z] {
            eat(&p.to_le_bytes());
        }
        eat(&it.x.to_le_bytes());
        eat(&it.y.to_le_bytes());
    }
    if items.is_empty() {
        0
    } else {
        h.max(1)
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use super::*;
    use crate::mavlink::items::CMD_NAV_WAYPOINT;
    use crate::mavlink::transfer::{Download, Outcome, Transfer, Upload};

    const GCS: Endpoint = Endpoint::new(245, 190);
    const VEHICLE: Endpoint = Endpoint::new(3, 1);
    const RETRY: RetryConfig = RetryConfig {
        step_timeout: Duration::from_millis(1500),
        retries: 5,
    };

    fn server(legacy: bool) -> MissionServer {
        MissionServer::new(ServerConfig {
            me: VEHICLE,
            retry: RETRY,
            requests: if legacy {
                ItemRequests::Legacy
            } else {
                ItemRequests::Int
            },
            home_slot: legacy,
            confirm_uploads: false,
            per_sender: false,
            max_items: u16::MAX,
        })
    }

    /// Runs a client engine against the server until it ends, delivering everything.
    fn run(client: &mut impl Transfer, server: &mut MissionServer, now: Instant) {
        for _ in 0..10_000 {
            let mut moved = false;
            while let Some(m) = client.poll_transmit() {
                server.handle_message(GCS, &m, now);
                moved = true;
            }
            while let Some(m) = server.poll_transmit() {
                client.handle_message(VEHICLE, &m, now);
                moved = true;
            }
            if client.outcome().is_some() || !moved {
                return;
            }
        }
    }

    fn items(n: u16) -> Vec<MissionItem> {
        (0..n)
            .map(|i| MissionItem::global(i, CMD_NAV_WAYPOINT, i32::from(i) * 1000, 7, 20.0))
            .collect()
    }

    #[test]
    fn upload_then_download_round_trips_for_mission_and_fence() {
        for legacy in [false, true] {
            let t0 = Instant::now();
            let mut s = server(legacy);
            for kind in [MissionKind::Mission, MissionKind::Fence] {
                let mut up = Upload::new(GCS, VEHICLE, kind, items(12), RETRY, t0);
                run(&mut up, &mut s, t0);
                assert!(
                    matches!(up.outcome(), Some(Ok(Outcome::Accepted { opaque_id })) if *opaque_id != 0)
                );
                assert_eq!(s.items(kind), &items(12)[..]);
                let mut down = Download::new(GCS, VEHICLE, kind, RETRY, t0);
                run(&mut down, &mut s, t0);
                let Some(Ok(Outcome::Items(got))) = down.outcome() else {
                    panic!("{:?}", down.outcome())
                };
                if legacy && kind == MissionKind::Mission {
                    // Seq 0 reads back as home, 0,0 before home is set.
                    assert_eq!((got[0].x, got[0].y), (0, 0));
                    assert_eq!(&got[1..], &items(12)[1..]);
                } else {
                    assert_eq!(got, &items(12));
                }
            }
            assert!(matches!(
                s.poll_event(),
                Some(ServerEvent::PlanReplaced {
                    kind: MissionKind::Mission,
                    items: 12,
                    ..
                })
            ));
        }
    }

    #[test]
    fn early_uploads_are_refused_with_no_space() {
        let t0 = Instant::now();
        let mut s = server(true);
        s.refuse_uploads_until(t0 + Duration::from_secs(1));
        let mut up = Upload::new(GCS, VEHICLE, MissionKind::Mission, items(3), RETRY, t0);
        run(&mut up, &mut s, t0);
        assert_eq!(up.outcome().unwrap().clone().unwrap_err().denial(), Some(4));
        let later = t0 + Duration::from_secs(2);
        let mut up = Upload::new(GCS, VEHICLE, MissionKind::Mission, items(3), RETRY, later);
        run(&mut up, &mut s, later);
        assert!(matches!(up.outcome(), Some(Ok(_))));
    }

    #[test]
    fn a_second_sender_is_denied_during_an_upload_and_silence_cancels_it() {
        let t0 = Instant::now();
        let mut s = server(false);
        let count = |to_type| {
            Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
                count: 2,
                target_system: VEHICLE.system,
                target_component: 0,
                mission_type: to_type,
                opaque_id: 0,
            })
        };
        s.handle_message(
            GCS,
            &count(dialect::MavMissionType::MAV_MISSION_TYPE_MISSION),
            t0,
        );
        assert!(
            matches!(s.poll_transmit(), Some(Msg::MISSION_REQUEST_INT(r)) if r.seq == 0 && r.target_system == 245)
        );
        let other = Endpoint::new(255, 190);
        s.handle_message(
            other,
            &count(dialect::MavMissionType::MAV_MISSION_TYPE_MISSION),
            t0,
        );
        assert!(
            matches!(s.poll_transmit(), Some(Msg::MISSION_ACK(a)) if a.mavtype == MavMissionResult::MAV_MISSION_DENIED && a.target_system == 255)
        );
        let mut requests = 0;
        while let Some(d) = s.poll_timeout() {
            s.handle_timeout(d);
            while let Some(m) = s.poll_transmit() {
                match m {
                    Msg::MISSION_REQUEST_INT(_) => requests += 1,
                    Msg::MISSION_ACK(a) => {
                        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED)
                    }
                    other => panic!("{other:?}"),
                }
            }
        }
        assert_eq!(requests, RETRY.retries);
        assert!(!s.is_receiving());
    }

    #[test]
    fn messages_for_other_systems_are_ignored() {
        let t0 = Instant::now();
        let mut s = server(false);
        let list = Msg::MISSION_REQUEST_LIST(dialect::MISSION_REQUEST_LIST_DATA {
            target_system: 4,
            target_component: 1,
            mission_type: dialect::MavMissionType::MAV_MISSION_TYPE_MISSION,
        });
        s.handle_message(GCS, &list, t0);
        assert!(s.poll_transmit().is_none());
    }
}
