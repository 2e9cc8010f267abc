//! `mavfleet demo`: the whole system on one machine. Six simulated vehicles (real MAVLink over
//! loopback UDP) and the bridge fly the embedded 6x12 scenario, scaled to hundreds of metres
//! around a default origin and sped up; one vehicle goes silent mid-mission, the bridge
//! re-allocates its unvisited targets, and the run ends when every target is visited. An I/O
//! edge like the binaries: it owns sockets, tasks and the clock.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use nalgebra::Vector3;
use tokio::sync::{oneshot, watch};

use crate::bridge::events::{Event, EventKind};
use crate::fleet::{BridgeSettings, Coordinates, Document, FleetVehicle, OnFinish};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::link::LinkAddress;
use crate::scenario::{Scenario, Waypoint, Zone};
use crate::sim::{spawn_udp, SimConfig, SimControl, SimLink, SimSnapshot};

/// ArduPilot's default SITL home (CMAC, Canberra).
pub const DEMO_ORIGIN: LatLonAlt = LatLonAlt::new(-35.363_261, 149.165_230, 584.0);

/// How often the live map's picture is refreshed.
pub const LIVE_VIEW_EVERY: Duration = Duration::from_millis(100);

/// Knobs of the demo, with the defaults the CLI uses.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Metres per scenario unit.
    pub scale: f64,
    pub speed_m_s: f64,
    pub speedup: f64,
    /// Vehicle to silence, after this many targets have been reached.
    pub lose: Option<(String, usize)>,
    /// Hard limit on the run (real seconds).
    pub timeout: Duration,
    /// Where the scenario's local frame lies (default [`DEMO_ORIGIN`]).
    pub origin: LatLonAlt,
    /// A copy of every byte on the bridge's link (`--tlog`).
    pub tlog: Option<crate::link::RawTap>,
    /// The live map's feed (`--http`): the bridge's picture and its events.
    pub live: Option<(
        watch::Sender<crate::bridge::core::FleetView>,
        crate::live::EventSink,
    )>,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            scale: 25.0,
            speed_m_s: 10.0,
            speedup: 25.0,
            lose: Some(("multi1".into(), 3)),
            timeout: Duration::from_secs(180),
            origin: DEMO_ORIGIN,
            tlog: None,
            live: None,
        }
    }
}

/// What happened, for the timeline and the picture.
pub struct DemoReport {
    pub scenario: Scenario,
    pub events: Vec<Event>,
    /// Per vehicle: sampled positions (local frame).
    pub tracks: Vec<(String, Vec<Point>)>,
    /// The silenced vehicle and where it was then.
    pub lost: Option<(String, Point)>,
    pub all_visited: bool,
}

fn scaled(s: &Scenario, k: f64) -> Scenario {
    let p = |q: Point| q * k;
    Scenario {
        planner: s.planner.clone(),
        vehicles: s
            .vehicles
            .iter()
            .map(|v| crate::scenario::Vehicle {
                start: p(v.start),
                ..v.clone()
            })
            .collect(),
        waypoints: s
            .waypoints
            .iter()
            .map(|w| Waypoint {
                pos: p(w.pos),
                ..w.clone()
            })
            .collect(),
        zones: s
            .zones
            .iter()
            .map(|z| Zone {
                id: z.id.clone(),
                polygon: Polygon::new(z.polygon.vertices().iter().map(|&v| p(v)).collect())
                    .unwrap_or_else(|_| z.polygon.clone()),
            })
            .collect(),
        timing: s.timing.clone(),
        area: s.area.as_ref().map(|a| {
            Polygon::new(a.vertices().iter().map(|&v| p(v)).collect()).unwrap_or_else(|_| a.clone())
        }),
    }
}

