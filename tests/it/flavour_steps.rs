//! Steps of the flavour checklists (`flavours.rs`) for the mission protocol's error rules, the
//! plan ids, the retry timing and the fence: each held against both simulators.

use std::time::Duration;

use mavfleet::geodesy::{deg_to_e7, LocalFrame};
use mavfleet::mavlink::dialect::{self, MavCmd, MavMissionResult, MavMissionType, MavResult};
use mavfleet::mavlink::items::{fence_items, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
use mavfleet::mavlink::server::plan_crc32;
use mavfleet::mavlink::transfer::Outcome;
use mavfleet::mavlink::{MissionKind, Msg};
use nalgebra::Vector3;

use crate::flavours::{Gcs, Implementation, HOME, SYSTEM};

pub(crate) fn count(kind: MissionKind, n: u16) -> Msg {
    Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
        count: n,
        target_system: SYSTEM,
        target_component: 1,
        mission_type: kind.to_mav(),
        opaque_id: 0,
    })
}

fn item(it: &MissionItem, kind: MissionKind) -> Msg {
    it.to_msg(mavfleet::mavlink::Endpoint::new(SYSTEM, 1), kind)
        .expect("test items encode")
}

fn list(kind: MissionKind) -> Msg {
    Msg::MISSION_REQUEST_LIST(dialect::MISSION_REQUEST_LIST_DATA {
        target_system: SYSTEM,
        target_component: 1,
        mission_type: kind.to_mav(),
    })
}

fn gcs_ack(result: MavMissionResult, kind: MissionKind) -> Msg {
    Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
        target_system: SYSTEM,
        target_component: 1,
        mavtype: result,
        mission_type: kind.to_mav(),
        opaque_id: 0,
    })
}

fn clear(kind: MissionKind) -> Msg {
    Msg::MISSION_CLEAR_ALL(dialect::MISSION_CLEAR_ALL_DATA {
        target_system: SYSTEM,
        target_component: 1,
        mission_type: kind.to_mav(),
    })
}

/// The vehicle's next MISSION_ACK of a plan type.
async fn next_ack(g: &mut Gcs, mt: MavMissionType) -> dialect::MISSION_ACK_DATA {
    match g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::MISSION_ACK(a) if a.mission_type == mt),
        )
        .await
    {
        Some(Msg::MISSION_ACK(a)) => a,
        other => panic!("no MISSION_ACK ({other:?})"),
    }
}

/// The seq of the vehicle's next item request (legacy or INT).
#[allow(deprecated)] // MISSION_REQUEST is what both autopilots send
async fn next_request(g: &mut Gcs) -> u16 {
    match g
        .wait(Duration::from_secs(3), |m| {
            matches!(m, Msg::MISSION_REQUEST(_) | Msg::MISSION_REQUEST_INT(_))
        })
        .await
    {
        Some(Msg::MISSION_REQUEST(r)) => r.seq,
        Some(Msg::MISSION_REQUEST_INT(r)) => r.seq,
        other => panic!("no item request ({other:?})"),
    }
}

