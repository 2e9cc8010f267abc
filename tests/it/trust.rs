//! Who the bridge believes, over real loopback sockets: a spoofer claiming a fleet vehicle from
//! another address, and signed links against pymavlink's own signing.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use mavfleet::bridge::events::{EventKind, PipelineEvent};
use mavfleet::link::{self, Identity, LinkAddress, LinkEvent};
use mavfleet::mavlink::dialect;
use mavfleet::mavlink::Msg;
use mavfleet::sim::Flavour;

use crate::bridge_support::*;

/// Messages that would hand a vehicle's mission or control to whoever receives them.
fn is_control(msg: &Msg) -> bool {
    matches!(
        msg,
        Msg::MISSION_COUNT(_)
            | Msg::MISSION_ITEM_INT(_)
            | Msg::COMMAND_LONG(_)
            | Msg::COMMAND_INT(_)
            | Msg::MISSION_CLEAR_ALL(_)
    )
}

/// Claims to be system 1 from its own address at 20 Hz: armed HEARTBEATs, a position 5 km
/// north of the field, and MISSION_ITEM_REACHED for every seq. Sets `hijacked` if the bridge
/// ever sends it a mission or a command.
fn spawn_spoofer(bridge: std::net::SocketAddr, hijacked: Arc<AtomicBool>) {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let me = Identity {
        system: 1,
        component: 1,
        heartbeat: None,
    };
    let l = link::spawn(40, LinkAddress::UdpOut(bridge.into()), me, tx);
    tokio::spawn(async move {
        while let Some(ev) = rx.recv().await {
            if let LinkEvent::Frame { frame, .. } = ev {
                if is_control(&frame.msg) && mavfleet::mavlink::target_system(&frame.msg) == Some(1)
                {
                    hijacked.store(true, Ordering::Relaxed);
                }
            }
        }
    });
    let (lat, lon) = geodetic_e7(0.0, 5_000.0);
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        for k in 0u32.. {
            tick.tick().await;
            let hb = Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
                custom_mode: 3,
                mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
                autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                base_mode: dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                system_status: dialect::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            let pos = Msg::GLOBAL_POSITION_INT(dialect::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: k * 50,
                lat,
                lon,
                alt: 604_000,
                relative_alt: 20_000,
                vx: 0,
                vy: 0,
                vz: 0,
                hdg: 0,
            });
            let reached = Msg::MISSION_ITEM_REACHED(dialect::MISSION_ITEM_REACHED_DATA {
                seq: (k % 60) as u16,
            });
            for m in [hb, pos, reached] {
                if !l.send(None, m) {
                    return;
                }
            }
        }
    });
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spoofer_claiming_a_vehicle_from_another_address_hijacks_nothing() {
    let targets = [(150.0, -20.0), (180.0, 60.0), (150.0, 120.0), (220.0, 20.0)];
    let mut running = start_bridge(&fleet_file(2, &targets, "")).await;
    let addr = running.addr;
    let sims = start_sims(addr, 2, Flavour::ArduPilot, 5.0);
    wait_for(&mut running.names, "vehicle_discovered", 2).await;
    let hijacked = Arc::new(AtomicBool::new(false));
    spawn_spoofer(addr, hijacked.clone());
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    assert!(
        !hijacked.load(Ordering::Relaxed),
        "the spoofer was sent a mission or a command"
    );
    // The fake position was not planned from: uav1's takeoff is where uav1 really is.
    let snap = sims.states[0].lock().unwrap().clone().unwrap();
    let takeoff = snap
        .mission
        .iter()
        .find(|it| it.command == mavfleet::mavlink::items::CMD_NAV_TAKEOFF)
        .expect("uav1 holds a mission with a takeoff");
    let (home_lat, home_lon) = geodetic_e7(-50.0, 0.0);
    assert!(
        (takeoff.x - home_lat).abs() < 500 && (takeoff.y - home_lon).abs() < 500,
        "takeoff at {},{} is not uav1's home",
        takeoff.x,
        takeoff.y
    );
    // The spoofed MISSION_ITEM_REACHED burst counted nothing: every target uav1 is credited
    // with was reached after flying there (at least 100 m at 10 m/s, simulated 5x faster).
    let started = events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::Pipeline {
                vehicle,
                event: PipelineEvent::MissionStarted { .. },
            } if vehicle == "uav1" => Some(e.t),
            _ => None,
        })
        .expect("uav1 started");
    for e in &events {
        if let EventKind::TargetReached { vehicle, target } = &e.kind {
            if vehicle == "uav1" {
                assert!(
                    e.t - started > 1.5,
                    "{target} counted {:.2} s after the start",
                    e.t - started
                );
            }
        }
    }
    let suspected: Vec<u64> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::SpoofSuspected { vehicle, count, .. } if vehicle == "uav1" => Some(*count),
            _ => None,
        })
        .collect();
    assert!(
        suspected.len() >= 2 && suspected[..2] == [1, 10],
        "{suspected:?}"
    );
    let _ = sims.stop.send(true);
}

