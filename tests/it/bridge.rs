//! The bridge against simulated vehicles over loopback UDP: plan, upload, start, fly, and
//! replan when a vehicle goes silent.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavfleet::bridge::events::{Event, EventKind, MissionKind, PipelineEvent, Trigger};
use mavfleet::bridge::run::run;
use mavfleet::geodesy::LocalFrame;
use mavfleet::io::scenario_file::{place, read, Placed, Source};
use mavfleet::sim::Flavour;

use crate::bridge_support::*;
use nalgebra::Vector3;
use tokio::sync::oneshot;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_vehicles_fly_every_target_once_around_a_zone() {
    let targets = [
        (150.0, 0.0),
        (150.0, 80.0),
        (60.0, 120.0),
        (200.0, 40.0),
        (120.0, -40.0),
    ];
    let zone = "[[nfz]]\nid = \"z1\"\nrect = [80.0, 10.0, 110.0, 70.0]\n";
    let doc = read(Source::text(
        &fleet_file(3, &targets, zone),
        std::path::Path::new("fleet.toml"),
    ))
    .unwrap();
    for flavour in [Flavour::Generic, Flavour::ArduPilot, Flavour::Px4] {
        let (ready_tx, ready_rx) = oneshot::channel();
        let log: Arc<Mutex<Vec<Event>>> = Arc::default();
        let sink = log.clone();
        let config = mavfleet::fleet::FleetConfig::new(doc.clone()).unwrap();
        let bridge = tokio::spawn(run(
            config,
            move |e| sink.lock().unwrap().push(e.clone()),
            std::future::pending(),
            true,
            Some(ready_tx),
        ));
        let addr = ready_rx.await.unwrap()[0];
        let sims = start_sims(addr, 3, flavour, 20.0);
        let summary = tokio::time::timeout(Duration::from_secs(90), bridge)
            .await
            .expect("the bridge finishes")
            .unwrap();
        let events = log.lock().unwrap().clone();
        assert!(summary.all_visited, "{flavour:?}: {:?}", names(&events));
        let mut visited: Vec<String> = summary.visited.iter().map(|(t, _, _)| t.clone()).collect();
        visited.sort();
        assert_eq!(
            visited,
            vec!["t1", "t2", "t3", "t4", "t5"],
            "each target reached exactly once"
        );
        assert_eq!(
            names(&events)
                .iter()
                .filter(|n| **n == "mission_started")
                .count(),
            3
        );
        // Every upload was read back and compared (ArduPilot's home slot excepted).
        let done: Vec<bool> = events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::Pipeline {
                    event: PipelineEvent::UploadDone { verified, .. },
                    ..
                } => Some(*verified),
                _ => None,
            })
            .collect();
        assert_eq!(
            done,
            vec![true; 6],
            "mission and fence for each of three vehicles, verified"
        );
        // Every target appears in exactly one uploaded mission, and every leg avoids the zone.
        let zone = mavfleet::geometry::ObstacleSet::new(
            vec![mavfleet::geometry::Polygon::rect(80.0, 10.0, 110.0, 70.0).unwrap()],
            0.0,
            0.3,
        );
        let mut target_hits = vec![0; targets.len()];
        for s in &sims.states {
            let snap = s.lock().unwrap().clone().unwrap();
            let pts = mission_points(&snap);
            for w in pts.windows(2) {
                assert!(
                    zone.segment_is_free(w[0], w[1]) || (w[0] - w[1]).norm() < 0.5,
                    "leg {w:?} crosses the zone"
                );
            }
            for p in &pts {
                for (k, t) in targets.iter().enumerate() {
                    if (p.x - t.0).abs() < 0.05 && (p.y - t.1).abs() < 0.05 {
                        target_hits[k] += 1;
                    }
                }
            }
        }
        assert_eq!(target_hits, vec![1; targets.len()], "{flavour:?}");
        let _ = sims.stop.send(true);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_vehicle_s_targets_are_reallocated_to_the_survivors() {
    lost_vehicle_s_targets_reallocated(Flavour::Generic, None).await;
}

