//! Each autopilot's server rules, message by message, with explicit instants: ArduPilot's and
//! PX4's retry timing, wrong and busy transfers, downloads during uploads, MAVLink 1, capacity,
//! non-atomic missions, plan ids.
#![cfg(test)]

use std::time::Instant;

use super::*;
use crate::mavlink::items::CMD_NAV_WAYPOINT;

const GCS: Endpoint = Endpoint::new(245, 190);
const OTHER: Endpoint = Endpoint::new(255, 190);
const VEHICLE: Endpoint = Endpoint::new(3, 1);

fn rules(protocol: Protocol) -> Rules {
    let mut r = Rules::spec(10, RetryConfig::GROUND_STATION);
    r.protocol = protocol;
    match protocol {
        Protocol::ArduPilot => (r.timing, r.ids) = (Timing::ARDUPILOT, PlanIds::Zero),
        Protocol::Px4 => (r.timing, r.ids) = (Timing::PX4, PlanIds::Crc32),
        Protocol::Spec => {}
    }
    r
}

fn server(protocol: Protocol) -> MissionServer {
    let cfg = ServerConfig {
        me: VEHICLE,
        retry: RetryConfig::GROUND_STATION,
        requests: ItemRequests::Int,
        home_slot: false,
        confirm_uploads: false,
        per_sender: false,
        max_items: 10,
    };
    MissionServer::with_rules(cfg, rules(protocol))
}

fn count(kind: MissionKind, n: u16) -> Msg {
    Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
        count: n,
        target_system: VEHICLE.system,
        target_component: 1,
        mission_type: kind.to_mav(),
        opaque_id: 0,
    })
}

fn item(kind: MissionKind, seq: u16) -> Msg {
    let it = MissionItem::global(seq, CMD_NAV_WAYPOINT, i32::from(seq) * 100, 5, 10.0);
    it.to_msg(VEHICLE, kind).expect("a waypoint encodes")
}

fn list(kind: MissionKind) -> Msg {
    Msg::MISSION_REQUEST_LIST(dialect::MISSION_REQUEST_LIST_DATA {
        target_system: VEHICLE.system,
        target_component: 1,
        mission_type: kind.to_mav(),
    })
}

/// What the server sent, as (message name, seq or ack result, addressee).
fn out(s: &mut MissionServer) -> Vec<(&'static str, u32, u8)> {
    std::iter::from_fn(|| s.poll_transmit())
        .map(|m| match m {
            Msg::MISSION_REQUEST_INT(r) => ("request", u32::from(r.seq), r.target_system),
            Msg::MISSION_ACK(a) => ("ack", a.mavtype as u32, a.target_system),
            Msg::MISSION_COUNT(c) => ("count", u32::from(c.count), c.target_system),
            Msg::MISSION_ITEM_INT(i) => ("item", u32::from(i.seq), i.target_system),
            _ => ("other", 0, 0),
        })
        .collect()
}

fn texts(s: &mut MissionServer) -> Vec<String> {
    std::iter::from_fn(|| s.poll_event())
        .filter_map(|e| match e {
            ServerEvent::Text { text, .. } => Some(text),
            _ => None,
        })
        .collect()
}

/// Runs the server's timeouts until it has none, returning the seconds after `t0` of each
/// request and of the final acknowledgement.
fn silence(s: &mut MissionServer, t0: Instant) -> (Vec<f64>, Option<(f64, u32)>) {
    let (mut requests, mut end) = (Vec::new(), None);
    while let Some(d) = s.poll_timeout() {
        s.handle_timeout(d);
        let at = (d - t0).as_secs_f64();
        for (name, v, _) in out(s) {
            match name {
                "request" => requests.push(at),
                "ack" => end = Some((at, v)),
                _ => {}
            }
        }
    }
    (requests, end)
}

const CANCELLED: u32 = MavMissionResult::MAV_MISSION_OPERATION_CANCELLED as u32;

