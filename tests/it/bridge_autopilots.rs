//! The bridge over loopback UDP against vehicles that behave like the real autopilots
//! (research notes 9.1, 9.2): the independent pymavlink vehicles in their ArduPilot and PX4
//! flavours, one process each so that one can be lost, and a fleet whose last vehicle is first
//! heard after the plan, over a link losing a fifth of the messages both ways.

use std::sync::atomic::Ordering;

use mavfleet::bridge::events::{EventKind, PipelineEvent, Trigger};
use mavfleet::geodesy::{LatLonAlt, LocalFrame};
use nalgebra::Vector3;

use crate::bridge_support::*;

/// Vehicles start `attempts` = 2 quick retries: arming must wait on the vehicle, not on them.
fn fleet(targets: &[(f64, f64)]) -> String {
    fleet_file(
        3,
        targets,
        "[[nfz]]\nid = \"z1\"\nrect = [20.0, 10.0, 60.0, 60.0]\n",
    )
    .replace(
        "step_timeout_s = 0.3\n",
        "step_timeout_s = 0.3\nattempts = 2\nbackoff_s = 0.1\n",
    )
}

/// One pymavlink vehicle process per system id, homes as `start_sims` places them.
fn pymavlink_vehicles(addr: std::net::SocketAddr, flags: &[&str]) -> Vec<tokio::process::Child> {
    // Slow enough that a 9 s refusal outlasts the uploads (2.25 s here), fast enough to fly.
    let speedup = if flags.contains(&"--ardupilot") {
        "4"
    } else {
        "10"
    };
    let frame = LocalFrame::new(ORIGIN);
    (0..3)
        .map(|v| {
            let h = frame.to_geodetic(Vector3::new(-50.0, 40.0 * v as f64, 0.0));
            tokio::process::Command::new(crate::interop::python())
                .arg(crate::interop::sitl("vehicle.py"))
                .args(["--system-id", &(v + 1).to_string(), "--connect"])
                .arg(format!("udpout:{addr}"))
                .arg(format!(
                    "--home={},{},{}",
                    h.lat_deg, h.lon_deg, ORIGIN.alt_m
                ))
                .args(["--speedup", speedup])
                // Ephemeral ports: PX4's 18570 + instance would collide between tests.
                .args(["--local-port", "0"])
                .args(flags)
                .stdout(std::process::Stdio::null())
                .kill_on_drop(true)
                .spawn()
                .unwrap()
        })
        .collect()
}

async fn pymavlink_fleet_loses_a_vehicle(flags: &[&str]) {
    let targets = [
        (120.0, -20.0),
        (150.0, 40.0),
        (110.0, 110.0),
        (180.0, 0.0),
        (170.0, 90.0),
    ];
    let mut running = start_bridge(&fleet(&targets)).await;
    let mut vehicles = pymavlink_vehicles(running.addr, flags);
    wait_for(&mut running.names, "target_reached", 1).await;
    // The vehicle with the most targets still to fly: losing one that has flown all of its
    // own leaves nothing to re-allocate (the replan touches nobody).
    let (lost, index) = busiest_vehicle(&running.log.lock().unwrap());
    vehicles[index].kill().await.unwrap();
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{flags:?}: {:?}", names(&events));
    assert!(
        events.iter().any(|e| matches!(&e.kind,
            EventKind::Replan { trigger: Trigger::VehicleLost(v), .. } if *v == lost)),
        "{flags:?}: {:?}",
        names(&events)
    );
    // Every upload read back equal in meaning; nobody was given up.
    assert!(
        !events.iter().any(|e| matches!(
            e.kind,
            EventKind::Pipeline {
                event: PipelineEvent::UploadFailed { .. },
                ..
            }
        )),
        "{flags:?}: {:?}",
        names(&events)
    );
    assert!(events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Pipeline {
                event: PipelineEvent::UploadDone { verified, .. },
                ..
            } => Some(*verified),
            _ => None,
        })
        .all(|v| v));
    let started = names(&events)
        .iter()
        .filter(|n| **n == "mission_started")
        .count();
    // The survivors whose missions the replan changed start again; the others fly on.
    let restarted: usize = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Replan { touched, .. } => Some(touched.len()),
            _ => None,
        })
        .sum();
    assert!(restarted >= 1, "{flags:?}: {:?}", names(&events));
    assert!(
        started >= 3 + restarted,
        "three starts and the changed survivors' restarts: {started}"
    );
    let refused = events.iter().any(|e| {
        matches!(&e.kind,
        EventKind::VehicleStatus { text, .. } if text.starts_with("Arm") && text.contains(':'))
    });
    assert!(refused, "{flags:?}: arming was refused with a reason first");
}

