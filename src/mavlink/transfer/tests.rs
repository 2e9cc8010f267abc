//! The engines driven by hand: explicit messages, explicit times, no sockets. The case list
//! follows MAVSDK's mission transfer client tests and QGroundControl's MockLink failure modes.
// Frame 6 (GLOBAL_RELATIVE_ALT_INT) and MISSION_REQUEST are deprecated in the dialect but are
// what ArduPilot uses, so the tests name them.
#![allow(deprecated)]

use std::time::{Duration, Instant};

use super::*;
use crate::mavlink::items::{MissionItem, CMD_NAV_WAYPOINT};
use mavlink::Message;

const GCS: Endpoint = Endpoint::new(245, 190);
const VEHICLE: Endpoint = Endpoint::new(1, 1);
const CFG: RetryConfig = RetryConfig {
    step_timeout: Duration::from_millis(1500),
    retries: 3,
};

fn items(n: u16) -> Vec<MissionItem> {
    (0..n)
        .map(|i| {
            MissionItem::global(
                i,
                CMD_NAV_WAYPOINT,
                10 * i32::from(i),
                20 * i32::from(i),
                30.0,
            )
        })
        .collect()
}

fn request(seq: u16, kind: MissionKind) -> Msg {
    Msg::MISSION_REQUEST_INT(dialect::MISSION_REQUEST_INT_DATA {
        seq,
        target_system: GCS.system,
        target_component: GCS.component,
        mission_type: kind.to_mav(),
    })
}

fn ack(result: MavMissionResult, kind: MissionKind) -> Msg {
    Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
        target_system: GCS.system,
        target_component: GCS.component,
        mavtype: result,
        mission_type: kind.to_mav(),
        opaque_id: 77,
    })
}

fn drain(t: &mut impl Transfer) -> Vec<Msg> {
    std::iter::from_fn(|| t.poll_transmit()).collect()
}

fn sent_item_seqs(msgs: &[Msg]) -> Vec<u16> {
    msgs.iter()
        .filter_map(|m| match m {
            Msg::MISSION_ITEM_INT(d) => Some(d.seq),
            _ => None,
        })
        .collect()
}

fn upload(n: u16, now: Instant) -> Upload {
    Upload::new(GCS, VEHICLE, MissionKind::Mission, items(n), CFG, now)
}

#[test]
fn upload_sends_count_then_each_requested_item_then_succeeds() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    let out = drain(&mut u);
    assert!(
        matches!(&out[..], [Msg::MISSION_COUNT(c)] if c.count == 3 && c.target_system == 1 && c.mission_type == dialect::MavMissionType::MAV_MISSION_TYPE_MISSION)
    );
    for seq in 0..3 {
        u.handle_message(VEHICLE, &request(seq, MissionKind::Mission), t0);
        let out = drain(&mut u);
        assert_eq!(sent_item_seqs(&out), vec![seq]);
        let Msg::MISSION_ITEM_INT(d) = &out[0] else {
            unreachable!()
        };
        assert_eq!(
            d.frame,
            dialect::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        );
        assert_eq!((d.target_system, d.target_component), (1, 1));
    }
    assert!(u.outcome().is_none());
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        t0,
    );
    assert_eq!(u.outcome(), Some(&Ok(Outcome::Accepted { opaque_id: 77 })));
    assert_eq!(u.poll_timeout(), None);
}

#[test]
fn upload_resends_count_then_gives_up_after_the_retries() {
    let t0 = Instant::now();
    let mut u = upload(2, t0);
    let mut counts = drain(&mut u).len();
    let mut now = t0;
    for _ in 0..10 {
        let Some(deadline) = u.poll_timeout() else {
            break;
        };
        // Just before the deadline nothing happens.
        u.handle_timeout(deadline - Duration::from_millis(1));
        assert!(u.poll_transmit().is_none());
        now = deadline;
        u.handle_timeout(now);
        counts += drain(&mut u)
            .iter()
            .filter(|m| matches!(m, Msg::MISSION_COUNT(_)))
            .count();
    }
    assert_eq!(
        counts,
        1 + CFG.retries as usize,
        "first count plus one per retry"
    );
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Timeout { retries: 3, .. }))
    ));
    assert!(now - t0 <= CFG.bound(2));
}

