//! Start a bridge against simulated vehicles, as a test of your own would: three ArduCopter
//! models on loopback UDP, one of them silenced mid-mission; wait for the replan and the new
//! missions, then for every target to be visited.
//!
//! `cargo run --example bridge_in_a_test`

use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use mavfleet::bridge::events::{EventKind, MissionKind, PipelineEvent, Trigger};
use mavfleet::bridge::run::run;
use mavfleet::fleet::FleetConfig;
use mavfleet::geodesy::{LatLonAlt, LocalFrame};
use mavfleet::io::scenario_file::{place, Source};
use mavfleet::sim::{spawn_udp, Flavour, SimConfig, SimControl, SimLink};
use nalgebra::Vector3;
use tokio::sync::{mpsc, oneshot, watch};

const ORIGIN: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

fn fleet() -> String {
    let mut s = String::from(
        "coordinates = \"local\"\n[origin]\nlat = -35.3632\nlon = 149.1652\nalt = 584.0\n\
         [bridge]\nlinks = [\"udpin:127.0.0.1:0\"]\nheartbeat_timeout_s = 1.5\n\
         altitude_m = 20.0\non_finish = \"loiter\"\nwithhold_s = 0\n[planner]\nalpha = 0.1\n",
    );
    for v in 1..=3 {
        s += &format!("[[vehicle]]\nid = \"uav{v}\"\nsystem_id = {v}\nspeed = 10.0\n");
    }
    for (k, (e, n)) in [
        (150.0, -20.0),
        (180.0, 40.0),
        (150.0, 100.0),
        (220.0, 10.0),
        (230.0, 90.0),
        (120.0, 140.0),
    ]
    .iter()
    .enumerate()
    {
        s += &format!("[[waypoint]]\nid = \"t{}\"\npos = [{e}, {n}]\n", k + 1);
    }
    s
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let config = place::<FleetConfig>(Source::text(&fleet(), Path::new("fleet.toml")))?;
    // Every event as a typed value, on a channel the test awaits.
    let (tx, mut events) = mpsc::unbounded_channel();
    let on_event = move |e: &mavfleet::bridge::events::Event| {
        let _ = tx.send(e.kind.clone());
    };
    let (ready_tx, ready_rx) = oneshot::channel();
    let bridge = tokio::spawn(run(
        config,
        on_event,
        std::future::pending(),
        true,
        Some(ready_tx),
    ));
    let addr = ready_rx.await?[0];

    // Three simulated ArduCopters, 40 m apart, at four times real speed.
    let (stop, stopped) = watch::channel(false);
    let mut controls = Vec::new();
    for v in 0..3u8 {
        let p = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(-50.0, 40.0 * f64::from(v), 0.0));
        let mut cfg = SimConfig::new(v + 1, LatLonAlt::new(p.lat_deg, p.lon_deg, ORIGIN.alt_m));
        cfg.flavour = Flavour::ArduPilot;
        cfg.speedup = 4.0;
        let control = Arc::new(SimControl::default());
        controls.push(control.clone());
        let link = SimLink {
            connect: addr,
            loss: 0.0,
            seed: 1,
            bind_port: None,
        };
        let state = Arc::new(Mutex::new(None));
        tokio::spawn(spawn_udp(cfg, link, control, state, stopped.clone()));
    }

    // The first vehicle to reach a target goes silent with the rest of its work: the bridge
    // calls it lost and replans.
    let mut silenced = false;
    let mut replanned = false;
    while let Some(kind) = events.recv().await {
        match &kind {
            EventKind::TargetReached { vehicle, target } => {
                println!("{target} reached by {vehicle}");
                if !silenced {
                    let k: usize = vehicle.trim_start_matches("uav").parse()?;
                    controls[k - 1].silent.store(true, Ordering::Relaxed);
                    silenced = true;
                }
            }
            EventKind::Replan {
                trigger: Trigger::VehicleLost(v),
                touched,
                ..
            } => {
                println!("replanned after losing {v}: new missions for {touched:?}");
                replanned = true;
            }
            EventKind::Pipeline {
                vehicle,
                event:
                    PipelineEvent::UploadDone {
                        kind: MissionKind::Mission,
                        ..
                    },
            } if replanned => {
                println!("{vehicle} accepted its new mission");
            }
            EventKind::AllTargetsVisited { .. } => break,
            _ => {}
        }
    }
    let summary = bridge.await?;
    let _ = stop.send(true);
    assert!(summary.all_visited && replanned);
    println!("all {} targets visited", summary.visited.len());
    Ok(())
}