/// The name and process index (`uav<i+1>`) of the vehicle of the latest plan with the most
/// targets not yet reached.
fn busiest_vehicle(events: &[mavfleet::bridge::events::Event]) -> (String, usize) {
    let plan = events
        .iter()
        .rev()
        .find_map(|e| match &e.kind {
            EventKind::Plan { vehicles, .. } => Some(vehicles.clone()),
            _ => None,
        })
        .expect("a plan before the first target is reached");
    let reached: Vec<&str> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::TargetReached { target, .. } => Some(target.as_str()),
            _ => None,
        })
        .collect();
    let (name, _) = plan
        .iter()
        .map(|(v, targets)| {
            let left = targets.iter().filter(|t| !reached.contains(&t.as_str()));
            (v.clone(), left.count())
        })
        .max_by_key(|(_, left)| *left)
        .filter(|(_, left)| *left > 0)
        .expect("a vehicle with targets left");
    let index = name.trim_start_matches("uav").parse::<usize>().unwrap() - 1;
    (name, index)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_ardupilots_refusing_arming_for_nine_seconds_fly_with_a_loss() {
    pymavlink_fleet_loses_a_vehicle(&["--ardupilot", "--arm-after", "9"]).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_px4s_refusing_arming_for_ten_seconds_after_their_first_position_fly_with_a_loss()
{
    pymavlink_fleet_loses_a_vehicle(&["--px4", "--arm-after", "40"]).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_first_heard_after_the_plan_gets_work_over_a_lossy_link() {
    // uav3 is far east, next to the last three targets; it is switched on after the first plan.
    let targets = [
        (120.0, 0.0),
        (140.0, 60.0),
        (420.0, 300.0),
        (440.0, 340.0),
        (400.0, 360.0),
    ];
    let text =
        fleet_file(3, &targets, "").replace("startup_timeout_s = 10.0", "startup_timeout_s = 2.0");
    let mut running = start_bridge(&text).await;
    let early = start_sims_with(running.addr, 2, 10.0, 0.2, |_, _| {});
    wait_for(&mut running.names, "plan", 1).await;
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(400.0, 320.0, 0.0));
    let late = start_sims_with(running.addr, 1, 10.0, 0.2, |_, cfg| {
        cfg.system_id = 3;
        cfg.home = LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m);
    });
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(
        events.iter().any(|e| matches!(&e.kind,
            EventKind::Replan { trigger: Trigger::VehicleJoined(v), .. } if v == "uav3")),
        "{:?}",
        names(&events)
    );
    for v in ["uav1", "uav2", "uav3"] {
        assert!(
            summary.visited.iter().any(|(_, by, _)| by == v),
            "{v} got work: {:?}",
            summary.visited
        );
    }
    let dropped: u64 = early
        .controls
        .iter()
        .chain(&late.controls)
        .map(|c| c.dropped_in.load(Ordering::Relaxed) + c.dropped_out.load(Ordering::Relaxed))
        .sum();
    assert!(dropped > 20, "loss was injected ({dropped} dropped)");
    let _ = (early.stop.send(true), late.stop.send(true));
}