/// ArduCopters refusing arming for 9 s after boot, with only two quick retries configured for
/// everything else: the arming window, not `attempts`, decides.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ardupilot_vehicles_refusing_arming_for_nine_seconds_lose_one_and_finish() {
    lost_vehicle_s_targets_reallocated(Flavour::ArduPilot, Some(9.0)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn px4_vehicles_lose_one_and_finish() {
    lost_vehicle_s_targets_reallocated(Flavour::Px4, None).await;
}

async fn lost_vehicle_s_targets_reallocated(flavour: Flavour, arm_after: Option<f64>) {
    let targets: Vec<(f64, f64)> = (0..6)
        .map(|k| (300.0 + 40.0 * (k % 2) as f64, 40.0 * (k / 2) as f64))
        .collect();
    let text = fleet_file(3, &targets, "").replace(
        "step_timeout_s = 0.3\n",
        "step_timeout_s = 0.3\nattempts = 2\nbackoff_s = 0.1\n",
    );
    let mut running = start_bridge(&text).await;
    let addr = running.addr;
    let sims = start_sims_with(addr, 3, 10.0, 0.0, |_, cfg| {
        cfg.flavour = flavour;
        cfg.arm_after = arm_after.map(Duration::from_secs_f64);
    });
    // Silence vehicle 2 once all three missions have started (mid-mission: the targets are 350 m away).
    wait_for(&mut running.names, "mission_started", 3).await;
    sims.controls[1].silent.store(true, Ordering::Relaxed);
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(
        summary.visited.iter().all(|(_, v, _)| v != "uav2"),
        "the lost vehicle visited nothing: {:?}",
        summary.visited
    );
    let lost = events
        .iter()
        .position(
            |e| matches!(&e.kind, EventKind::VehicleLost { vehicle, .. } if vehicle == "uav2"),
        )
        .expect("loss detected");
    let replan = events
        .iter()
        .position(|e| matches!(&e.kind, EventKind::Replan { .. }))
        .expect("replanned");
    assert!(replan > lost);
    // The replan gives every unvisited target to exactly one survivor.
    let EventKind::Plan { vehicles, .. } = &events[replan - 1].kind else {
        panic!("{:?}", events[replan - 1])
    };
    let mut given: Vec<&String> = vehicles.iter().flat_map(|(_, t)| t).collect();
    given.sort();
    let before = given.len();
    given.dedup();
    assert_eq!(given.len(), before, "no target twice");
    assert!(vehicles.iter().all(|(v, _)| v != "uav2"));
    // Exactly the unvisited targets: nothing visited is flown again, nothing is dropped.
    let reached_before: Vec<String> = events[..replan]
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::TargetReached { target, .. } => Some(target.clone()),
            _ => None,
        })
        .collect();
    let mut expected: Vec<String> = (1..=targets.len())
        .map(|k| format!("t{k}"))
        .filter(|t| !reached_before.contains(t))
        .collect();
    expected.sort();
    let given: Vec<String> = given.into_iter().cloned().collect();
    assert_eq!(given, expected);
    // Every survivor holds its new mission within heartbeat_timeout_s + 2 s of the silence.
    let acked_by = events[replan..]
        .iter()
        .filter(|e| {
            matches!(
                &e.kind,
                EventKind::Pipeline {
                    event: PipelineEvent::UploadDone {
                        kind: MissionKind::Mission,
                        ..
                    },
                    ..
                }
            )
        })
        .map(|e| e.t)
        .fold(0.0, f64::max);
    assert!(
        acked_by - events[lost].t < 2.0,
        "survivors acknowledged by {acked_by}"
    );
    let lost_at = events[lost].t;
    let replanned_at = events[replan].t;
    assert!(
        replanned_at - lost_at < 2.0,
        "replan within 2 s of the loss"
    );
    let _ = sims.stop.send(true);
}