/// One pymavlink vehicle process for `first..first+count`, homes as `start_sims` places them,
/// signing with `key` when given.
fn pymavlink(
    addr: std::net::SocketAddr,
    first: u8,
    count: u8,
    key: Option<&std::path::Path>,
) -> tokio::process::Child {
    let frame = mavfleet::geodesy::LocalFrame::new(ORIGIN);
    let h = frame.to_geodetic(nalgebra::Vector3::new(
        -50.0,
        40.0 * f64::from(first - 1),
        0.0,
    ));
    let mut c = tokio::process::Command::new(crate::interop::python());
    c.arg(crate::interop::sitl("vehicle.py"))
        .args([
            "--system-id",
            &first.to_string(),
            "--count",
            &count.to_string(),
        ])
        .arg(format!("--connect=udpout:{addr}"))
        .arg(format!(
            "--home={},{},{}",
            h.lat_deg, h.lon_deg, ORIGIN.alt_m
        ))
        .args(["--speedup", "5"]);
    if let Some(k) = key {
        c.arg("--signing-key").arg(k);
    }
    c.stdout(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_required_signed_link_flies_pymavlink_signed_vehicles_and_drops_everyone_else() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("fleet.key");
    std::fs::write(&key, "a passphrase both sides hash\n").unwrap();
    let wrong = dir.path().join("wrong.key");
    std::fs::write(&wrong, "another passphrase\n").unwrap();
    let targets = [(120.0, -20.0), (150.0, 40.0), (120.0, 100.0)];
    let text = fleet_file(4, &targets, "")
        .replace(
            "links = [\"udpin:127.0.0.1:0\"]",
            &format!(
                "links = [{{ address = \"udpin:127.0.0.1:0\", signing = \"required\", \
                 signing_key_file = \"{}\" }}]",
                key.display()
            ),
        )
        .replace("startup_timeout_s = 10.0", "startup_timeout_s = 4.0");
    let running = start_bridge(&text).await;
    let addr = running.addr;
    // uav1 and uav2 sign with the fleet key; uav3 does not sign; uav4 signs with another key.
    let _signed = pymavlink(addr, 1, 2, Some(&key));
    let _unsigned = pymavlink(addr, 3, 1, None);
    let _wrong = pymavlink(addr, 4, 1, Some(&wrong));
    let (summary, events) = running.finish().await;
    assert!(summary.all_visited, "{:?}", names(&events));
    let discovered: Vec<&String> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleDiscovered { vehicle, .. } => Some(vehicle),
            _ => None,
        })
        .collect();
    assert_eq!(
        discovered,
        ["uav1", "uav2"],
        "only the signed vehicles are heard"
    );
    let last = events
        .iter()
        .rev()
        .find_map(|e| match e.kind {
            EventKind::LinkStats {
                signed_ok,
                unsigned_dropped,
                bad_signature,
                ..
            } => Some((signed_ok, unsigned_dropped, bad_signature)),
            _ => None,
        })
        .expect("link statistics at the end");
    let (signed_ok, unsigned_dropped, bad_signature) = last;
    assert!(signed_ok > 50, "{last:?}");
    assert!(unsigned_dropped > 0, "uav3's unsigned frames: {last:?}");
    assert!(
        bad_signature > 0,
        "uav4's frames under another key: {last:?}"
    );
}