#[test]
fn ardupilot_re_requests_every_second_and_cancels_eight_seconds_after_the_last_item() {
    let t0 = Instant::now();
    let mut s = server(Protocol::ArduPilot);
    s.handle_message(GCS, &count(MissionKind::Fence, 3), t0);
    s.handle_message(GCS, &item(MissionKind::Fence, 0), t0);
    out(&mut s);
    let (requests, end) = silence(&mut s, t0);
    assert_eq!(requests, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
    assert_eq!(end, Some((8.0, CANCELLED)));
    assert_eq!(texts(&mut s), vec!["Fence upload timeout"]);
}

#[test]
fn px4_re_requests_every_250_ms_and_drops_the_upload_silently_after_5_s() {
    let t0 = Instant::now();
    let mut s = server(Protocol::Px4);
    s.handle_message(GCS, &count(MissionKind::Mission, 3), t0);
    out(&mut s);
    let (requests, end) = silence(&mut s, t0);
    assert_eq!(requests.len(), 19, "{requests:?}");
    assert!(requests
        .iter()
        .enumerate()
        .all(|(k, &t)| (t - 0.25 * (k + 1) as f64).abs() < 1e-9));
    assert_eq!(end, None, "no MISSION_ACK");
    assert_eq!(texts(&mut s), vec!["Operation timeout"]);
    assert!(!s.is_receiving());
}

#[test]
fn the_spec_re_requests_at_its_step_timeout_and_cancels_after_its_retries() {
    let t0 = Instant::now();
    let mut s = server(Protocol::Spec);
    s.handle_message(GCS, &count(MissionKind::Mission, 3), t0);
    out(&mut s);
    let (requests, end) = silence(&mut s, t0);
    assert_eq!(requests, vec![1.5, 3.0, 4.5, 6.0, 7.5]);
    assert_eq!(end, Some((9.0, CANCELLED)));
}

#[test]
fn a_wrong_item_is_re_requested_nacked_or_ignored() {
    let t0 = Instant::now();
    let invalid = MavMissionResult::MAV_MISSION_INVALID_SEQUENCE as u32;
    for (protocol, answer) in [
        (Protocol::Spec, vec![("request", 1, GCS.system)]),
        (Protocol::ArduPilot, vec![("ack", invalid, GCS.system)]),
        (Protocol::Px4, vec![]),
    ] {
        let mut s = server(protocol);
        s.handle_message(GCS, &count(MissionKind::Mission, 3), t0);
        s.handle_message(GCS, &item(MissionKind::Mission, 0), t0);
        out(&mut s);
        s.handle_message(GCS, &item(MissionKind::Mission, 2), t0);
        assert_eq!(out(&mut s), answer, "{protocol:?}");
        // The upload goes on.
        s.handle_message(GCS, &item(MissionKind::Mission, 1), t0);
        assert_eq!(
            out(&mut s),
            vec![("request", 2, GCS.system)],
            "{protocol:?}"
        );
    }
}

#[test]
fn ardupilot_denies_a_download_of_the_kind_being_uploaded_and_another_sender_s_items() {
    let t0 = Instant::now();
    let mut s = server(Protocol::ArduPilot);
    let denied = MavMissionResult::MAV_MISSION_DENIED as u32;
    s.handle_message(GCS, &count(MissionKind::Mission, 2), t0);
    out(&mut s);
    s.handle_message(GCS, &list(MissionKind::Mission), t0);
    assert_eq!(out(&mut s), vec![("ack", denied, GCS.system)]);
    // Another type has its own protocol object: its download and upload go ahead.
    s.handle_message(OTHER, &list(MissionKind::Fence), t0);
    assert_eq!(out(&mut s), vec![("count", 0, OTHER.system)]);
    s.handle_message(OTHER, &count(MissionKind::Fence, 1), t0);
    assert_eq!(out(&mut s), vec![("request", 0, OTHER.system)]);
    s.handle_message(OTHER, &count(MissionKind::Mission, 1), t0);
    assert_eq!(out(&mut s), vec![("ack", denied, OTHER.system)]);
    s.handle_message(OTHER, &item(MissionKind::Mission, 0), t0);
    assert_eq!(out(&mut s), vec![("ack", denied, OTHER.system)]);
}

#[test]
fn px4_answers_a_second_count_with_error_to_its_partner_once_items_arrive() {
    let t0 = Instant::now();
    let mut s = server(Protocol::Px4);
    let error = MavMissionResult::MAV_MISSION_ERROR as u32;
    s.handle_message(GCS, &count(MissionKind::Mission, 3), t0);
    out(&mut s);
    // Before the first item: "our MISSION_REQUEST was lost", requested again.
    s.handle_message(OTHER, &count(MissionKind::Fence, 2), t0);
    assert_eq!(out(&mut s), vec![("request", 0, GCS.system)]);
    s.handle_message(GCS, &item(MissionKind::Mission, 0), t0);
    out(&mut s);
    s.handle_message(OTHER, &count(MissionKind::Fence, 2), t0);
    assert_eq!(out(&mut s), vec![("ack", error, GCS.system)]);
    assert_eq!(texts(&mut s), vec!["WPM: REJ. CMD: Busy"]);
    s.handle_message(OTHER, &list(MissionKind::Mission), t0);
    assert!(out(&mut s).is_empty());
    assert_eq!(
        texts(&mut s),
        vec!["Mission download request ignored, already active"]
    );
    // The upload itself carries on.
    s.handle_message(GCS, &item(MissionKind::Mission, 1), t0);
    assert_eq!(out(&mut s), vec![("request", 2, GCS.system)]);
}

#[test]
fn ardupilot_refuses_fence_and_rally_transfers_over_mavlink_1() {
    let t0 = Instant::now();
    let mut s = server(Protocol::ArduPilot);
    let unsupported = MavMissionResult::MAV_MISSION_UNSUPPORTED as u32;
    for kind in [MissionKind::Fence, MissionKind::Rally] {
        s.handle_frame(GCS, &count(kind, 1), MavlinkVersion::V1, t0);
        assert_eq!(out(&mut s), vec![("ack", unsupported, GCS.system)]);
        s.handle_frame(GCS, &list(kind), MavlinkVersion::V1, t0);
        assert_eq!(out(&mut s), vec![("ack", unsupported, GCS.system)]);
    }
    assert_eq!(texts(&mut s), vec!["Need mavlink2 for item transfer"; 4]);
    s.handle_frame(GCS, &count(MissionKind::Mission, 1), MavlinkVersion::V1, t0);
    assert_eq!(out(&mut s), vec![("request", 0, GCS.system)]);
    // PX4 serves them.
    let mut p = server(Protocol::Px4);
    p.handle_frame(GCS, &list(MissionKind::Fence), MavlinkVersion::V1, t0);
    assert_eq!(out(&mut p), vec![("count", 0, GCS.system)]);
}

#[test]
fn a_plan_above_capacity_gets_no_space() {
    let t0 = Instant::now();
    let no_space = MavMissionResult::MAV_MISSION_NO_SPACE as u32;
    for protocol in [Protocol::ArduPilot, Protocol::Px4] {
        let mut s = server(protocol);
        s.handle_message(GCS, &count(MissionKind::Fence, 11), t0);
        assert_eq!(out(&mut s), vec![("ack", no_space, GCS.system)]);
        let said = texts(&mut s);
        if protocol == Protocol::ArduPilot {
            assert_eq!(said, vec!["Only 10 items are supported"]);
        } else {
            assert!(said.is_empty());
        }
        s.handle_message(GCS, &count(MissionKind::Fence, 10), t0);
        assert_eq!(out(&mut s), vec![("request", 0, GCS.system)]);
    }
}

#[test]
fn an_ardupilot_mission_upload_is_not_atomic_but_its_fence_is() {
    let t0 = Instant::now();
    let mut s = server(Protocol::ArduPilot);
    for kind in [MissionKind::Mission, MissionKind::Fence] {
        s.handle_message(GCS, &count(kind, 4), t0);
        for seq in 0..4 {
            s.handle_message(GCS, &item(kind, seq), t0);
        }
        let mut other = item(kind, 0);
        if let Msg::MISSION_ITEM_INT(i) = &mut other {
            i.z = 99.0;
        }
        // A new upload of 3 breaks off after its first item.
        s.handle_message(GCS, &count(kind, 3), t0);
        s.handle_message(GCS, &other, t0);
        let z: Vec<f32> = s.items(kind).iter().map(|it| it.z).collect();
        if kind == MissionKind::Mission {
            assert_eq!(z, vec![99.0, 10.0, 10.0], "truncated, then item 0 replaced");
        } else {
            assert_eq!(z, vec![10.0; 4], "the fence changes only when complete");
        }
        assert_eq!(s.opaque_id(kind), 0, "ArduPilot keeps no plan ids");
    }
    // A clear while a fence upload runs is refused; a GCS cancel is not understood.
    let error = MavMissionResult::MAV_MISSION_ERROR as u32;
    let clear = Msg::MISSION_CLEAR_ALL(dialect::MISSION_CLEAR_ALL_DATA {
        target_system: VEHICLE.system,
        target_component: 1,
        mission_type: MissionKind::Fence.to_mav(),
    });
    let cancel = Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
        target_system: VEHICLE.system,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
        mission_type: MissionKind::Fence.to_mav(),
        opaque_id: 0,
    });
    out(&mut s);
    s.handle_message(GCS, &clear, t0);
    assert_eq!(out(&mut s), vec![("ack", error, GCS.system)]);
    s.handle_message(GCS, &cancel, t0);
    assert!(s.is_receiving_kind(MissionKind::Fence));
}

