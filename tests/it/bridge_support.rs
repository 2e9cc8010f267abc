//! What the bridge tests share: fleet files, simulated vehicles on loopback UDP, a running
//! bridge with its event log, and checks of what was flown.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavfleet::bridge::events::Event;
use mavfleet::bridge::run::run;
use mavfleet::geodesy::{LatLonAlt, LocalFrame};
use mavfleet::io::scenario_file::{read, Source};
use mavfleet::sim::{spawn_udp, Flavour, SimConfig, SimControl, SimLink, SimSnapshot};
use nalgebra::Vector3;
use tokio::sync::{oneshot, watch};

pub(crate) const ORIGIN: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

pub(crate) fn fleet_file(n_vehicles: usize, targets: &[(f64, f64)], zones: &str) -> String {
    let mut s = String::from(
        r#"coordinates = "local"
[origin]
lat = -35.3632
lon = 149.1652
alt = 584.0
[bridge]
links = ["udpin:127.0.0.1:0"]
system_id = 245
heartbeat_timeout_s = 1.5
startup_timeout_s = 10.0
altitude_m = 20.0
on_finish = "loiter"
step_timeout_s = 0.3
operators = [250]
[planner]
alpha = 0.1
"#,
    );
    for v in 0..n_vehicles {
        s += &format!(
            "[[vehicle]]\nid = \"uav{}\"\nsystem_id = {}\nspeed = 10.0\n",
            v + 1,
            v + 1
        );
    }
    for (k, (e, n)) in targets.iter().enumerate() {
        s += &format!(
            "[[waypoint]]\nid = \"t{}\"\npos = [{e:.1}, {n:.1}]\n",
            k + 1
        );
    }
    s + zones
}

pub(crate) struct Sims {
    pub(crate) stop: watch::Sender<bool>,
    pub(crate) controls: Vec<Arc<SimControl>>,
    pub(crate) states: Vec<Arc<Mutex<Option<SimSnapshot>>>>,
}

pub(crate) fn start_sims(
    addr: std::net::SocketAddr,
    n: usize,
    flavour: Flavour,
    speedup: f64,
) -> Sims {
    start_sims_with(addr, n, speedup, 0.0, |_, cfg| cfg.flavour = flavour)
}

pub(crate) fn start_sims_with(
    addr: std::net::SocketAddr,
    n: usize,
    speedup: f64,
    loss: f64,
    tweak: impl Fn(usize, &mut SimConfig),
) -> Sims {
    let frame = LocalFrame::new(ORIGIN);
    let (stop, rx) = watch::channel(false);
    let mut controls = Vec::new();
    let mut states = Vec::new();
    for v in 0..n {
        // Homes 40 m apart along the west edge.
        let home = frame.to_geodetic(Vector3::new(-50.0, 40.0 * v as f64, 0.0));
        let mut cfg = SimConfig::new(
            v as u8 + 1,
            LatLonAlt::new(home.lat_deg, home.lon_deg, ORIGIN.alt_m),
        );
        cfg.speedup = speedup;
        tweak(v, &mut cfg);
        let control = Arc::new(SimControl::default());
        let state = Arc::new(Mutex::new(None));
        controls.push(control.clone());
        states.push(state.clone());
        tokio::spawn(spawn_udp(
            cfg,
            SimLink {
                connect: addr,
                loss,
                seed: 7,
                bind_port: None,
            },
            control,
            state,
            rx.clone(),
        ));
    }
    Sims {
        stop,
        controls,
        states,
    }
}

/// Waypoint positions (local frame) of the mission a simulated vehicle holds.
pub(crate) fn mission_points(snap: &SimSnapshot) -> Vec<mavfleet::geometry::Point> {
    let frame = LocalFrame::new(ORIGIN);
    snap.mission
        .iter()
        .filter(|it| it.command == 16 && (it.x != 0 || it.y != 0))
        .map(|it| {
            let e = frame.to_enu(LatLonAlt::new(
                it.x as f64 / 1e7,
                it.y as f64 / 1e7,
                ORIGIN.alt_m,
            ));
            mavfleet::geometry::Point::new(e.x, e.y)
        })
        .collect()
}

