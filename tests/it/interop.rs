//! Interop with pymavlink, an independent MAVLink implementation (sitl/, run from the venv that
//! scripts/setup.sh creates): our ground-station side against its vehicle, and its ground
//! station against our simulated vehicle, over loopback UDP with free ports.

use std::path::PathBuf;
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavfleet::link::session::{run_transfer, wait_for_system};
use mavfleet::mavlink::items::{fence_items, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
use mavfleet::mavlink::transfer::{Download, Outcome, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, RetryConfig, COMP_AUTOPILOT};
use mavfleet::sim::{spawn_udp, SimConfig, SimControl, SimLink};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::sync::watch;

use crate::mavlink_links::fixture_link;

pub(crate) fn python() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(
        p.exists(),
        "{} is missing: run scripts/setup.sh (the README's test command does)",
        p.display()
    );
    p
}

pub(crate) fn sitl(script: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("sitl")
        .join(script)
}

const RETRY: RetryConfig = RetryConfig {
    step_timeout: Duration::from_millis(500),
    retries: 5,
};

#[tokio::test]
async fn rust_ground_station_uploads_to_the_pymavlink_vehicle_and_reads_back_identical() {
    let (link, mut events) = fixture_link().await;
    let port = link.local_addr().unwrap().port();
    let mut child = tokio::process::Command::new(python())
        .arg(sitl("vehicle.py"))
        .args([
            "--system-id",
            "41",
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
        ])
        .stdout(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    tokio::time::timeout(Duration::from_secs(30), wait_for_system(&mut events, 41))
        .await
        .expect("pymavlink vehicle heartbeat")
        .unwrap();
    let gcs = crate::mavlink_links::GCS;
    let target = Endpoint::new(41, COMP_AUTOPILOT);

    let mission: Vec<MissionItem> = (0..50)
        .map(|i| {
            let mut it = MissionItem::global(
                i,
                CMD_NAV_WAYPOINT,
                -353_632_000 + 111 * i32::from(i),
                1_491_652_000 + 77 * i32::from(i),
                15.5 + f32::from(i),
            );
            it.param1 = f32::from(i) * 0.5;
            it
        })
        .collect();
    let fence = fence_items(&[
        FenceRegion::Polygon {
            vertices: vec![
                (-353_620_000, 1_491_660_000),
                (-353_620_000, 1_491_675_000),
                (-353_630_000, 1_491_675_000),
            ],
            inclusion: false,
        },
        FenceRegion::Polygon {
            vertices: vec![
                (-353_600_000, 1_491_600_000),
                (-353_600_000, 1_491_610_000),
                (-353_610_000, 1_491_610_000),
                (-353_610_000, 1_491_600_000),
            ],
            inclusion: false,
        },
        FenceRegion::Polygon {
            vertices: vec![
                (-353_700_000, 1_491_700_000),
                (-353_700_000, 1_491_710_000),
                (-353_705_000, 1_491_715_000),
                (-353_710_000, 1_491_710_000),
                (-353_710_000, 1_491_700_000),
            ],
            inclusion: false,
        },
    ]);
    for (kind, items) in [(MissionKind::Mission, mission), (MissionKind::Fence, fence)] {
        let mut up = Upload::new(gcs, target, kind, items.clone(), RETRY, Instant::now());
        let r = run_transfer(&mut up, &link, 41, &mut events).await;
        assert!(
            matches!(r, Ok(Outcome::Accepted { .. })),
            "{kind:?} upload: {r:?}"
        );
        let mut down = Download::new(gcs, target, kind, RETRY, Instant::now());
        let r = run_transfer(&mut down, &link, 41, &mut events).await;
        assert_eq!(
            r,
            Ok(Outcome::Items(items)),
            "{kind:?} reads back identical"
        );
    }
    assert_eq!(
        link.stats().bad_crc,
        0,
        "pymavlink's frames all pass our CRC check"
    );
    child.kill().await.ok();
}

#[tokio::test]
async fn pymavlink_ground_station_uploads_to_the_rust_vehicle() {
    let mut child = tokio::process::Command::new(python())
        .arg(sitl("gcs.py"))
        .args(["--target-system", "42", "--items", "50", "--polygons", "3"])
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = tokio::time::timeout(Duration::from_secs(30), lines.next_line())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    let port: u16 = first
        .strip_prefix("PORT ")
        .expect("PORT line")
        .parse()
        .unwrap();

    let (stop, stop_rx) = watch::channel(false);
    let state = Arc::new(std::sync::Mutex::new(None));
    let cfg = SimConfig::new(
        42,
        mavfleet::geodesy::LatLonAlt::new(-35.3632, 149.1652, 584.0),
    );
    tokio::spawn(spawn_udp(
        cfg,
        SimLink {
            connect: ([127, 0, 0, 1], port).into(),
            loss: 0.0,
            seed: 0,
            bind_port: None,
        },
        Arc::new(SimControl::default()),
        state.clone(),
        stop_rx,
    ));

    let report = tokio::time::timeout(Duration::from_secs(60), lines.next_line())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    let status = child.wait().await.unwrap();
    let doc: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(doc["ok"], true, "{report}");
    assert!(status.success());
    // What our vehicle stored is exactly what pymavlink sent.
    let snap = state.lock().unwrap().clone().unwrap();
    let sent = doc["mission"].as_array().unwrap();
    assert_eq!(snap.mission.len(), 50);
    for (it, s) in snap.mission.iter().zip(sent) {
        assert_eq!(i64::from(it.seq), s[0].as_i64().unwrap());
        assert_eq!(i64::from(it.command), s[2].as_i64().unwrap());
        assert_eq!(i64::from(it.x), s[4].as_i64().unwrap());
        assert_eq!(i64::from(it.y), s[5].as_i64().unwrap());
    }
    let regions = mavfleet::mavlink::items::fence_regions(&snap.fence).unwrap();
    assert_eq!(regions.len(), 3);
    let _ = stop.send(true);
}