/// Runs the demo on `scenario` (local coordinates, as in configs/paper_6x12.toml).
pub async fn run(scenario: &Scenario, opts: DemoOptions) -> std::io::Result<DemoReport> {
    let s = scaled(scenario, opts.scale);
    let frame = LocalFrame::new(opts.origin);
    let doc = fleet_document(&s, &opts);

    let events: Arc<Mutex<Vec<Event>>> = Arc::default();
    let controls: Vec<Arc<SimControl>> = s
        .vehicles
        .iter()
        .map(|_| Arc::new(SimControl::default()))
        .collect();
    let states: Vec<Arc<Mutex<Option<SimSnapshot>>>> =
        s.vehicles.iter().map(|_| Arc::default()).collect();
    let lose_index = opts
        .lose
        .as_ref()
        .and_then(|(id, _)| s.vehicles.iter().position(|v| &v.id == id));
    let lost_at: Arc<Mutex<Option<Point>>> = Arc::default();

    let (ready_tx, ready_rx) = oneshot::channel();
    let (view_tx, live_sink) = opts.live.clone().unzip();
    let lose_after = opts.lose.as_ref().map_or(usize::MAX, |(_, n)| *n);
    let on_event = event_handler(
        events.clone(),
        live_sink,
        (lose_index, lose_after),
        controls.clone(),
        states.clone(),
        lost_at.clone(),
    );
    // Built here with a [bridge] table and a system id per vehicle.
    let config = crate::fleet::FleetConfig::new(doc).map_err(std::io::Error::other)?;
    let taps = crate::bridge::run::Taps {
        raw: opts.tlog.clone(),
        view: view_tx,
        view_every: LIVE_VIEW_EVERY,
    };
    let bridge = tokio::spawn(crate::bridge::run::run_with(
        config,
        on_event,
        std::future::pending(),
        true,
        Some(ready_tx),
        taps,
    ));
    let addr = ready_rx
        .await
        .map_err(|_| std::io::Error::other("the bridge did not open its link"))?[0];

    let (stop, stop_rx) = watch::channel(false);
    spawn_vehicles(&s, &frame, &opts, addr, &controls, &states, &stop_rx);

    let offsets: Vec<Point> = s.vehicles.iter().map(|v| v.start).collect();
    let (all_visited, tracks) =
        fly_sampling(bridge, opts.timeout, &controls, &states, &offsets).await;
    let _ = stop.send(true);
    let lost = lose_index.and_then(|i| {
        let at = lost_at.lock().ok().and_then(|l| *l).map(|p| offsets[i] + p);
        at.map(|p| (s.vehicles[i].id.clone(), p))
    });
    let events = events.lock().map(|e| e.clone()).unwrap_or_default();
    Ok(DemoReport {
        tracks: s
            .vehicles
            .iter()
            .map(|v| v.id.clone())
            .zip(tracks)
            .collect(),
        scenario: s,
        events,
        lost,
        all_visited,
    })
}

/// The fleet file the demo's bridge flies: the scaled scenario with system ids 1, 2, ... at
/// the demo's speed, one UDP link on an ephemeral loopback port and short timeouts (the
/// vehicles are simulated next door).
fn fleet_document(s: &Scenario, opts: &DemoOptions) -> Document {
    let mut planner = s.planner.clone();
    // Missions are a few hundred metres long: the paper-scale time limit is ample.
    planner.time_limit_s = planner.time_limit_s.min(10.0);
    Document {
        planner,
        coordinates: Coordinates::Local,
        origin: Some(opts.origin),
        bridge: Some(BridgeSettings {
            links: vec![crate::fleet::LinkConfig::plain(LinkAddress::UdpIn(
                std::net::SocketAddr::from(([127, 0, 0, 1], 0)).into(),
            ))],
            system_id: crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID,
            heartbeat_timeout_s: 1.5,
            // The demo's lost vehicle is stopped dead: it flies nothing unheard, and its
            // targets are handed on at once.
            unheard_flight_s: 0.0,
            withhold_s: 0.0,
            withhold_until: crate::fleet::WithholdUntil::FlownPast,
            replan_settle_s: 0.3,
            startup_plan_s: None,
            startup_timeout_s: 10.0,
            altitude_m: 30.0,
            on_finish: OnFinish::Rtl,
            start: true,
            upload_fence: true,
            step_timeout_s: 0.5,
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
            arm_retry_s: 0.2,
            tlog: None,
            replan: Default::default(),
            state: None,
        }),
        vehicles: s
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| FleetVehicle {
                id: v.id.clone(),
                system_id: Some(i as u8 + 1),
                link: None,
                start: None,
                speed: opts.speed_m_s,
                capabilities: v.capabilities.clone(),
                dynamics: v.dynamics,
            })
            .collect(),
        waypoints: s.waypoints.clone(),
        zones: s.zones.clone(),
        timing: s.timing.clone(),
        profiles: Vec::new(),
        area: s.area.clone(),
        notes: Vec::new(),
    }
}