/// Every leg of every mission the vehicles hold avoids `zone`.
pub(crate) fn assert_missions_avoid(sims: &Sims, zone: mavfleet::geometry::Polygon, what: &str) {
    let zone = mavfleet::geometry::ObstacleSet::new(vec![zone], 0.0, 0.3);
    for s in &sims.states {
        let pts = mission_points(&s.lock().unwrap().clone().unwrap());
        for w in pts.windows(2) {
            assert!(zone.segment_is_free(w[0], w[1]), "leg {w:?} crosses {what}");
        }
    }
}

/// A bridge running on a fleet file: its task, its event log, a stream of event names (to wait
/// on) and the address of its link.
pub(crate) struct Running {
    pub(crate) bridge: tokio::task::JoinHandle<mavfleet::bridge::run::RunSummary>,
    pub(crate) log: Arc<Mutex<Vec<Event>>>,
    pub(crate) names: tokio::sync::mpsc::UnboundedReceiver<&'static str>,
    pub(crate) addr: std::net::SocketAddr,
}

pub(crate) async fn start_bridge(text: &str) -> Running {
    let doc = read(Source::text(text, std::path::Path::new("fleet.toml"))).unwrap();
    let (ready_tx, ready_rx) = oneshot::channel();
    let log: Arc<Mutex<Vec<Event>>> = Arc::default();
    let sink = log.clone();
    let (tx, names) = tokio::sync::mpsc::unbounded_channel();
    let on_event = move |e: &Event| {
        let _ = tx.send(e.kind.name());
        sink.lock().unwrap().push(e.clone());
    };
    let config = mavfleet::fleet::FleetConfig::new(doc).unwrap();
    let bridge = tokio::spawn(run(
        config,
        on_event,
        std::future::pending(),
        true,
        Some(ready_tx),
    ));
    let addr = ready_rx.await.unwrap()[0];
    Running {
        bridge,
        log,
        names,
        addr,
    }
}

impl Running {
    /// Waits (at most two minutes) for the bridge to visit every target and stop.
    pub(crate) async fn finish(self) -> (mavfleet::bridge::run::RunSummary, Vec<Event>) {
        let summary = tokio::time::timeout(Duration::from_secs(120), self.bridge)
            .await
            .expect("finishes")
            .unwrap();
        let events = self.log.lock().unwrap().clone();
        (summary, events)
    }
}

pub(crate) fn names(events: &[Event]) -> Vec<&'static str> {
    events.iter().map(|e| e.kind.name()).collect()
}

/// Runs the bridge on `text` with vehicles started by `start` once its port is known; returns
/// the summary and the events.
pub(crate) async fn fly(
    text: String,
    start: impl FnOnce(std::net::SocketAddr) -> Option<Sims>,
) -> (mavfleet::bridge::run::RunSummary, Vec<Event>, Option<Sims>) {
    let running = start_bridge(&text).await;
    let sims = start(running.addr);
    let (summary, events) = running.finish().await;
    (summary, events, sims)
}

/// Waits until the event `name` has been seen `count` times.
pub(crate) async fn wait_for(
    rx: &mut tokio::sync::mpsc::UnboundedReceiver<&'static str>,
    name: &'static str,
    count: usize,
) {
    let mut seen = 0;
    while let Some(n) = rx.recv().await {
        if n == name {
            seen += 1;
            if seen == count {
                return;
            }
        }
    }
}

/// Seconds (bridge clock) at which each target was visited.
pub(crate) fn visit_time(
    summary: &mavfleet::bridge::run::RunSummary,
    target: &str,
) -> (String, f64) {
    summary
        .visited
        .iter()
        .find(|(t, _, _)| t == target)
        .map(|(_, v, at)| (v.clone(), *at))
        .unwrap_or_else(|| panic!("{target} not visited: {:?}", summary.visited))
}

pub(crate) fn geodetic_e7(e: f64, n: f64) -> (i32, i32) {
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(e, n, 0.0));
    (
        mavfleet::geodesy::deg_to_e7(g.lat_deg),
        mavfleet::geodesy::deg_to_e7(g.lon_deg),
    )
}
