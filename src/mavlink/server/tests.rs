//! The mission server against our own transfer engines, with explicit instants.

#![cfg(test)]

mod rules;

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
