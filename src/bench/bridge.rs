//! `mavfleet bench --bridge`: the bridge's performance over real loopback sockets (numbers
//! belong here, never in timed tests): replan latency with six vehicles, and one bridge with
//! fifty simulated vehicles on a single udpin port. An I/O edge like the demo.

use std::fmt::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use tokio::sync::{oneshot, watch};

use crate::bench::demo::{DemoOptions, DEMO_ORIGIN};
use crate::bridge::events::{Event, EventKind, MissionKind, PipelineEvent, Trigger};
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
                    && matches!(&e.kind, EventKind::Pipeline {
                        event: PipelineEvent::UploadDone { kind: k, .. }, ..
                    } if k.as_str() == kind)
            })
            .map(|e| e.t)
            .fold(f64::NAN, f64::max)
    };
    Some((after("mission") - lost, after("fence") - lost))
}

pub async fn run(scenario_6x12: &Scenario, runs: usize) -> String {
    let mut out = crate::bench::tiers::run(runs);
    out += &geometry_estimate();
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
        match crate::bench::demo::run(scenario_6x12, DemoOptions::default()).await {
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
    let _ = writeln!(
        out,
        "\n## answering while a 5 s plan is computed (20 vehicles, 60 targets, heartbeat timeout 1 s)"
    );
    let _ = writeln!(out, "{}", slow_plan().await);
    out
}

/// While a 5 s plan is solved (the large-scale search held for its whole time limit), an
/// operator uploads a target: how long the bridge takes to acknowledge it, and whether any
/// vehicle was declared lost (the heartbeat timeout, 1 s, is far shorter than the plan).
async fn slow_plan() -> String {
    let n = 20;
    let mut planner = crate::scenario::random::open_config(0.1);
    planner.method = crate::scenario::Method::Lns;
    planner.time_limit_s = 5.0;
    planner.search.stall_iterations = None;
    let mut doc = loopback_doc(n, 60, planner);
    if let Some(b) = doc.bridge.as_mut() {
        b.heartbeat_timeout_s = 1.0;
        b.operators = vec![OPERATOR.system];
    }
    let log: Arc<Mutex<Vec<Event>>> = Arc::default();
    let sink = log.clone();
    let (done_tx, done_rx) = oneshot::channel();
    let mut done_tx = Some(done_tx);
    let on_event = move |e: &Event| {
        if let Ok(mut l) = sink.lock() {
            l.push(e.clone());
        }
        // Done once the plan that took the operator's target in is made.
        if matches!(
            &e.kind,
            EventKind::Plan {
                trigger: Trigger::TargetsReceived,
                ..
            }
        ) {
            if let Some(tx) = done_tx.take() {
                let _ = tx.send(());
            }
        }
    };
    let (ready_tx, ready_rx) = oneshot::channel();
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
    spawn_sims(n, addrs[0], &stop_rx);
    let count = |what: &str| {
        log.lock()
            .map(|l| l.iter().filter(|e| e.kind.name() == what).count())
            .unwrap_or(0)
    };
    // The start-up plan is asked for once every vehicle reported a position.
    let wait_start = Instant::now();
    while count("vehicle_discovered") < n && wait_start.elapsed() < Duration::from_secs(20) {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let upload = operator_target(addrs[0]).await;
    let finished = tokio::time::timeout(Duration::from_secs(60), bridge)
        .await
        .is_ok();
    let _ = stop.send(true);
    let events = log.lock().map(|l| l.clone()).unwrap_or_default();
    let plan = events.iter().find_map(|e| match &e.kind {
        EventKind::Plan { latency_ms, .. } => Some((e.t, *latency_ms)),
        _ => None,
    });
    let received = events
        .iter()
        .find(|e| matches!(e.kind, EventKind::TargetsReceived { .. }))
        .map(|e| e.t);
    format!(
        "operator upload {} at t = {}; {} start-up plan superseded; first plan at t = {} after {} ms of solving; {} vehicles declared lost{}",
        match &upload {
            Ok(ms) => format!("acknowledged in {ms:.1} ms"),
            Err(e) => format!("failed ({e})"),
        },
        received.map_or("-".into(), |t| format!("{t:.2} s")),
        count("plan_superseded"),
        plan.map_or("-".into(), |(t, _)| format!("{t:.2} s")),
        plan.map_or("-".into(), |(_, ms)| format!("{ms:.0}")),
        count("vehicle_lost"),
        if finished { "" } else { " (timed out)" },
    )
}

/// The operator of [`slow_plan`].
const OPERATOR: crate::mavlink::Endpoint = crate::mavlink::Endpoint::new(250, 190);

/// Uploads one target to the bridge at `bridge` as [`OPERATOR`]; milliseconds to its
/// acknowledgement.
async fn operator_target(bridge: std::net::SocketAddr) -> Result<f64, String> {
    use crate::mavlink::items::{MissionItem, CMD_NAV_WAYPOINT};
    use crate::mavlink::transfer::Upload;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let me = crate::link::Identity {
        system: OPERATOR.system,
        component: OPERATOR.component,
        heartbeat: Some(Duration::from_secs(1)),
    };
    let link = crate::link::spawn(9, LinkAddress::UdpOut(bridge.into()), me, tx);
    let g = LocalFrame::new(DEMO_ORIGIN).to_geodetic(Vector3::new(600.0, 100.0, 0.0));
    let item = MissionItem::global(
        0,
        CMD_NAV_WAYPOINT,
        crate::geodesy::deg_to_e7(g.lat_deg),
        crate::geodesy::deg_to_e7(g.lon_deg),
        20.0,
    );
    let retry = crate::mavlink::RetryConfig {
        step_timeout: Duration::from_millis(300),
        retries: 5,
    };
    let system = crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID;
    let started = Instant::now();
    let mut up = Upload::new(
        OPERATOR,
        crate::mavlink::Endpoint::new(system, crate::mavlink::COMP_MISSIONPLANNER),
        crate::mavlink::MissionKind::Mission,
        vec![item],
        retry,
        started,
    );
    crate::link::session::run_transfer(&mut up, &link, system, &mut rx)
        .await
        .map_err(|e| e.to_string())?;
    Ok(started.elapsed().as_secs_f64() * 1e3)
}

/// A fleet file of `n` vehicles (v1.. on system ids 1..) at 10 m/s and `targets` targets in
/// rows of ten, one udpin link on a free loopback port, nothing started.
fn loopback_doc(n: usize, targets: usize, planner: crate::scenario::PlannerConfig) -> Document {
    let vehicles: Vec<FleetVehicle> = (0..n)
        .map(|i| FleetVehicle {
            id: format!("v{}", i + 1),
            system_id: Some(i as u8 + 1),
            link: None,
            start: None,
            speed: 10.0,
            capabilities: None,
            dynamics: crate::scenario::Dynamics::default(),
        })
        .collect();
    let waypoints: Vec<Waypoint> = (0..targets)
        .map(|k| Waypoint {
            id: format!("t{}", k + 1),
            pos: Point::new(400.0 + 20.0 * (k % 10) as f64, 20.0 * (k / 10) as f64),
            kind: None,
        })
        .collect();
    Document {
        planner,
        coordinates: Coordinates::Local,
        origin: Some(DEMO_ORIGIN),
        bridge: Some(BridgeSettings {
            links: vec![crate::fleet::LinkConfig::plain(LinkAddress::UdpIn(
                std::net::SocketAddr::from(([127, 0, 0, 1], 0)).into(),
            ))],
            system_id: crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID,
            heartbeat_timeout_s: 3.0,
            // The replans measured here hand a lost vehicle's targets on at once.
            unheard_flight_s: 0.0,
            withhold_s: 0.0,
            withhold_until: crate::fleet::WithholdUntil::FlownPast,
            replan_settle_s: 0.3,
            startup_plan_s: None,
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
            replan: Default::default(),
            state: None,
        }),
        vehicles,
        waypoints,
        zones: Vec::new(),
        timing: Vec::new(),
        profiles: Vec::new(),
        area: None,
        notes: Vec::new(),
    }
}

/// `n` simulated vehicles 10 m apart on the west edge, talking to `bridge` until `stop`.
fn spawn_sims(n: usize, bridge: std::net::SocketAddr, stop: &watch::Receiver<bool>) {
    let frame = LocalFrame::new(DEMO_ORIGIN);
    for i in 0..n {
        let home = frame.to_geodetic(Vector3::new(-50.0, 10.0 * i as f64, 0.0));
        let cfg = SimConfig::new(
            i as u8 + 1,
            LatLonAlt::new(home.lat_deg, home.lon_deg, DEMO_ORIGIN.alt_m),
        );
        tokio::spawn(spawn_udp(
            cfg,
            SimLink {
                connect: bridge,
                loss: 0.0,
                seed: 1,
                bind_port: None,
            },
            Arc::new(SimControl::default()),
            Arc::default(),
            stop.clone(),
        ));
    }
}

/// The estimate that refuses operator fences too big for the replan budget
/// (`plan::exact::estimate::geometry_seconds`) against the geometry really built: a star-shaped
/// (non-convex) zone of 50 to 200 vertices and 80 key points around it, margin 1 m.
fn geometry_estimate() -> String {
    let mut out = String::from(
        "\n## geometry estimate (operator fences refused above replan_budget_s)\n\
         | zone vertices | keys | estimated s | measured s | steps/s |\n|---|---|---|---|---|\n",
    );
    for vertices in [50, 100, 200] {
        let star: Vec<Point> = (0..vertices)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / vertices as f64;
                let r = if i % 2 == 0 { 200.0 } else { 150.0 };
                Point::new(500.0 + r * a.cos(), 500.0 + r * a.sin())
            })
            .collect();
        let Ok(polygon) = crate::geometry::Polygon::new(star) else {
            continue;
        };
        let keys = 80;
        let mut planner = crate::scenario::random::open_config(0.1);
        planner.margin = 1.0;
        let s = Scenario {
            planner,
            vehicles: Vec::new(),
            waypoints: (0..keys)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / keys as f64;
                    Waypoint {
                        id: format!("k{k}"),
                        pos: Point::new(500.0 + 400.0 * a.cos(), 500.0 + 400.0 * a.sin()),
                        kind: None,
                    }
                })
                .collect(),
            zones: vec![crate::scenario::Zone {
                id: "star".into(),
                polygon,
            }],
            timing: Vec::new(),
            area: None,
        };
        let started = Instant::now();
        let built = crate::plan::geometry(&s, None).is_ok();
        let measured = started.elapsed().as_secs_f64();
        let steps = crate::plan::exact::estimate::geometry_steps(keys, vertices);
        let _ = writeln!(
            out,
            "| {vertices} | {keys} | {:.3} | {measured:.3}{} | {:.2e} |",
            crate::plan::exact::estimate::geometry_seconds(keys, vertices),
            if built { "" } else { " (failed)" },
            steps / measured
        );
    }
    out
}

/// Time and CPU until every one of `n` vehicles has its mission acknowledged.
async fn fifty(n: usize) -> String {
    let mut planner = crate::scenario::random::open_config(0.1);
    planner.n_max = Some(1);
    let doc = loopback_doc(n, n, planner);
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
                EventKind::Pipeline {
                    event:
                        PipelineEvent::UploadDone {
                            kind: MissionKind::Mission,
                            ..
                        },
                    ..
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
    spawn_sims(n, addrs[0], &stop_rx);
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
