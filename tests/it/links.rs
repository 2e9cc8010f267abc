//! Vehicle identity by link and system id over real sockets (issue 26, item 1): one
//! `mavfleet sim` process puts a vehicle with system id 1 on each of two bridge links, and the
//! bridge, whose fleet file names the links, flies both.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavfleet::bridge::events::{Event, EventKind};
use mavfleet::bridge::run::run;
use mavfleet::io::scenario_file::{read, Source};
use tokio::process::Command;
use tokio::sync::oneshot;

use crate::bridge_support::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_sim_vehicles_with_system_id_1_on_two_bridge_links_both_fly_their_targets() {
    let vehicles = "[[vehicle]]\nid = \"uav-a\"\nlink = \"radio1\"\nsystem_id = 1\nspeed = 10.0\n\
        [[vehicle]]\nid = \"uav-b\"\nlink = \"radio2\"\nsystem_id = 1\nspeed = 10.0\n";
    // The vehicles share the default home (the origin): a target on either side of it.
    let text = fleet_file(0, &[(80.0, -60.0), (80.0, 60.0)], vehicles).replace(
        "links = [\"udpin:127.0.0.1:0\"]",
        "links = [{ address = \"udpin:127.0.0.1:0\", name = \"radio1\" }, \
         { address = \"udpin:127.0.0.1:0\", name = \"radio2\" }]",
    );
    let doc = read(Source::text(&text, std::path::Path::new("fleet.toml"))).unwrap();
    let config = mavfleet::fleet::FleetConfig::new(doc).unwrap();
    let (ready_tx, ready_rx) = oneshot::channel();
    let log: Arc<Mutex<Vec<Event>>> = Arc::default();
    let sink = log.clone();
    let bridge = tokio::spawn(run(
        config,
        move |e| sink.lock().unwrap().push(e.clone()),
        std::future::pending(),
        true,
        Some(ready_tx),
    ));
    let addrs = ready_rx.await.unwrap();
    assert_eq!(addrs.len(), 2, "both links open");
    let connect: Vec<String> = addrs.iter().map(|a| format!("udpout:{a}")).collect();
    let _sim = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(["sim", "--system-id", "1", "--count", "2", "--speedup", "4"])
        .args(["--connect", &connect[0], "--connect", &connect[1]])
        .stdout(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let summary = tokio::time::timeout(Duration::from_secs(90), bridge)
        .await
        .unwrap_or_else(|_| panic!("the bridge finishes: {:?}", names(&log.lock().unwrap())))
        .unwrap();
    let events = log.lock().unwrap().clone();
    assert!(summary.all_visited, "{:?}", names(&events));
    // Both start at one home, so which flies which is the planner's choice: one each.
    let mut by: Vec<&str> = summary.visited.iter().map(|(_, v, _)| v.as_str()).collect();
    let mut targets: Vec<&str> = summary.visited.iter().map(|(t, _, _)| t.as_str()).collect();
    by.sort();
    targets.sort();
    assert_eq!(
        (by, targets),
        (vec!["uav-a", "uav-b"], vec!["t1", "t2"]),
        "one target each"
    );
    let discovered: Vec<(String, u8)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleDiscovered {
                vehicle, system, ..
            } => Some((vehicle.clone(), *system)),
            _ => None,
        })
        .collect();
    assert_eq!(discovered.len(), 2, "{discovered:?}");
    let lost_or_suspect = ["vehicle_lost", "vehicle_ignored", "spoof_suspected"];
    assert!(
        !events
            .iter()
            .any(|e| lost_or_suspect.contains(&e.kind.name())),
        "{:?}",
        names(&events)
    );
}

#[tokio::test]
async fn sim_refuses_more_than_254_vehicles_on_one_address_with_exit_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(["sim", "--system-id", "1", "--count", "509"])
        .args([
            "--connect",
            "udpout:127.0.0.1:9",
            "--connect",
            "udpout:127.0.0.1:10",
        ])
        .output()
        .await
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("255 vehicles on one --connect run past system id 254"),
        "{err}"
    );
}