/// The README's main job: the demo flies all 12 targets, losing one vehicle on the way.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_demo_visits_every_target_despite_the_lost_vehicle() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/paper_6x12.toml"
    ))
    .unwrap();
    let s = place::<Placed>(Source::text(&text, std::path::Path::new("paper_6x12.toml")))
        .map(|p| p.scenario)
        .unwrap();
    let report = mavfleet::bench::demo::run(&s, mavfleet::bench::demo::DemoOptions::default())
        .await
        .unwrap();
    let kinds = names(&report.events);
    assert!(report.all_visited, "{kinds:?}");
    assert!(
        kinds.contains(&"vehicle_lost") && kinds.contains(&"replan"),
        "{kinds:?}"
    );
    let reached: Vec<&String> = report
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::TargetReached { vehicle, .. } => Some(vehicle),
            _ => None,
        })
        .collect();
    assert_eq!(reached.len(), 12, "every target once");
    assert!(report.lost.is_some());
}

/// An operator's ground station (system 250) that talks to the bridge over its own link.
async fn operator(
    bridge_addr: std::net::SocketAddr,
) -> (
    mavfleet::link::LinkHandle,
    tokio::sync::mpsc::UnboundedReceiver<mavfleet::link::LinkEvent>,
) {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let me = mavfleet::link::Identity {
        system: 250,
        component: 190,
        heartbeat: Some(Duration::from_secs(1)),
    };
    let l = mavfleet::link::spawn(
        9,
        mavfleet::link::LinkAddress::UdpOut(bridge_addr.into()),
        me,
        tx,
    );
    assert!(matches!(
        rx.recv().await,
        Some(mavfleet::link::LinkEvent::Opened { .. })
    ));
    (l, rx)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_fence_and_new_targets_replan_the_fleet_around_the_new_zone() {
    use mavfleet::mavlink::items::{fence_items, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
    use mavfleet::mavlink::transfer::{Outcome, Upload};
    use mavfleet::mavlink::{Endpoint, MissionKind, RetryConfig};
    let targets: Vec<(f64, f64)> = (0..3).map(|k| (380.0, 40.0 * k as f64)).collect();
    let mut running = start_bridge(&fleet_file(3, &targets, "")).await;
    let addr = running.addr;
    let sims = start_sims(addr, 3, Flavour::Generic, 5.0);
    wait_for(&mut running.names, "mission_started", 3).await;
    // A wall across every straight path to the targets.
    let wall = [
        (150.0, -150.0),
        (200.0, -150.0),
        (200.0, 300.0),
        (150.0, 300.0),
    ];
    let fence = fence_items(&[FenceRegion::Polygon {
        vertices: wall.iter().map(|&(e, n)| geodetic_e7(e, n)).collect(),
        inclusion: false,
    }]);
    let (op, mut op_events) = operator(addr).await;
    let bridge_ep = Endpoint::new(245, 190);
    let retry = RetryConfig {
        step_timeout: Duration::from_millis(300),
        retries: 5,
    };
    let mut up = Upload::new(
        Endpoint::new(250, 190),
        bridge_ep,
        MissionKind::Fence,
        fence,
        retry,
        std::time::Instant::now(),
    );
    let r = mavfleet::link::session::run_transfer(&mut up, &op, 245, &mut op_events).await;
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    // Two new targets as NAV_WAYPOINTs.
    let new: Vec<MissionItem> = [(380.0, 250.0), (300.0, 260.0)]
        .iter()
        .enumerate()
        .map(|(i, &(e, n))| {
            let (la, lo) = geodetic_e7(e, n);
            MissionItem::global(i as u16, CMD_NAV_WAYPOINT, la, lo, 20.0)
        })
        .collect();
    let mut up = Upload::new(
        Endpoint::new(250, 190),
        bridge_ep,
        MissionKind::Mission,
        new,
        retry,
        std::time::Instant::now(),
    );
    let r = mavfleet::link::session::run_transfer(&mut up, &op, 245, &mut op_events).await;
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");

    let (summary, events) = running.finish().await;
    let kinds = names(&events);
    assert!(summary.all_visited, "{kinds:?}");
    assert!(
        kinds.contains(&"fence_received") && kinds.contains(&"targets_received"),
        "{kinds:?}"
    );
    let mut visited: Vec<String> = summary.visited.iter().map(|(t, _, _)| t.clone()).collect();
    visited.sort();
    assert_eq!(visited, vec!["op1", "op2", "t1", "t2", "t3"]);
    // The missions the vehicles hold now avoid the new zone on every leg.
    let zone = mavfleet::geometry::Polygon::rect(150.0, -150.0, 200.0, 300.0).unwrap();
    assert_missions_avoid(&sims, zone, "the operator's zone");
    let _ = sims.stop.send(true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_that_never_appears_is_reported_and_the_others_fly_its_share() {
    let targets = [(120.0, 0.0), (140.0, 60.0), (100.0, 120.0), (160.0, -40.0)];
    let text =
        fleet_file(3, &targets, "").replace("startup_timeout_s = 10.0", "startup_timeout_s = 1.0");
    let (summary, events, sims) = fly(text, |addr| {
        Some(start_sims(addr, 2, Flavour::Generic, 20.0))
    })
    .await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::VehicleMissing { vehicle } if vehicle == "uav3")));
    assert!(summary.visited.iter().all(|(_, v, _)| v != "uav3"));
    let _ = sims.map(|s| s.stop.send(true));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_that_refuses_every_upload_is_given_up_and_its_targets_reallocated() {
    let targets = [
        (120.0, 0.0),
        (140.0, 60.0),
        (100.0, 120.0),
        (160.0, -40.0),
        (130.0, 90.0),
    ];
    let text = fleet_file(3, &targets, "").replace(
        "step_timeout_s = 0.3\n",
        "step_timeout_s = 0.3\nattempts = 3\nbackoff_s = 0.05\n",
    );
    let (summary, events, sims) = fly(text, |addr| {
        Some(start_sims_with(addr, 3, 20.0, 0.0, |v, cfg| {
            if v == 1 {
                // uav2 answers every MISSION_COUNT with NO_SPACE, forever.
                cfg.flavour = Flavour::ArduPilot;
                cfg.uploads_refused_for = Duration::from_secs(1_000_000);
            }
        }))
    })
    .await;
    assert!(summary.all_visited, "{:?}", names(&events));
    let failures: Vec<&EventKind> = events
        .iter()
        .map(|e| &e.kind)
        .filter(|k| {
            matches!(k, EventKind::Pipeline {
                vehicle,
                event: PipelineEvent::UploadFailed { .. },
            } if vehicle == "uav2")
        })
        .collect();
    assert_eq!(failures.len(), 3, "three attempts: {failures:?}");
    assert!(matches!(failures[2], EventKind::Pipeline {
            event: PipelineEvent::UploadFailed { final_attempt: true, reason, .. }, ..
        } if reason.contains("NO_SPACE")));
    assert!(events.iter().any(
        |e| matches!(&e.kind, EventKind::Replan { trigger, .. } if *trigger == Trigger::GaveUp("uav2".into()))
    ));
    assert!(summary.visited.iter().all(|(_, v, _)| v != "uav2"));
    let _ = sims.map(|s| s.stop.send(true));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_fleet_completes_over_a_link_losing_twenty_percent_of_messages() {
    let targets = [(120.0, 0.0), (140.0, 60.0), (100.0, 120.0), (160.0, -40.0)];
    let (summary, events, sims) = fly(fleet_file(3, &targets, ""), |addr| {
        Some(start_sims_with(addr, 3, 10.0, 0.2, |_, _| {}))
    })
    .await;
    assert!(summary.all_visited, "{:?}", names(&events));
    let dropped: u64 = sims
        .as_ref()
        .unwrap()
        .controls
        .iter()
        .map(|c| c.dropped_in.load(Ordering::Relaxed) + c.dropped_out.load(Ordering::Relaxed))
        .sum();
    assert!(dropped > 20, "loss was injected ({dropped} dropped)");
    let _ = sims.map(|s| s.stop.send(true));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bridge_flies_pymavlink_vehicles() {
    let python = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(python.exists(), "run scripts/setup.sh first");
    let targets = [(120.0, 0.0), (140.0, 60.0), (100.0, 120.0)];
    // The pymavlink vehicle must honour our NAV_DELAY / NAV_LOITER_TIME items too: t2 comes
    // at least 30 s of vehicle time (3 s here at speedup 10) after t1.
    let timing = "[[timing]]\nfirst = \"t1\"\nthen = \"t2\"\ngap = 30.0\n";
    let mut child = None;
    let (summary, events, _) = fly(fleet_file(3, &targets, timing), |addr| {
        // "=" keeps argparse from reading the negative latitude as an option.
        let home = format!(
            "--home={},{},{}",
            ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m
        );
        child = Some(
            tokio::process::Command::new(&python)
                .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/sitl/vehicle.py"))
                .args([
                    "--system-id",
                    "1",
                    "--count",
                    "3",
                    "--connect",
                    &format!("udpout:{addr}"),
                    &home,
                    "--speedup",
                    "10",
                ])
                .stdout(std::process::Stdio::null())
                .kill_on_drop(true)
                .spawn()
                .unwrap(),
        );
        None
    })
    .await;
    assert!(summary.all_visited, "{:?}", names(&events));
    let (_, at1) = visit_time(&summary, "t1");
    let (_, at2) = visit_time(&summary, "t2");
    assert!(
        at2 - at1 >= 2.2,
        "t2 {at2} only {} s after t1 {at1}",
        at2 - at1
    );
    let started = names(&events)
        .iter()
        .filter(|n| **n == "mission_started")
        .count();
    assert!(started >= 2, "{:?}", names(&events));
    if let Some(mut c) = child {
        c.kill().await.ok();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pymavlink_ground_station_fence_upload_makes_the_fleet_fly_around_the_new_zone() {
    let python = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(python.exists(), "run scripts/setup.sh first");
    let targets: Vec<(f64, f64)> = (0..3).map(|k| (380.0, 60.0 * k as f64)).collect();
    let mut running = start_bridge(&fleet_file(3, &targets, "")).await;
    let addr = running.addr;
    let sims = start_sims(addr, 3, Flavour::ArduPilot, 5.0);
    wait_for(&mut running.names, "mission_started", 3).await;
    let frame = LocalFrame::new(ORIGIN);
    let corner = |e: f64, n: f64| {
        let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
        format!("{:.7},{:.7}", g.lat_deg, g.lon_deg)
    };
    let wall = [
        corner(150.0, -150.0),
        corner(200.0, -150.0),
        corner(200.0, 300.0),
        corner(150.0, 300.0),
    ];
    let out = tokio::process::Command::new(&python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/sitl/gcs.py"))
        .args([
            "--target-system",
            "245",
            "--target-component",
            "190",
            "--connect",
            &format!("udpout:{addr}"),
            "--timeout",
            "20",
        ])
        // "=" keeps argparse from reading the negative latitude as an option.
        .arg(format!("--fence-only={}", wall.join(";")))
        .output()
        .await
        .unwrap();
    assert!(
        out.status.success(),
        "{} {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(events.iter().any(
        |e| matches!(&e.kind, EventKind::Replan { trigger, .. } if *trigger == Trigger::FenceReceived)
    ));
    let zone = mavfleet::geometry::Polygon::rect(150.0, -150.0, 200.0, 300.0).unwrap();
    assert_missions_avoid(&sims, zone, "the zone uploaded by pymavlink");
    let _ = sims.stop.send(true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_that_comes_back_is_readmitted_at_the_next_replan() {
    use mavfleet::mavlink::items::{MissionItem, CMD_NAV_WAYPOINT};
    use mavfleet::mavlink::transfer::{Outcome, Upload};
    use mavfleet::mavlink::{Endpoint, MissionKind, RetryConfig};
    let targets: Vec<(f64, f64)> = (0..3).map(|k| (400.0, 60.0 * k as f64)).collect();
    let mut running = start_bridge(&fleet_file(3, &targets, "")).await;
    let addr = running.addr;
    let sims = start_sims(addr, 3, Flavour::Generic, 4.0);
    wait_for(&mut running.names, "mission_started", 3).await;
    sims.controls[1].silent.store(true, Ordering::Relaxed);
    wait_for(&mut running.names, "vehicle_lost", 1).await;
    sims.controls[1].silent.store(false, Ordering::Relaxed);
    wait_for(&mut running.names, "vehicle_returned", 1).await;
    // A new target triggers the next replan, which must include the returned vehicle.
    let (op, mut op_events) = operator(addr).await;
    let (la, lo) = geodetic_e7(-40.0, 60.0);
    let items = vec![MissionItem::global(0, CMD_NAV_WAYPOINT, la, lo, 20.0)];
    let retry = RetryConfig {
        step_timeout: Duration::from_millis(300),
        retries: 5,
    };
    let mut up = Upload::new(
        Endpoint::new(250, 190),
        Endpoint::new(245, 190),
        MissionKind::Mission,
        items,
        retry,
        std::time::Instant::now(),
    );
    let r = mavfleet::link::session::run_transfer(&mut up, &op, 245, &mut op_events).await;
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    let plan = events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::Plan {
                trigger, vehicles, ..
            } if *trigger == Trigger::TargetsReceived => Some(vehicles.clone()),
            _ => None,
        })
        .expect("a replan for the new target");
    assert!(
        plan.iter().any(|(v, _)| v == "uav2"),
        "uav2 is back in the plan: {plan:?}"
    );
    let _ = sims.stop.send(true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_without_targets_gets_only_its_finish_and_stays_on_the_ground() {
    // One target right next to uav1's home: uav2 has nothing to do.
    let (summary, events, sims) = fly(fleet_file(2, &[(-40.0, 0.0)], ""), |addr| {
        Some(start_sims(addr, 2, Flavour::Generic, 10.0))
    })
    .await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert_eq!(
        names(&events)
            .iter()
            .filter(|n| **n == "mission_started")
            .count(),
        1
    );
    let sims = sims.unwrap();
    let snap = sims.states[1].lock().unwrap().clone().unwrap();
    let commands: Vec<u16> = snap.mission.iter().map(|it| it.command).collect();
    assert_eq!(
        commands,
        vec![mavfleet::mavlink::items::CMD_NAV_LOITER_UNLIM],
        "only the finish"
    );
    assert!(!snap.armed);
    let _ = sims.stop.send(true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn timing_constraints_make_vehicles_wait_for_real_and_are_replanned_after_a_loss() {
    // t1 must be visited at least 40 s before t2; one target per vehicle (n_max = 1), so uav2
    // waits after takeoff with a NAV_DELAY. At speedup 20, 40 s of vehicle time is 2 s here.
    let timing = "[[timing]]\nfirst = \"t1\"\nthen = \"t2\"\ngap = 40.0\n";
    let text = fleet_file(2, &[(100.0, 0.0), (100.0, 40.0)], timing)
        .replace("alpha = 0.1\n", "alpha = 0.1\nn_max = 1\n");
    for lose_uav2 in [false, true] {
        let mut running = start_bridge(&text).await;
        let sims = start_sims(running.addr, 2, Flavour::ArduPilot, 20.0);
        if lose_uav2 {
            // uav2 goes silent while it waits: uav1 must take t2, still 40 s after t1.
            wait_for(&mut running.names, "target_reached", 1).await;
            sims.controls[1].silent.store(true, Ordering::Relaxed);
        }
        let (summary, events) = running.finish().await;
        assert!(summary.all_visited, "{:?}", names(&events));
        let (v1, at1) = visit_time(&summary, "t1");
        let (v2, at2) = visit_time(&summary, "t2");
        assert_eq!(v1, "uav1");
        assert!(
            at2 - at1 >= 1.5,
            "lose_uav2={lose_uav2}: t2 {at2} only {} s after t1 {at1}",
            at2 - at1
        );
        let delay_of = |k: usize| {
            let snap = sims.states[k].lock().unwrap().clone().unwrap();
            snap.mission
                .iter()
                .find(|it| it.command == 93)
                .map(|it| it.param1)
        };
        if lose_uav2 {
            assert_eq!(v2, "uav1", "the survivor takes t2");
            assert!(
                events
                    .iter()
                    .any(|e| matches!(e.kind, EventKind::Replan { .. })),
                "{:?}",
                names(&events)
            );
            let d = delay_of(0).expect("uav1's new mission waits with NAV_DELAY");
            assert!(d > 20.0, "delay {d}");
        } else {
            assert_eq!(v2, "uav2");
            let d = delay_of(1).expect("uav2's mission starts with a NAV_DELAY");
            assert!((30.0..=45.0).contains(&d), "delay {d}");
            assert!(delay_of(0).is_none());
        }
        let _ = sims.stop.send(true);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn when_every_vehicle_seemed_lost_the_first_to_return_gets_the_work_again() {
    // Both vehicles go silent mid-mission (a ground-side outage): the replan fails with nobody
    // left, and when they are heard again their targets have no live vehicle, so the bridge
    // replans at once instead of waiting for another trigger.
    let targets = [(400.0, 0.0), (400.0, 60.0)];
    let mut running = start_bridge(&fleet_file(2, &targets, "")).await;
    let sims = start_sims(running.addr, 2, Flavour::Generic, 4.0);
    wait_for(&mut running.names, "mission_started", 2).await;
    for c in &sims.controls {
        c.silent.store(true, Ordering::Relaxed);
    }
    wait_for(&mut running.names, "vehicle_lost", 2).await;
    // Silent until the replan (after its settle window) has found nobody to plan for.
    wait_for(&mut running.names, "plan_failed", 1).await;
    for c in &sims.controls {
        c.silent.store(false, Ordering::Relaxed);
    }
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(
        events
            .iter()
            .any(|e| matches!(&e.kind, EventKind::PlanFailed { .. })),
        "{:?}",
        names(&events)
    );
    assert!(
        events.iter().any(|e| matches!(
            &e.kind,
            EventKind::Replan { trigger, .. } if matches!(trigger, Trigger::VehicleReturned(_))
        )),
        "{:?}",
        names(&events)
    );
    let _ = sims.stop.send(true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn crossing_vehicles_fly_on_different_altitude_layers() {
    // Capabilities force uav1 (home at y = 0) to the north-east target and uav2 (home at
    // y = 40) to the south-east one: their paths cross mid-way at the same time.
    let text = fleet_file(2, &[(100.0, 40.0), (100.0, 0.0)], "")
        .replace(
            "alpha = 0.1\n",
            "alpha = 0.1\nseparation = 10.0\ndeconflict = \"altitude\"\naltitude_step = 10.0\n",
        )
        .replace(
            "system_id = 1\n",
            "system_id = 1\ncapabilities = [\"north\"]\n",
        )
        .replace(
            "system_id = 2\n",
            "system_id = 2\ncapabilities = [\"south\"]\n",
        )
        .replace(
            "pos = [100.0, 40.0]\n",
            "pos = [100.0, 40.0]\ntype = \"north\"\n",
        )
        .replace(
            "pos = [100.0, 0.0]\n",
            "pos = [100.0, 0.0]\ntype = \"south\"\n",
        );
    let running = start_bridge(&text).await;
    let sims = start_sims(running.addr, 2, Flavour::ArduPilot, 10.0);
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert_eq!(visit_time(&summary, "t1").0, "uav1");
    let altitudes: Vec<f32> = sims
        .states
        .iter()
        .map(|s| {
            let snap = s.lock().unwrap().clone().unwrap();
            snap.mission
                .iter()
                .find(|it| it.seq > 0 && it.command == 16 && it.x != 0)
                .map(|it| it.z)
                .unwrap()
        })
        .collect();
    let mut sorted = altitudes.clone();
    sorted.sort_by(f32::total_cmp);
    assert_eq!(
        sorted,
        vec![20.0, 30.0],
        "one layer 10 m above the other: {altitudes:?}"
    );
    let _ = sims.stop.send(true);
}