/// A square no-fly zone of `half` m around (east, north) m from home.
pub(crate) fn zone(e: f64, n: f64, half: f64) -> Vec<MissionItem> {
    let frame = LocalFrame::new(HOME);
    let vertices = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(de, dn)| {
            let g = frame.to_geodetic(Vector3::new(e + de * half, n + dn * half, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        })
        .collect();
    fence_items(&[FenceRegion::Polygon {
        vertices,
        inclusion: false,
    }])
}

fn denial(r: Result<Outcome, mavfleet::mavlink::transfer::TransferError>) -> Option<u8> {
    r.err().and_then(|e| e.denial())
}

/// ArduPilot's answers to fence items and fences it cannot store, to a plan above its capacity,
/// to an item out of sequence and a download during an upload, its ignoring a cancel, and its
/// giving up 8 s after the last item with a re-request every second.
pub(crate) async fn ardupilot_fence_protocol(g: &mut Gcs, imp: Implementation) {
    g.texts.clear();
    g.link.send(Some(SYSTEM), count(MissionKind::Fence, 71));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_FENCE).await;
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_NO_SPACE, "{imp:?}");
    g.wait(Duration::from_millis(200), |_| false).await;
    assert!(
        g.text_starting("Only 70 items are supported"),
        "{imp:?}: {:?}",
        g.texts
    );
    let good = zone(0.0, 50.0, 10.0);
    let mut local = good.clone();
    local[1].frame = 1; // MAV_FRAME_LOCAL_NED
    assert_eq!(
        denial(g.upload(MissionKind::Fence, &local).await),
        Some(2),
        "{imp:?}"
    );
    let mut wp = good.clone();
    wp[2].command = CMD_NAV_WAYPOINT;
    assert_eq!(
        denial(g.upload(MissionKind::Fence, &wp).await),
        Some(3),
        "{imp:?}"
    );
    let mut big = good.clone();
    big[0].param1 = 300.0;
    assert_eq!(
        denial(g.upload(MissionKind::Fence, &big).await),
        Some(6),
        "{imp:?}: PARAM1"
    );
    // A polygon of two vertices passes item by item and is refused whole.
    let mut two = good[..2].to_vec();
    for it in &mut two {
        it.param1 = 2.0;
    }
    g.texts.clear();
    assert_eq!(
        denial(g.upload(MissionKind::Fence, &two).await),
        Some(1),
        "{imp:?}"
    );
    g.wait(Duration::from_millis(200), |_| false).await;
    assert!(
        g.text_starting("Invalid vertex count (2)") && g.text_starting("Fence validation failed"),
        "{imp:?}: {:?}",
        g.texts
    );
    assert!(
        g.download(MissionKind::Fence).await.is_empty(),
        "{imp:?}: nothing stored"
    );
    ardupilot_upload_rules(g, imp, &good).await;
}

/// Out of sequence: a NACK, and the right item is still awaited; no download meanwhile; no
/// cancel; re-requests every second and the give-up 8 s after the last item; the fence atomic.
async fn ardupilot_upload_rules(g: &mut Gcs, imp: Implementation, good: &[MissionItem]) {
    g.link.send(Some(SYSTEM), count(MissionKind::Fence, 4));
    assert_eq!(next_request(g).await, 0);
    g.link
        .send(Some(SYSTEM), item(&good[1], MissionKind::Fence));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_FENCE).await;
    assert_eq!(
        a.mavtype,
        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
        "{imp:?}"
    );
    g.link.send(Some(SYSTEM), list(MissionKind::Fence));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_FENCE).await;
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_DENIED, "{imp:?}");
    g.link
        .send(Some(SYSTEM), item(&good[0], MissionKind::Fence));
    assert_eq!(next_request(g).await, 1, "{imp:?}: the upload went on");
    // No explicit cancel: it keeps asking once a second, then gives up 8 s after the item.
    g.link.send(
        Some(SYSTEM),
        gcs_ack(
            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            MissionKind::Fence,
        ),
    );
    g.seen.clear();
    g.texts.clear();
    let a = next_ack_within(g, MavMissionType::MAV_MISSION_TYPE_FENCE, 12).await;
    assert_eq!(
        a.mavtype,
        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
        "{imp:?}"
    );
    let repeats = crate::flavours::requests(&g.seen).len();
    assert!(
        (5..=8).contains(&repeats),
        "{imp:?}: {repeats} re-requests in 8 s"
    );
    assert!(
        g.text_starting("Fence upload timeout"),
        "{imp:?}: {:?}",
        g.texts
    );
    assert!(
        g.download(MissionKind::Fence).await.is_empty(),
        "{imp:?}: the fence is atomic"
    );
}

async fn next_ack_within(g: &mut Gcs, mt: MavMissionType, secs: u64) -> dialect::MISSION_ACK_DATA {
    match g
        .wait(
            Duration::from_secs(secs),
            |m| matches!(m, Msg::MISSION_ACK(a) if a.mission_type == mt),
        )
        .await
    {
        Some(Msg::MISSION_ACK(a)) => a,
        other => panic!("no MISSION_ACK in {secs} s ({other:?})"),
    }
}