/// One simulated ArduPilot per vehicle, homed at its start and sending to the bridge at
/// `addr` without loss, until `stop`.
fn spawn_vehicles(
    s: &Scenario,
    frame: &LocalFrame,
    opts: &DemoOptions,
    addr: std::net::SocketAddr,
    controls: &[Arc<SimControl>],
    states: &[Arc<Mutex<Option<SimSnapshot>>>],
    stop: &watch::Receiver<bool>,
) {
    for (i, v) in s.vehicles.iter().enumerate() {
        let home = frame.to_geodetic(Vector3::new(v.start.x, v.start.y, 0.0));
        let mut cfg = SimConfig::new(
            i as u8 + 1,
            LatLonAlt::new(home.lat_deg, home.lon_deg, opts.origin.alt_m),
        );
        cfg.speed_m_s = Some(opts.speed_m_s);
        cfg.speedup = opts.speedup;
        cfg.flavour = crate::sim::Flavour::ArduPilot;
        tokio::spawn(spawn_udp(
            cfg,
            SimLink {
                connect: addr,
                loss: 0.0,
                seed: 1,
                bind_port: None,
            },
            controls[i].clone(),
            states[i].clone(),
            stop.clone(),
        ));
    }
}

/// The bridge's event handler: feeds the live map, keeps every event, and when `lose.1`
/// targets have been reached silences vehicle `lose.0`, noting where it was.
fn event_handler(
    events: Arc<Mutex<Vec<Event>>>,
    live_sink: Option<crate::live::EventSink>,
    (lose_index, lose_after): (Option<usize>, usize),
    ctl: Vec<Arc<SimControl>>,
    st: Vec<Arc<Mutex<Option<SimSnapshot>>>>,
    lost: Arc<Mutex<Option<Point>>>,
) -> impl FnMut(&Event) + Send + 'static {
    let mut reached = 0;
    move |e: &Event| {
        if let Some(sink) = &live_sink {
            sink.push(e);
        }
        if matches!(e.kind, EventKind::TargetReached { .. }) {
            reached += 1;
            if let (true, Some(i)) = (reached == lose_after, lose_index) {
                ctl[i].silent.store(true, Ordering::Relaxed);
                if let Some(snap) = st[i].lock().ok().and_then(|s| s.clone()) {
                    if let Ok(mut l) = lost.lock() {
                        *l = Some(Point::new(snap.position_enu[0], snap.position_enu[1]));
                    }
                }
            }
        }
        if let Ok(mut v) = events.lock() {
            v.push(e.clone());
        }
    }
}

/// Waits for the bridge (at most `timeout`), sampling the simulated positions for the picture
/// every 50 ms; the sims' homes differ, so each is shifted by its vehicle's start (`offsets`)
/// into the frame, and a silenced vehicle's track ends. Returns whether the bridge visited
/// every target, and the tracks.
async fn fly_sampling(
    bridge: tokio::task::JoinHandle<crate::bridge::run::RunSummary>,
    timeout: Duration,
    controls: &[Arc<SimControl>],
    states: &[Arc<Mutex<Option<SimSnapshot>>>],
    offsets: &[Point],
) -> (bool, Vec<Vec<Point>>) {
    let mut tracks: Vec<Vec<Point>> = vec![Vec::new(); states.len()];
    let summary = tokio::time::timeout(timeout, async {
        let mut bridge = bridge;
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        loop {
            tokio::select! {
                r = &mut bridge => return r,
                _ = tick.tick() => {
                    for (i, st) in states.iter().enumerate() {
                        if controls[i].silent.load(Ordering::Relaxed) {
                            continue;
                        }
                        if let Some(snap) = st.lock().ok().and_then(|s| s.clone()) {
                            tracks[i].push(offsets[i] + Point::new(snap.position_enu[0], snap.position_enu[1]));
                        }
                    }
                }
            }
        }
    })
    .await;
    (matches!(&summary, Ok(Ok(r)) if r.all_visited), tracks)
}
