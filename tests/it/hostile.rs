//! Regression tests for the defects the fuzzers found (src/fuzz), each once a panic, unbounded
//! memory or a transfer that never ended.

use std::path::Path;
use std::time::{Duration, Instant};

use mavfleet::bridge::core::Bridge;
use mavfleet::fleet::FleetConfig;
use mavfleet::io::scenario_file::{read, Source};
use mavfleet::mavlink::dialect::{self, MavMissionType};
use mavfleet::mavlink::items::MissionItem;
use mavfleet::mavlink::server::{ItemRequests, MissionServer, ServerConfig};
use mavfleet::mavlink::transfer::{Transfer, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, Msg, RetryConfig};

#[test]
fn an_item_with_seq_65535_after_a_completed_upload_is_ignored_without_overflow() {
    let me = Endpoint::new(1, 1);
    let gcs = Endpoint::new(250, 190);
    let mut s = MissionServer::new(ServerConfig {
        me,
        retry: RetryConfig::GROUND_STATION,
        requests: ItemRequests::Int,
        confirm_uploads: false,
        per_sender: false,
        max_items: 500,
        home_slot: false,
    });
    let now = Instant::now();
    let count = Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
        count: 0,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    });
    s.handle_message(gcs, &count, now);
    let item = MissionItem::global(65535, 16, 0, 0, 10.0)
        .to_msg(me, MissionKind::Mission)
        .unwrap();
    while s.poll_transmit().is_some() {}
    s.handle_message(gcs, &item, now);
    assert!(
        s.poll_transmit().is_none(),
        "not the repeat of a last item: no answer"
    );
}

fn fleet(extra: &str) -> String {
    format!(
        "[bridge]\nlinks = [\"udpin:127.0.0.1:0\"]\n{extra}\n[planner]\nalpha = 0.1\n\
         [[vehicle]]\nid = \"a\"\nsystem_id = 1\nspeed = 5.0\n"
    )
}

#[test]
fn huge_bridge_durations_are_refused_by_the_parser_not_a_panic_later() {
    for (key, value) in [("step_timeout_s", "1e300"), ("startup_timeout_s", "1e18")] {
        let err = read(Source::text(
            &fleet(&format!("{key} = {value}")),
            Path::new("f.toml"),
        ))
        .expect_err(key)
        .to_string();
        assert!(
            err.contains(&format!("[bridge] {key}")) && err.contains("f.toml"),
            "{err}"
        );
    }
}

#[test]
fn status_text_chunks_without_an_end_are_cut_at_256_chunks() {
    let doc = read(Source::text(&fleet(""), Path::new("f.toml"))).unwrap();
    let t0 = Instant::now();
    let mut b = Bridge::new(FleetConfig::new(doc).unwrap(), t0);
    let hb = Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
        autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_GENERIC,
        mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
        ..Default::default()
    });
    b.handle_frame(1, 1, 0, &hb, t0);
    let chunk = |text: [u8; 50]| {
        Msg::STATUSTEXT(dialect::STATUSTEXT_DATA {
            text: text.into(),
            id: 7,
            chunk_seq: 0,
            ..Default::default()
        })
    };
    // 100,000 full chunks of one id (chunk_seq is a u8: a real text has at most 256).
    for _ in 0..100_000 {
        b.handle_frame(1, 1, 0, &chunk([b'x'; 50]), t0);
    }
    b.handle_frame(1, 1, 0, &chunk([0; 50]), t0);
    let longest = std::iter::from_fn(|| b.poll_event())
        .filter_map(|e| match e.kind {
            mavfleet::bridge::events::EventKind::VehicleStatus { text, .. } => Some(text.len()),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    assert!(
        longest <= 256 * 50,
        "a status text of {longest} bytes was kept"
    );
}

#[test]
fn a_vehicle_cycling_through_old_requests_cannot_keep_an_upload_alive() {
    let me = Endpoint::new(245, 190);
    let v = Endpoint::new(1, 1);
    let cfg = RetryConfig {
        step_timeout: Duration::from_millis(500),
        retries: 2,
    };
    let items: Vec<MissionItem> = (0..2)
        .map(|k| MissionItem::global(k, 16, 0, 0, 10.0))
        .collect();
    let t0 = Instant::now();
    let mut up = Upload::new(me, v, MissionKind::Mission, items, cfg, t0);
    let mut now = t0;
    for k in 0..1_000u16 {
        now += Duration::from_millis(100);
        let req = Msg::MISSION_REQUEST_INT(dialect::MISSION_REQUEST_INT_DATA {
            seq: k % 2,
            target_system: 245,
            target_component: 190,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        });
        up.handle_message(v, &req, now);
        while up.poll_transmit().is_some() {}
    }
    assert!(
        matches!(
            up.outcome(),
            Some(Err(
                mavfleet::mavlink::transfer::TransferError::Timeout { .. }
            ))
        ),
        "still running after {:?}, bound {:?}: {:?}",
        now - t0,
        cfg.bound(2),
        up.outcome()
    );
}