/// ArduPilot writes a mission as it arrives: an upload refused at its fourth item leaves the
/// new first three items and the old fourth (truncated to the new count); it reports no ids.
pub(crate) async fn ardupilot_mission_is_not_atomic(
    g: &mut Gcs,
    imp: Implementation,
    sent: &[MissionItem],
) {
    let before = g.download(MissionKind::Mission).await;
    let mut new = sent[..4].to_vec();
    new[1].z += 5.0; // the takeoff
                     // A fence command is not a mission command AP_Mission knows: UNSUPPORTED, the upload ends.
    new[3].command = mavfleet::mavlink::items::CMD_FENCE_POLYGON_VERTEX_EXCLUSION;
    assert_eq!(
        denial(g.upload(MissionKind::Mission, &new).await),
        Some(3),
        "{imp:?}"
    );
    let mixed = g.download(MissionKind::Mission).await;
    assert_eq!(mixed.len(), 4, "{imp:?}: truncated to the new count");
    assert_eq!(
        (mixed[1].z, mixed[3]),
        (sent[1].z + 5.0, before[3]),
        "{imp:?}: the new takeoff, the old fourth item"
    );
    let ids = g
        .wait(Duration::from_secs(3), |m| {
            matches!(m, Msg::MISSION_CURRENT(_))
        })
        .await;
    assert!(
        matches!(&ids, Some(Msg::MISSION_CURRENT(c)) if c.mission_id == 0 && c.fence_id == 0),
        "{imp:?}: {ids:?}"
    );
}

/// A ground station's MISSION_REQUEST (40) is answered with MISSION_ITEM_INT.
#[allow(deprecated)]
pub(crate) async fn legacy_request_is_answered(g: &mut Gcs, imp: Implementation, seq: u16) {
    g.link.send(
        Some(SYSTEM),
        Msg::MISSION_REQUEST(dialect::MISSION_REQUEST_DATA {
            seq,
            target_system: SYSTEM,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
    );
    let it = g
        .wait(Duration::from_secs(3), |m| {
            matches!(m, Msg::MISSION_ITEM_INT(_))
        })
        .await;
    assert!(
        matches!(&it, Some(Msg::MISSION_ITEM_INT(i)) if i.seq == seq),
        "{imp:?}: {it:?}"
    );
}

/// A command for another system gets no answer: the one after it is answered first.
pub(crate) async fn other_systems_commands_are_ignored(g: &mut Gcs, imp: Implementation) {
    let stray = dialect::COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        target_system: SYSTEM + 1,
        target_component: 1,
        param2: 3.0,
        ..Default::default()
    };
    // Routed to the vehicle's address, addressed to another system.
    g.link.send(Some(SYSTEM), Msg::COMMAND_LONG(stray));
    g.seen.clear();
    assert_eq!(
        g.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [33.0, 200_000.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!(
        !g.seen.iter().any(
            |m| matches!(m, Msg::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_CHANGE_SPEED)
        ),
        "{imp:?}: answered a command for system {}",
        SYSTEM + 1
    );
}

/// PX4: re-requests every 250 ms, then drops the upload after 5 s with a text and no ack; a
/// second MISSION_COUNT during an upload is ERROR, a download ignored, a cancel ends it; a
/// fence above capacity NO_SPACE, a polygon of two vertices ERROR at the item.
pub(crate) async fn px4_protocol(g: &mut Gcs, imp: Implementation) {
    g.link.send(Some(SYSTEM), count(MissionKind::Mission, 3));
    g.seen.clear();
    g.texts.clear();
    let timeout = g
        .wait(Duration::from_secs(8), |m| matches!(m, Msg::STATUSTEXT(_)))
        .await;
    assert!(timeout.is_some(), "{imp:?}");
    assert!(
        g.text_starting("Operation timeout"),
        "{imp:?}: {:?}",
        g.texts
    );
    let requests = crate::flavours::requests(&g.seen);
    assert!(
        (12..=21).contains(&requests.len()) && requests.iter().all(|r| *r == (true, 0)),
        "{imp:?}: {} requests of seq 0 in 5 s: {requests:?}",
        requests.len()
    );
    assert!(
        !g.seen.iter().any(|m| matches!(m, Msg::MISSION_ACK(_))),
        "{imp:?}: no ack"
    );
    let good = zone(0.0, 50.0, 10.0);
    g.link.send(Some(SYSTEM), count(MissionKind::Mission, 3));
    assert_eq!(next_request(g).await, 0);
    let wp = MissionItem::global(0, CMD_NAV_WAYPOINT, good[0].x, good[0].y, 10.0);
    g.link.send(Some(SYSTEM), item(&wp, MissionKind::Mission));
    assert_eq!(next_request(g).await, 1);
    g.texts.clear();
    g.link.send(Some(SYSTEM), count(MissionKind::Fence, 4));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_MISSION).await;
    assert_eq!(
        a.mavtype,
        MavMissionResult::MAV_MISSION_ERROR,
        "{imp:?}: to the partner"
    );
    g.link.send(Some(SYSTEM), list(MissionKind::Mission));
    g.wait(Duration::from_millis(300), |_| false).await;
    assert!(
        g.text_starting("WPM: REJ. CMD: Busy")
            && g.text_starting("Mission download request ignored, already active"),
        "{imp:?}: {:?}",
        g.texts
    );
    g.link.send(
        Some(SYSTEM),
        gcs_ack(
            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            MissionKind::Mission,
        ),
    );
    // Idle again: a clear is answered.
    g.link.send(Some(SYSTEM), clear(MissionKind::Mission));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_MISSION).await;
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED, "{imp:?}");
    g.link.send(Some(SYSTEM), count(MissionKind::Fence, 65));
    let a = next_ack(g, MavMissionType::MAV_MISSION_TYPE_FENCE).await;
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_NO_SPACE, "{imp:?}");
    let mut two = good[..2].to_vec();
    for it in &mut two {
        it.param1 = 2.0;
    }
    assert_eq!(
        denial(g.upload(MissionKind::Fence, &two).await),
        Some(1),
        "{imp:?}"
    );
}

