//! `mavfleet bench --bridge`: the bridge's performance over real loopback sockets (numbers
//! belong here, never in timed tests): replan latency with six vehicles, and one bridge with
//! fifty simulated vehicles on a single udpin port. An I/O edge like the demo.

use std::fmt::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use tokio::sync::{oneshot, watch};

use crate::bridge::events::{Event, EventKind};
use crate::demo::{DemoOptions, DEMO_ORIGIN};
use crate::fleet::{BridgeSettings, Coordinates, Document, FleetVehicle, OnFinish};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::Point;
use crate::link::LinkAddress;
use crate::scenario::{Scenario, Waypoint};
use crate::sim::{spawn_udp, SimConfig, SimControl, SimLink};

/// CPU seconds (user + system) this process has used, from /proc (Linux).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Loss detection to the last survivor's upload acknowledged, from a demo run's events.
fn replan_latency(events: &[Event]) -> Option<(f64, f64)> {
    let lost = events
        .iter()
        .find(|e| matches!(e.kind, EventKind::VehicleLost { .. }))?
        .t;
    let after = |kind: &str| {
        events
            .iter()
            .filter(|e| {
                e.t >= lost
                    && matches!(&e.kind, EventKind::UploadDone { kind: k, .. } if *k == kind)
            })
            .map(|e| e.t)
            .fold(f64::NAN, f64::max)
    };
    Some((after("mission") - lost, after("fence") - lost))
}

pub async fn run(scenario_6x12: &Scenario, runs: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## replan latency, 6 vehicles (demo scenario, loopback UDP, {runs} runs)"
    );
    let _ = writeln!(
        out,
        "| run | loss -> missions acked (ms) | loss -> missions + fences acked (ms) |"
    );
    let _ = writeln!(out, "|---|---|---|");
    for r in 0..runs {
        match crate::demo::run(scenario_6x12, DemoOptions::default()).await {
            Ok(report) => match replan_latency(&report.events) {
                Some((m, f)) => {
                    let _ = writeln!(out, "| {} | {:.0} | {:.0} |", r + 1, m * 1e3, f * 1e3);
                }
                None => {
                    let _ = writeln!(out, "| {} | no loss recorded | |", r + 1);
                }
            },
            Err(e) => {
                let _ = writeln!(out, "| {} | demo failed: {e} | |", r + 1);
            }
        }
    }
    let _ = writeln!(
        out,
        "\n## one bridge, 50 simulated vehicles on one udpin port (n_max 1)"
    );
    let _ = writeln!(out, "{}", fifty(50).await);
    out
}

/// Time and CPU until every one of `n` vehicles has its mission acknowledged.
async fn fifty(n: usize) -> String {
    let frame = LocalFrame::new(DEMO_ORIGIN);
    let mut planner = crate::bench::open_config(0.1);
    planner.n_max = Some(1);
    let vehicles: Vec<FleetVehicle> = (0..n)
        .map(|i| FleetVehicle {
            id: format!("v{}", i + 1),
            system_id: Some(i as u8 + 1),
            start: None,
            speed: 10.0,
            capabilities: None,
            dynamics: crate::scenario::Dynamics::default(),
        })
        .collect();
    let waypoints: Vec<Waypoint> = (0..n)
        .map(|k| Waypoint {
            id: format!("t{}", k + 1),
            pos: Point::new(400.0 + 20.0 * (k % 10) as f64, 20.0 * (k / 10) as f64),
            kind: None,
        })
        .collect();
    let doc = Document {
        planner,
        coordinates: Coordinates::Local,
        origin: Some(DEMO_ORIGIN),
        bridge: Some(BridgeSettings {
            links: vec![crate::fleet::LinkConfig::plain(LinkAddress::UdpIn(
                std::net::SocketAddr::from(([127, 0, 0, 1], 0)).into(),
            ))],
            system_id: crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID,
            heartbeat_timeout_s: 3.0,
            startup_timeout_s: 20.0,
            altitude_m: 30.0,
            on_finish: OnFinish::Loiter,
            start: false,
            upload_fence: false,
            step_timeout_s: 1.5,
            retries: 5,
            target_type: None,
            attempts: 8,
            backoff_s: 0.5,
            accept_unknown: None,
            operators: Vec::new(),
            operator_may_clear: false,
            max_fence_vertices: 500,
            link_stats_s: 10.0,
            arm_timeout_s: 60.0,
            arm_retry_s: 1.0,
            tlog: None,
            state: None,
        }),
        vehicles,
        waypoints,
        zones: Vec::new(),
        timing: Vec::new(),
        profiles: Vec::new(),
        area: None,
        notes: Vec::new(),
    };
    // (missions acknowledged, plan time, last acknowledgement time)
    type Progress = (usize, Option<f64>, Option<f64>);
    let acked: Arc<Mutex<Progress>> = Arc::default();
    let sink = acked.clone();
    let (done_tx, done_rx) = oneshot::channel();
    let mut done_tx = Some(done_tx);
    let on_event = move |e: &Event| {
        if let Ok(mut a) = sink.lock() {
            match &e.kind {
                EventKind::Plan { .. } => a.1 = Some(e.t),
                EventKind::UploadDone {
                    kind: "mission", ..
                } => {
                    a.0 += 1;
                    if a.0 == n {
                        a.2 = Some(e.t);
                        if let Some(tx) = done_tx.take() {
                            let _ = tx.send(());
                        }
                    }
                }
                _ => {}
            }
        }
    };
    let (ready_tx, ready_rx) = oneshot::channel();
    let cpu0 = cpu_seconds();
    let wall0 = Instant::now();
    let config = match crate::fleet::FleetConfig::new(doc) {
        Ok(c) => c,
        Err(e) => return format!("the benchmark's fleet is not valid: {e}"),
    };
    let bridge = tokio::spawn(crate::bridge::run::run(
        config,
        on_event,
        async {
            let _ = done_rx.await;
        },
        false,
        Some(ready_tx),
    ));
    let Ok(addrs) = ready_rx.await else {
        return "the bridge did not open its link".into();
    };
    let (stop, stop_rx) = watch::channel(false);
    for i in 0..n {
        let home = frame.to_geodetic(Vector3::new(-50.0, 10.0 * i as f64, 0.0));
        let cfg = SimConfig::new(
            i as u8 + 1,
            LatLonAlt::new(home.lat_deg, home.lon_deg, DEMO_ORIGIN.alt_m),
        );
        tokio::spawn(spawn_udp(
            cfg,
            SimLink {
                connect: addrs[0],
                loss: 0.0,
                seed: 1,
            },
            Arc::new(SimControl::default()),
            Arc::default(),
            stop_rx.clone(),
        ));
    }
    let finished = tokio::time::timeout(Duration::from_secs(120), bridge)
        .await
        .is_ok();
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
    let _ = stop.send(true);
    let (count, planned, all) = acked.lock().map(|a| *a).unwrap_or_default();
    format!(
        "{count}/{n} missions acknowledged{}; plan at {:.2} s, last ack at {:.2} s after start; wall {wall:.2} s, CPU {} (bridge and simulators in one process)",
        if finished { "" } else { " (timed out)" },
        planned.unwrap_or(f64::NAN),
        all.unwrap_or(f64::NAN),
        cpu.map_or("n/a".into(), |c| format!("{c:.2} s")),
    )
}
