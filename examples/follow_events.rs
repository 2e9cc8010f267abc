//! Follow the bridge's events as typed values: two simulated PX4 vehicles fly four targets;
//! each event is matched by kind, and printed as its summary line (`Display`) and its JSON
//! line (`io::events::to_json_line`, the event log's format).
//!
//! `cargo run --example follow_events`

use std::path::Path;
use std::sync::{Arc, Mutex};

use mavfleet::bridge::events::{Event, EventKind, PipelineEvent};
use mavfleet::bridge::run::run;
use mavfleet::fleet::FleetConfig;
use mavfleet::geodesy::{LatLonAlt, LocalFrame};
use mavfleet::io::events::to_json_line;
use mavfleet::io::scenario_file::{place, Source};
use mavfleet::sim::{spawn_udp, Flavour, SimConfig, SimControl, SimLink};
use nalgebra::Vector3;
use tokio::sync::{mpsc, oneshot, watch};

const ORIGIN: LatLonAlt = LatLonAlt::new(47.3977, 8.5456, 488.0);

const FLEET: &str = r#"
coordinates = "local"
[origin]
lat = 47.3977
lon = 8.5456
alt = 488.0
[bridge]
links = ["udpin:127.0.0.1:0"]
altitude_m = 20.0
on_finish = "loiter"
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
system_id = 1
speed = 10.0
[[vehicle]]
id = "uav2"
system_id = 2
speed = 10.0
[[waypoint]]
id = "a"
pos = [80.0, 0.0]
[[waypoint]]
id = "b"
pos = [120.0, 30.0]
[[waypoint]]
id = "c"
pos = [80.0, 60.0]
[[waypoint]]
id = "d"
pos = [120.0, 90.0]
"#;

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let config = place::<FleetConfig>(Source::text(FLEET, Path::new("fleet.toml")))?;
    let (tx, mut events) = mpsc::unbounded_channel::<Event>();
    let (ready_tx, ready_rx) = oneshot::channel();
    let on_event = move |e: &Event| {
        let _ = tx.send(e.clone());
    };
    let bridge = tokio::spawn(run(
        config,
        on_event,
        std::future::pending(),
        true,
        Some(ready_tx),
    ));
    let addr = ready_rx.await?[0];

    let (stop, stopped) = watch::channel(false);
    for v in 0..2u8 {
        let p = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(0.0, 60.0 * f64::from(v), 0.0));
        let mut cfg = SimConfig::new(v + 1, LatLonAlt::new(p.lat_deg, p.lon_deg, ORIGIN.alt_m));
        cfg.flavour = Flavour::Px4;
        cfg.speedup = 4.0;
        let link = SimLink {
            connect: addr,
            loss: 0.0,
            seed: 1,
            bind_port: None,
        };
        let (control, state) = (Arc::new(SimControl::default()), Arc::new(Mutex::new(None)));
        tokio::spawn(spawn_udp(cfg, link, control, state, stopped.clone()));
    }

    let (mut plans, mut reached, mut uploads) = (0, 0, 0);
    while let Some(e) = events.recv().await {
        println!("{e}");
        match &e.kind {
            EventKind::Plan { .. } => {
                plans += 1;
                // The same event as the event log writes it.
                println!("  {}", to_json_line(&e));
            }
            EventKind::TargetReached { .. } => reached += 1,
            EventKind::Pipeline {
                event: PipelineEvent::UploadDone { .. },
                ..
            } => uploads += 1,
            EventKind::AllTargetsVisited { .. } => break,
            _ => {}
        }
    }
    let summary = bridge.await?;
    let _ = stop.send(true);
    assert!(summary.all_visited);
    assert_eq!(reached, 4);
    println!("{plans} plan(s), {uploads} verified upload(s), {reached} targets reached");
    Ok(())
}