#[test]
fn upload_resends_the_last_item_on_silence_and_gives_up_eventually() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    drain(&mut u);
    u.handle_message(VEHICLE, &request(0, MissionKind::Mission), t0);
    drain(&mut u);
    let mut resent = Vec::new();
    while let Some(d) = u.poll_timeout() {
        u.handle_timeout(d);
        resent.extend(sent_item_seqs(&drain(&mut u)));
    }
    assert_eq!(resent, vec![0; CFG.retries as usize]);
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Timeout { .. }))
    ));
}

#[test]
fn an_invalid_sequence_nack_of_a_resent_item_does_not_end_the_upload() {
    // ArduPilot: its request for item 1 was lost, we resent item 0 on silence, it NACKed that
    // with INVALID_SEQUENCE and re-requested item 1 a second later.
    let t0 = Instant::now();
    let mut u = upload(2, t0);
    drain(&mut u);
    u.handle_message(VEHICLE, &request(0, MissionKind::Mission), t0);
    drain(&mut u);
    let now = u.poll_timeout().unwrap();
    u.handle_timeout(now);
    assert_eq!(sent_item_seqs(&drain(&mut u)), vec![0]);
    let nack = ack(
        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
        MissionKind::Mission,
    );
    u.handle_message(VEHICLE, &nack, now);
    assert!(u.outcome().is_none(), "{:?}", u.outcome());
    u.handle_message(VEHICLE, &request(1, MissionKind::Mission), now);
    assert_eq!(sent_item_seqs(&drain(&mut u)), vec![1]);
    let done = ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission);
    u.handle_message(VEHICLE, &done, now);
    assert!(matches!(u.outcome(), Some(Ok(_))));
}

#[test]
fn progress_resets_the_retry_budget() {
    let t0 = Instant::now();
    let mut u = upload(5, t0);
    drain(&mut u);
    let mut now = t0;
    for seq in 0..5 {
        // Two timeouts per step would exceed 3 retries in total, but not per step.
        for _ in 0..2 {
            now = u.poll_timeout().unwrap();
            u.handle_timeout(now);
        }
        u.handle_message(VEHICLE, &request(seq, MissionKind::Mission), now);
    }
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        now,
    );
    assert!(matches!(u.outcome(), Some(Ok(_))));
}

#[test]
fn upload_ack_before_all_items_is_a_protocol_error() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    u.handle_message(VEHICLE, &request(0, MissionKind::Mission), t0);
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        t0,
    );
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Protocol { .. }))
    ));
}

#[test]
fn duplicate_and_out_of_order_requests_are_answered_by_seq() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    drain(&mut u);
    for seq in [0, 0, 2, 1, 1, 2] {
        u.handle_message(VEHICLE, &request(seq, MissionKind::Mission), t0);
    }
    assert_eq!(sent_item_seqs(&drain(&mut u)), vec![0, 0, 2, 1, 1, 2]);
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        t0,
    );
    assert!(matches!(u.outcome(), Some(Ok(_))));
}

#[test]
fn too_many_duplicate_requests_exhaust_the_budget() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    for _ in 0..=CFG.retries + 1 {
        u.handle_message(VEHICLE, &request(1, MissionKind::Mission), t0);
    }
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Timeout { .. }))
    ));
}

#[test]
fn request_beyond_the_plan_is_a_protocol_error() {
    let t0 = Instant::now();
    let mut u = upload(2, t0);
    u.handle_message(VEHICLE, &request(2, MissionKind::Mission), t0);
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Protocol { .. }))
    ));
}

#[test]
#[allow(deprecated)]
fn legacy_mission_request_is_answered_with_item_int() {
    let t0 = Instant::now();
    let mut u = upload(1, t0);
    drain(&mut u);
    let legacy = Msg::MISSION_REQUEST(dialect::MISSION_REQUEST_DATA {
        seq: 0,
        target_system: GCS.system,
        target_component: GCS.component,
        mission_type: dialect::MavMissionType::MAV_MISSION_TYPE_MISSION,
    });
    u.handle_message(VEHICLE, &legacy, t0);
    assert_eq!(sent_item_seqs(&drain(&mut u)), vec![0]);
}