/// The (mission_id, fence_id) of the next MISSION_CURRENT.
async fn current_ids(g: &mut Gcs) -> Option<(u32, u32)> {
    match g
        .wait(Duration::from_secs(3), |m| {
            matches!(m, Msg::MISSION_CURRENT(_))
        })
        .await
    {
        Some(Msg::MISSION_CURRENT(c)) => Some((c.mission_id, c.fence_id)),
        _ => None,
    }
}

/// PX4 reports each plan's CRC32 in MISSION_ACK and MISSION_CURRENT.
pub(crate) async fn px4_plan_ids(
    g: &mut Gcs,
    imp: Implementation,
    sent: &[MissionItem],
    fence: &[MissionItem],
) {
    let id = match g.upload(MissionKind::Mission, sent).await {
        Ok(Outcome::Accepted { opaque_id }) => opaque_id,
        other => panic!("{imp:?}: {other:?}"),
    };
    assert_eq!(id, plan_crc32(sent), "{imp:?}: the mission's CRC32");
    let fence_id = match g.upload(MissionKind::Fence, fence).await {
        Ok(Outcome::Accepted { opaque_id }) => opaque_id,
        other => panic!("{imp:?}: {other:?}"),
    };
    assert_eq!(fence_id, plan_crc32(fence), "{imp:?}: the fence's CRC32");
    assert_eq!(current_ids(g).await, Some((id, fence_id)), "{imp:?}");
}

/// MISSION_CLEAR_ALL of one type empties it and its id.
pub(crate) async fn clear_empties_the_plan(g: &mut Gcs, imp: Implementation, kind: MissionKind) {
    g.link.send(Some(SYSTEM), clear(kind));
    let a = next_ack(g, kind.to_mav()).await;
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED, "{imp:?}");
    assert!(g.download(kind).await.is_empty(), "{imp:?}");
    let ids = current_ids(g).await.expect("MISSION_CURRENT");
    let id = if kind == MissionKind::Mission {
        ids.0
    } else {
        ids.1
    };
    assert_eq!(id, 0, "{imp:?}: no plan, no id");
}