#[test]
fn px4_ids_are_the_crc32_of_the_plan_as_received_and_a_cancel_ends_its_upload() {
    let t0 = Instant::now();
    let mut s = server(Protocol::Px4);
    s.handle_message(GCS, &count(MissionKind::Mission, 2), t0);
    s.handle_message(GCS, &item(MissionKind::Mission, 0), t0);
    s.handle_message(GCS, &item(MissionKind::Mission, 1), t0);
    let sent: Vec<MissionItem> = (0..2)
        .map(|seq| MissionItem::global(seq, CMD_NAV_WAYPOINT, i32::from(seq) * 100, 5, 10.0))
        .collect();
    let id = plan_crc32(&sent);
    assert_ne!(id, 0);
    assert_eq!(s.opaque_id(MissionKind::Mission), id);
    let acks: Vec<u32> = std::iter::from_fn(|| s.poll_transmit())
        .filter_map(|m| match m {
            Msg::MISSION_ACK(a) => Some(a.opaque_id),
            _ => None,
        })
        .collect();
    assert_eq!(acks, vec![id]);
    s.handle_message(GCS, &count(MissionKind::Fence, 2), t0);
    let cancel = Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
        target_system: VEHICLE.system,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
        mission_type: MissionKind::Fence.to_mav(),
        opaque_id: 0,
    });
    s.handle_message(GCS, &cancel, t0);
    assert!(!s.is_receiving());
}