#[test]
fn unrelated_messages_do_not_disturb_an_upload() {
    let t0 = Instant::now();
    let mut u = upload(2, t0);
    drain(&mut u);
    let other_vehicle = Endpoint::new(2, 1);
    // Another vehicle's request, a fence request, a request for another GCS, and noise.
    u.handle_message(other_vehicle, &request(0, MissionKind::Mission), t0);
    u.handle_message(VEHICLE, &request(0, MissionKind::Fence), t0);
    let mut for_other_gcs = request(0, MissionKind::Mission);
    if let Msg::MISSION_REQUEST_INT(d) = &mut for_other_gcs {
        d.target_system = 255;
    }
    u.handle_message(VEHICLE, &for_other_gcs, t0);
    u.handle_message(
        other_vehicle,
        &ack(MavMissionResult::MAV_MISSION_DENIED, MissionKind::Mission),
        t0,
    );
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_DENIED, MissionKind::Rally),
        t0,
    );
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for _ in 0..500 {
        let id = rng.gen_range(0..400);
        if let Some(m) = Msg::default_message_from_id(id) {
            if !matches!(
                m,
                Msg::MISSION_ACK(_) | Msg::MISSION_REQUEST(_) | Msg::MISSION_REQUEST_INT(_)
            ) {
                u.handle_message(VEHICLE, &m, t0);
            }
        }
    }
    assert!(drain(&mut u).is_empty());
    assert!(u.outcome().is_none());
    u.handle_message(VEHICLE, &request(0, MissionKind::Mission), t0);
    u.handle_message(VEHICLE, &request(1, MissionKind::Mission), t0);
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        t0,
    );
    assert!(matches!(u.outcome(), Some(Ok(_))));
}

#[test]
fn cancel_tells_the_vehicle_and_ends() {
    let t0 = Instant::now();
    let mut u = upload(3, t0);
    drain(&mut u);
    u.cancel();
    let out = drain(&mut u);
    assert!(
        matches!(&out[..], [Msg::MISSION_ACK(a)] if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED)
    );
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Cancelled { .. }))
    ));
    assert_eq!(u.poll_timeout(), None);
}

#[test]
fn denials_carry_their_result_code() {
    for (result, code) in [
        (MavMissionResult::MAV_MISSION_ERROR, 1),
        (MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME, 2),
        (MavMissionResult::MAV_MISSION_NO_SPACE, 4),
        (MavMissionResult::MAV_MISSION_INVALID_SEQUENCE, 13),
        (MavMissionResult::MAV_MISSION_DENIED, 14),
    ] {
        let t0 = Instant::now();
        let mut u = upload(2, t0);
        u.handle_message(VEHICLE, &ack(result, MissionKind::Mission), t0);
        let err = u.outcome().unwrap().clone().unwrap_err();
        assert_eq!(err.denial(), Some(code), "{err}");
    }
    let t0 = Instant::now();
    let mut u = upload(2, t0);
    u.handle_message(
        VEHICLE,
        &ack(
            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            MissionKind::Mission,
        ),
        t0,
    );
    assert!(matches!(
        u.outcome(),
        Some(Err(TransferError::Cancelled { .. }))
    ));
}

#[test]
fn empty_upload_is_just_a_count_of_zero() {
    let t0 = Instant::now();
    let mut u = upload(0, t0);
    assert!(matches!(&drain(&mut u)[..], [Msg::MISSION_COUNT(c)] if c.count == 0));
    u.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Mission),
        t0,
    );
    assert!(matches!(u.outcome(), Some(Ok(_))));
}

#[test]
fn fence_upload_tags_every_message_with_the_fence_type() {
    let t0 = Instant::now();
    let mut u = Upload::new(GCS, VEHICLE, MissionKind::Fence, items(2), CFG, t0);
    u.handle_message(VEHICLE, &request(0, MissionKind::Fence), t0);
    for m in drain(&mut u) {
        let t = match &m {
            Msg::MISSION_COUNT(c) => c.mission_type,
            Msg::MISSION_ITEM_INT(i) => i.mission_type,
            other => panic!("{other:?}"),
        };
        assert_eq!(t, dialect::MavMissionType::MAV_MISSION_TYPE_FENCE);
    }
}

fn count(n: u16) -> Msg {
    Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
        count: n,
        target_system: GCS.system,
        target_component: GCS.component,
        mission_type: dialect::MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 5,
    })
}

fn item_msg(seq: u16) -> Msg {
    items(seq + 1)[seq as usize]
        .to_msg(GCS, MissionKind::Mission)
        .unwrap()
}

#[test]
fn download_has_no_duplicates_and_acks_at_the_end() {
    let t0 = Instant::now();
    let mut d = Download::new(GCS, VEHICLE, MissionKind::Mission, CFG, t0);
    assert!(matches!(&drain(&mut d)[..], [Msg::MISSION_REQUEST_LIST(_)]));
    d.handle_message(VEHICLE, &count(3), t0);
    d.handle_message(VEHICLE, &count(3), t0);
    for seq in [0, 0, 2, 1, 1, 2] {
        d.handle_message(VEHICLE, &item_msg(seq), t0);
    }
    let out = drain(&mut d);
    let requested: Vec<u16> = out
        .iter()
        .filter_map(|m| match m {
            Msg::MISSION_REQUEST_INT(r) => Some(r.seq),
            _ => None,
        })
        .collect();
    assert_eq!(requested, vec![0, 1, 2]);
    assert!(
        matches!(out.last(), Some(Msg::MISSION_ACK(a)) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert_eq!(d.outcome(), Some(&Ok(Outcome::Items(items(3)))));
}

#[test]
fn download_of_an_empty_plan() {
    let t0 = Instant::now();
    let mut d = Download::new(GCS, VEHICLE, MissionKind::Mission, CFG, t0);
    d.handle_message(VEHICLE, &count(0), t0);
    assert_eq!(d.outcome(), Some(&Ok(Outcome::Items(vec![]))));
}

#[test]
fn download_re_requests_on_silence_and_times_out_eventually() {
    let t0 = Instant::now();
    let mut d = Download::new(GCS, VEHICLE, MissionKind::Mission, CFG, t0);
    drain(&mut d);
    let mut lists = 0;
    while let Some(deadline) = d.poll_timeout() {
        d.handle_timeout(deadline);
        lists += drain(&mut d)
            .iter()
            .filter(|m| matches!(m, Msg::MISSION_REQUEST_LIST(_)))
            .count();
    }
    assert_eq!(lists, CFG.retries as usize);
    assert!(matches!(
        d.outcome(),
        Some(Err(TransferError::Timeout { .. }))
    ));
}

#[test]
fn download_can_be_cancelled_and_denied() {
    let t0 = Instant::now();
    let mut d = Download::new(GCS, VEHICLE, MissionKind::Mission, CFG, t0);
    d.cancel();
    assert!(matches!(
        d.outcome(),
        Some(Err(TransferError::Cancelled { .. }))
    ));
    let mut d = Download::new(GCS, VEHICLE, MissionKind::Mission, CFG, t0);
    d.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_DENIED, MissionKind::Mission),
        t0,
    );
    assert_eq!(d.outcome().unwrap().clone().unwrap_err().denial(), Some(14));
}

#[test]
fn clear_sends_clear_all_and_waits_for_the_ack() {
    let t0 = Instant::now();
    let mut c = Clear::new(GCS, VEHICLE, MissionKind::Fence, CFG, t0);
    assert!(
        matches!(&drain(&mut c)[..], [Msg::MISSION_CLEAR_ALL(x)] if x.mission_type == dialect::MavMissionType::MAV_MISSION_TYPE_FENCE)
    );
    let deadline = c.poll_timeout().unwrap();
    c.handle_timeout(deadline);
    assert_eq!(drain(&mut c).len(), 1, "resent on silence");
    c.handle_message(
        VEHICLE,
        &ack(MavMissionResult::MAV_MISSION_ACCEPTED, MissionKind::Fence),
        deadline,
    );
    assert!(matches!(c.outcome(), Some(Ok(_))));
}
