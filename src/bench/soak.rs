//! `mavfleet bench --soak MINUTES`: the bridge with its journal, under a long, hostile run over
//! loopback UDP: 50 simulated vehicles with seeded 10% loss each way, random vehicle silences and
//! returns, an operator (system 250, listed in `[bridge] operators`) uploading fences and
//! targets through the bridge's MissionServer every few seconds, and one bridge kill with a
//! resume from the journal half way. The vehicles run ArduCopter's GCS failsafe (RTL) with a
//! timeout below the bridge's heartbeat timeout, so a vehicle the bridge calls lost has already
//! left its mission. The vehicles' own records of the items they reached say which targets
//! were flown never, once or more than once. An I/O edge like `bench_bridge`.

use std::collections::HashMap;
use std::fmt::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, oneshot, watch};

use crate::bench::demo::DEMO_ORIGIN;
use crate::bridge::events::{Event, EventKind};
use crate::bridge::journal::replay;
use crate::bridge::run::{run_journaled, RunSummary, Start, Taps};
use crate::geodesy::{deg_to_e7, LatLonAlt, LocalFrame};
use crate::io::journal::{fingerprint, JournalError, SqliteJournal};
use crate::io::scenario_file::{self, Source};
use crate::link::{self, Identity, LinkAddress, LinkEvent};
use crate::mavlink::items::{fence_items, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
use crate::mavlink::transfer::Upload;
use crate::mavlink::{Endpoint, MissionKind, RetryConfig};
use crate::sim::{spawn_udp, GcsFailsafeAction, SimConfig, SimControl, SimLink, SimSnapshot};

/// The soak's knobs (all printed with the result).
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub minutes: f64,
    pub vehicles: usize,
    /// Fraction of messages each simulated vehicle drops in each direction.
    pub loss: f64,
    /// Simulated time runs this much faster than real time.
    pub speedup: f64,
    /// Seconds between operator uploads (alternately a fence and two targets).
    pub operator_every_s: f64,
    /// Seconds between vehicle silences (each lasts 4 to 12 s).
    pub silence_every_s: f64,
    /// The vehicles' FS_GCS_TIMEOUT (RTL after that long without the bridge's HEARTBEAT);
    /// `None`: no GCS failsafe. Below `HEARTBEAT_TIMEOUT_S` to mean anything.
    pub fs_gcs_timeout_s: Option<f64>,
    pub seed: u64,
    /// Where the journal is written.
    pub dir: PathBuf,
}

/// The bridge's `heartbeat_timeout_s` in the soak: silence after which a vehicle is lost.
pub const HEARTBEAT_TIMEOUT_S: f64 = 3.0;

/// Why the soak could not run.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    #[error("the soak's fleet file is invalid: {0}")]
    Fleet(String),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("socket: {0}")]
    Io(#[from] std::io::Error),
    #[error("the bridge stopped: {0}")]
    Bridge(#[from] crate::bridge::run::RunError),
    #[error("the bridge never opened its link")]
    NotReady,
    #[error(transparent)]
    Failsafe(#[from] crate::sim::failsafe::GcsFailsafeError),
}

/// What the soak measured.
#[derive(Debug, Clone)]
pub struct SoakReport {
    pub targets: usize,
    /// Flown over by some vehicle (from the vehicles' own records).
    pub flown: usize,
    /// Never flown over.
    pub lost: Vec<String>,
    /// Flown over more than once (by whoever): the target and who flew it, in vehicle order.
    pub twice: Vec<(String, Vec<String>)>,
    /// Visited in the bridge's own account (its final summary).
    pub bridge_visited: usize,
    pub replans: usize,
    /// Replans because a credited target was still held by a mission (`stale_mission`).
    pub stale_replans: usize,
    /// Vehicles seen leaving their mission with targets on it (`vehicle_left_mission`).
    pub left_mission: usize,
    pub silences: usize,
    pub operator_uploads: usize,
    /// (minute, VmRSS KiB) samples.
    pub rss: Vec<(f64, u64)>,
    pub peak_kib: Option<u64>,
    pub cpu_s: Option<f64>,
    pub wall_s: f64,
    /// Events of the resumed bridge about the resume (kept vehicles, open targets).
    pub resume_lines: Vec<String>,
}

/// The bridges' events as the soak keeps them: each written to `soak-events.jsonl` as it comes
/// (to trace a double with `jq` or `grep`), counted, and only the resume's own kept: a soak
/// that held every event would measure its own log's growth, not the bridge's memory.
struct EventLog {
    out: std::io::BufWriter<std::fs::File>,
    count: usize,
    replans: usize,
    stale_replans: usize,
    left_mission: usize,
    /// Resuming, Resumed and VehicleResumed events.
    resume: Vec<Event>,
}

type SharedLog = Arc<Mutex<EventLog>>;

impl EventLog {
    fn create(path: &Path) -> std::io::Result<SharedLog> {
        Ok(Arc::new(Mutex::new(Self {
            out: std::io::BufWriter::new(std::fs::File::create(path)?),
            count: 0,
            replans: 0,
            stale_replans: 0,
            left_mission: 0,
            resume: Vec::new(),
        })))
    }

    fn push(&mut self, e: &Event) {
        use std::io::Write as _;
        // A failed write loses a line of the trace, not the soak.
        let _ = writeln!(self.out, "{}", crate::io::events::to_json_line(e));
        self.count += 1;
        match &e.kind {
            EventKind::Replan { trigger, .. } => {
                self.replans += 1;
                if matches!(trigger, crate::bridge::events::Trigger::StaleMission(_)) {
                    self.stale_replans += 1;
                }
            }
            EventKind::VehicleLeftMission { .. } => self.left_mission += 1,
            EventKind::Resuming { .. }
            | EventKind::Resumed { .. }
            | EventKind::VehicleResumed { .. } => self.resume.push(e.clone()),
            _ => {}
        }
    }
}

fn lock(log: &SharedLog) -> std::sync::MutexGuard<'_, EventLog> {
    log.lock().unwrap_or_else(|p| p.into_inner())
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Targets on a grid east of the homes (local metres).
fn grid_targets(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|k| (200.0 + 40.0 * (k % 10) as f64, 40.0 * (k / 10) as f64))
        .collect()
}

fn fleet_text(o: &SoakOptions) -> String {
    // The soak's silent vehicles come back: their withheld targets wait until they are heard
    // (`withhold_until = "heard"`), as a fleet that must never fly a target twice sets it;
    // the default would hand them on once the bridge's speed says they were flown past.
    // A silenced vehicle flies on until its failsafe: FS_GCS_TIMEOUT of real time (counted from
    // the last bridge HEARTBEAT it heard, up to a second before the silence) is `speedup` times
    // as much flight; without a failsafe, its whole mission.
    let unheard_s = o
        .fs_gcs_timeout_s
        .map_or(crate::io::scenario_file::MAX_BRIDGE_VALUE, |t| {
            (t + 1.0) * o.speedup
        });
    let mut s = format!(
        "coordinates = \"local\"\n[origin]\nlat = {}\nlon = {}\nalt = {}\n[bridge]\n\
         links = [\"udpin:127.0.0.1:0\"]\nstate = \"soak-state.db\"\nheartbeat_timeout_s = {}\n\
         unheard_flight_s = {unheard_s}\nwithhold_until = \"heard\"\nstartup_timeout_s = 30.0\n\
         altitude_m = 20.0\non_finish = \"loiter\"\n\
         operators = [250]\nupload_fence = false\n[planner]\nalpha = 0.1\nn_max = 3\n\
         trajectories = false\ntime_limit_s = 2.0\n",
        DEMO_ORIGIN.lat_deg, DEMO_ORIGIN.lon_deg, DEMO_ORIGIN.alt_m, HEARTBEAT_TIMEOUT_S
    );
    for v in 1..=o.vehicles {
        s += &format!("[[vehicle]]\nid = \"v{v}\"\nsystem_id = {v}\nspeed = 10.0\n");
    }
    for (k, (e, n)) in grid_targets(o.vehicles).iter().enumerate() {
        s += &format!(
            "[[waypoint]]\nid = \"t{}\"\npos = [{e:.1}, {n:.1}]\n",
            k + 1
        );
    }
    s
}

/// A UDP relay the vehicles and the operator send to while the bridge behind it dies and comes
/// back on another port: one upstream socket per sender (the bridge sees one address each),
/// answers back to the sender whose socket they came to. `set` points it at a bridge (`None`:
/// nobody there, datagrams dropped).
pub struct Relay {
    pub front: SocketAddr,
    upstream: Arc<Mutex<Option<SocketAddr>>>,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Relay {
    pub async fn bind() -> std::io::Result<Self> {
        let front = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
        let addr = front.local_addr()?;
        let upstream: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let up_addr = upstream.clone();
        let task = tokio::spawn(async move {
            let mut peers: HashMap<SocketAddr, Arc<UdpSocket>> = HashMap::new();
            let mut buf = vec![0u8; 65_536];
            loop {
                let Ok((n, from)) = front.recv_from(&mut buf).await else {
                    continue;
                };
                if let std::collections::hash_map::Entry::Vacant(slot) = peers.entry(from) {
                    let Ok(up) = UdpSocket::bind("127.0.0.1:0").await else {
                        continue;
                    };
                    let up = Arc::new(up);
                    let (up2, front2) = (up.clone(), front.clone());
                    tokio::spawn(async move {
                        let mut buf = vec![0u8; 65_536];
                        while let Ok((n, _)) = up2.recv_from(&mut buf).await {
                            // The sender may be gone; answers to it are dropped like any loss.
                            let _ = front2.send_to(&buf[..n], from).await;
                        }
                    });
                    slot.insert(up);
                }
                let target = *up_addr.lock().unwrap_or_else(|e| e.into_inner());
                if let (Some(t), Some(up)) = (target, peers.get(&from)) {
                    // Nobody listening (between two bridges) is loss, not an error.
                    let _ = up.send_to(&buf[..n], t).await;
                }
            }
        });
        Ok(Self {
            front: addr,
            upstream,
            task,
        })
    }

    pub fn set(&self, to: Option<SocketAddr>) {
        *self.upstream.lock().unwrap_or_else(|e| e.into_inner()) = to;
    }
}

/// A bridge task with a journal, its event log and a way to stop it cleanly.
struct Running {
    task: tokio::task::JoinHandle<Result<RunSummary, crate::bridge::run::RunError>>,
    stop: Option<oneshot::Sender<()>>,
}

async fn start_bridge(
    config: crate::fleet::FleetConfig,
    start: Start,
    journal: SqliteJournal,
    log: SharedLog,
    relay: &Relay,
) -> Result<Running, SoakError> {
    let (ready_tx, ready_rx) = oneshot::channel();
    let (stop, stop_rx) = oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        let mut journal = journal;
        let on_event = move |e: &Event| lock(&log).push(e);
        let shutdown = async {
            let _ = stop_rx.await;
        };
        run_journaled(
            config,
            start,
            &mut journal,
            on_event,
            shutdown,
            false,
            Some(ready_tx),
            Taps::default(),
        )
        .await
    });
    let addr = *ready_rx
        .await
        .map_err(|_| SoakError::NotReady)?
        .first()
        .ok_or(SoakError::NotReady)?;
    relay.set(Some(addr));
    Ok(Running {
        task,
        stop: Some(stop),
    })
}

fn e7(frame: &LocalFrame, p: (f64, f64)) -> (i32, i32) {
    let g = frame.to_geodetic(Vector3::new(p.0, p.1, 0.0));
    (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
}

/// The operator: a ground station (system 250) behind the relay that alternately uploads an
/// exclusion fence (one 20 m square somewhere in the target area) and two new targets.
struct Operator {
    link: link::LinkHandle,
    events: mpsc::UnboundedReceiver<LinkEvent>,
    frame: LocalFrame,
    /// Targets it had accepted, in order (the bridge names them op1, op2, ...).
    added: Vec<(i32, i32)>,
    uploads: usize,
}

impl Operator {
    fn new(relay: SocketAddr, frame: LocalFrame) -> Self {
        let (tx, events) = mpsc::unbounded_channel();
        let me = Identity {
            system: 250,
            component: 190,
            heartbeat: Some(Duration::from_secs(1)),
        };
        let link = link::spawn(99, LinkAddress::UdpOut(relay.into()), me, tx);
        Self {
            link,
            events,
            frame,
            added: Vec::new(),
            uploads: 0,
        }
    }

    async fn upload(&mut self, kind: MissionKind, items: Vec<MissionItem>) -> bool {
        let retry = RetryConfig {
            step_timeout: Duration::from_millis(1500),
            retries: 5,
        };
        let mut up = Upload::new(
            Endpoint::new(250, 190),
            Endpoint::new(crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID, 190),
            kind,
            items,
            retry,
            std::time::Instant::now(),
        );
        let r = link::session::run_transfer(
            &mut up,
            &self.link,
            crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID,
            &mut self.events,
        )
        .await;
        self.uploads += 1;
        r.is_ok()
    }

    async fn act(&mut self, rng: &mut ChaCha8Rng, fence_turn: bool, clear: bool) {
        if fence_turn || clear {
            let regions = if clear {
                Vec::new()
            } else {
                let (x, y) = (rng.gen_range(180.0..560.0), rng.gen_range(-20.0..200.0));
                let corners = [(x, y), (x + 20.0, y), (x + 20.0, y + 20.0), (x, y + 20.0)];
                vec![FenceRegion::Polygon {
                    vertices: corners.iter().map(|&c| e7(&self.frame, c)).collect(),
                    inclusion: false,
                }]
            };
            self.upload(MissionKind::Fence, fence_items(&regions)).await;
            return;
        }
        let points: Vec<(i32, i32)> = (0..2)
            .map(|_| {
                let p = (rng.gen_range(150.0..600.0), rng.gen_range(-40.0..240.0));
                e7(&self.frame, p)
            })
            .collect();
        let items = points
            .iter()
            .enumerate()
            .map(|(i, &(la, lo))| MissionItem::global(i as u16, CMD_NAV_WAYPOINT, la, lo, 20.0))
            .collect();
        if self.upload(MissionKind::Mission, items).await {
            self.added.extend(points);
        }
    }
}

/// How often each target (configured, then the operator's) was flown over, by the vehicles'
/// own records of the items they reached (positions equal to the degE7 unit and one more, as
/// an operator's target goes through the bridge's local frame and back).
fn flown_counts(targets: &[(i32, i32)], states: &[Arc<Mutex<Option<SimSnapshot>>>]) -> Vec<usize> {
    flown_by(targets, states).iter().map(Vec::len).collect()
}

/// Who flew each target (vehicle indices, one entry per flight), by the same rules.
pub(crate) fn flown_by(
    targets: &[(i32, i32)],
    states: &[Arc<Mutex<Option<SimSnapshot>>>],
) -> Vec<Vec<usize>> {
    let mut by = vec![Vec::new(); targets.len()];
    for (v, s) in states.iter().enumerate() {
        let snap = s.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let flown = snap.map(|s| s.flown).unwrap_or_default();
        // Waypoints only (a finishing loiter sits on the last target), and one visit for the
        // same point reached twice in a row: a new mission that begins where the vehicle stands
        // (a replan before its report of that target got through) is not a second flight.
        let mut points: Vec<(i32, i32)> = flown
            .into_iter()
            .filter(|&(c, _, _)| c == CMD_NAV_WAYPOINT)
            .map(|(_, x, y)| (x, y))
            .collect();
        points.dedup();
        for (x, y) in points {
            for (k, &(tx, ty)) in targets.iter().enumerate() {
                if (x - tx).abs() <= 2 && (y - ty).abs() <= 2 {
                    by[k].push(v);
                }
            }
        }
    }
    by
}

/// The simulated fleet: each vehicle's silence switch and last snapshot, and the stop.
struct Fleet {
    controls: Vec<Arc<SimControl>>,
    states: Vec<Arc<Mutex<Option<SimSnapshot>>>>,
    stop: watch::Sender<bool>,
}

/// Starts `o.vehicles` simulated vehicles, homes 10 m apart, sending to the relay.
fn start_fleet(o: &SoakOptions, relay: &Relay, frame: &LocalFrame) -> Result<Fleet, SoakError> {
    let (stop, stop_rx) = watch::channel(false);
    let mut fleet = Fleet {
        controls: Vec::new(),
        states: Vec::new(),
        stop,
    };
    for v in 0..o.vehicles {
        let home = frame.to_geodetic(Vector3::new(-50.0, 10.0 * v as f64, 0.0));
        let mut cfg = SimConfig::new(
            v as u8 + 1,
            LatLonAlt::new(home.lat_deg, home.lon_deg, DEMO_ORIGIN.alt_m),
        );
        cfg.speedup = o.speedup;
        if let Some(t) = o.fs_gcs_timeout_s {
            // SYSID_MYGCS is the bridge's system id (the operator, 250, is not its GCS).
            let gcs = crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID;
            cfg.gcs_failsafe = crate::sim::GcsFailsafe::enabled(GcsFailsafeAction::Rtl, t, gcs)?;
        }
        let control = Arc::new(SimControl::default());
        let snap = Arc::new(Mutex::new(None));
        fleet.controls.push(control.clone());
        fleet.states.push(snap.clone());
        let link = SimLink {
            connect: relay.front,
            loss: o.loss,
            seed: o.seed,
            bind_port: None,
        };
        tokio::spawn(spawn_udp(cfg, link, control, snap, stop_rx.clone()));
    }
    Ok(fleet)
}

/// The chaos schedule: vehicle silences (each 4 to 12 s) and operator uploads (alternately a
/// fence and two targets), seeded.
struct Chaos {
    rng: ChaCha8Rng,
    next_op: Duration,
    next_silence: Duration,
    silenced: Vec<(usize, Duration)>,
    silences: usize,
    fence_turn: bool,
}

impl Chaos {
    fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            next_op: Duration::from_secs(20),
            next_silence: Duration::from_secs(20),
            silenced: Vec::new(),
            silences: 0,
            fence_turn: true,
        }
    }

    /// What is due at `t` (time since the start of the soak).
    async fn step(&mut self, t: Duration, o: &SoakOptions, fleet: &Fleet, operator: &mut Operator) {
        for (v, until) in &self.silenced {
            if t >= *until {
                fleet.controls[*v].silent.store(false, Ordering::Relaxed);
            }
        }
        self.silenced.retain(|(_, until)| t < *until);
        if t >= self.next_silence {
            let v = self.rng.gen_range(0..o.vehicles);
            if !self.silenced.iter().any(|(s, _)| *s == v) {
                fleet.controls[v].silent.store(true, Ordering::Relaxed);
                let until = t + Duration::from_secs_f64(self.rng.gen_range(4.0..12.0));
                self.silenced.push((v, until));
                self.silences += 1;
            }
            self.next_silence = t + Duration::from_secs_f64(o.silence_every_s);
        }
        if t >= self.next_op {
            operator.act(&mut self.rng, self.fence_turn, false).await;
            self.fence_turn = !self.fence_turn;
            self.next_op = t + Duration::from_secs_f64(o.operator_every_s);
        }
    }
}

/// Runs the soak; `minutes` of chaos, then a drain of up to two minutes for the last targets.
pub async fn run(o: &SoakOptions) -> Result<SoakReport, SoakError> {
    let wall = std::time::Instant::now();
    let text = fleet_text(o);
    let fleet_path = o.dir.join("soak-fleet.toml");
    let doc = scenario_file::read(Source::text(&text, &fleet_path))
        .map_err(|e| SoakError::Fleet(e.to_string()))?;
    let fp = fingerprint(&doc);
    let config =
        || crate::fleet::FleetConfig::new(doc.clone()).map_err(|e| SoakError::Fleet(e.to_string()));
    let state = o.dir.join("soak-state.db");
    let _ = std::fs::remove_file(&state);
    let frame = LocalFrame::new(DEMO_ORIGIN);
    let relay = Relay::bind().await?;
    let log = EventLog::create(&o.dir.join("soak-events.jsonl"))?;
    let journal = SqliteJournal::create(&state, &fp)?;
    let mut bridge = start_bridge(config()?, Start::Fresh, journal, log.clone(), &relay).await?;
    let fleet = start_fleet(o, &relay, &frame)?;
    let mut operator = Operator::new(relay.front, frame);
    let mut chaos = Chaos::new(o.seed);
    let end = Duration::from_secs_f64(o.minutes * 60.0);
    let (mut rss, mut next_sample) = (Vec::new(), Duration::ZERO);
    let (mut killed, mut resume_lines) = (false, Vec::new());
    loop {
        let t = wall.elapsed();
        if t >= next_sample {
            if let Some(k) = proc_status_kib("VmRSS:") {
                let minute = t.as_secs_f64() / 60.0;
                rss.push((minute, k));
                let n = lock(&log).count;
                eprintln!("soak {minute:.1} min: VmRSS {} MiB, {n} events", k / 1024);
            }
            next_sample += Duration::from_secs(30);
        }
        if t >= end {
            break;
        }
        chaos.step(t, o, &fleet, &mut operator).await;
        if !killed && t >= end / 2 {
            killed = true;
            let lines = &mut resume_lines;
            bridge = kill_and_resume(bridge, &state, &fp, config()?, &log, &relay, lines).await?;
        }
        tokio::time::sleep(TICK).await;
    }
    let targets = drain(o, &fleet, &mut operator, &mut chaos.rng, &frame).await;
    if let Some(stop) = bridge.stop.take() {
        let _ = stop.send(());
    }
    let summary = bridge.task.await.map_err(|_| SoakError::NotReady)??;
    let _ = fleet.stop.send(true);
    let mut log = lock(&log);
    {
        use std::io::Write as _;
        log.out.flush()?;
    }
    let measured = Measured {
        rss,
        silences: chaos.silences,
        resume_lines,
        wall_s: wall.elapsed().as_secs_f64(),
    };
    Ok(report(
        o, &targets, &fleet, &summary, &log, &operator, measured,
    ))
}

/// How often the soak's loop looks at its schedule.
const TICK: Duration = Duration::from_millis(500);

/// Everyone heard again and the operator's zones cleared, until every target is flown (or two
/// minutes); every target's position.
async fn drain(
    o: &SoakOptions,
    fleet: &Fleet,
    operator: &mut Operator,
    rng: &mut ChaCha8Rng,
    frame: &LocalFrame,
) -> Vec<(i32, i32)> {
    for c in &fleet.controls {
        c.silent.store(false, Ordering::Relaxed);
    }
    operator.act(rng, true, true).await;
    let targets: Vec<(i32, i32)> = grid_targets(o.vehicles)
        .into_iter()
        .map(|p| e7(frame, p))
        .chain(operator.added.iter().copied())
        .collect();
    let until = std::time::Instant::now() + Duration::from_secs(120);
    while std::time::Instant::now() < until {
        if flown_counts(&targets, &fleet.states).iter().all(|&c| c > 0) {
            break;
        }
        tokio::time::sleep(TICK).await;
    }
    targets
}

/// What the soak's loop measured on the way.
struct Measured {
    rss: Vec<(f64, u64)>,
    silences: usize,
    resume_lines: Vec<String>,
    wall_s: f64,
}

fn report(
    o: &SoakOptions,
    targets: &[(i32, i32)],
    fleet: &Fleet,
    summary: &RunSummary,
    log: &EventLog,
    operator: &Operator,
    m: Measured,
) -> SoakReport {
    let by = flown_by(targets, &fleet.states);
    let name = |k: usize| {
        if k < o.vehicles {
            format!("t{}", k + 1)
        } else {
            format!("op{}", k - o.vehicles + 1)
        }
    };
    SoakReport {
        targets: targets.len(),
        flown: by.iter().filter(|b| !b.is_empty()).count(),
        lost: (0..by.len())
            .filter(|&k| by[k].is_empty())
            .map(name)
            .collect(),
        twice: (0..by.len())
            .filter(|&k| by[k].len() > 1)
            .map(|k| {
                let who = by[k].iter().map(|v| format!("v{}", v + 1)).collect();
                (name(k), who)
            })
            .collect(),
        bridge_visited: summary.visited.len(),
        replans: log.replans,
        stale_replans: log.stale_replans,
        left_mission: log.left_mission,
        silences: m.silences,
        operator_uploads: operator.uploads,
        rss: m.rss,
        peak_kib: proc_status_kib("VmHWM:"),
        cpu_s: cpu_seconds(),
        wall_s: m.wall_s,
        resume_lines: m.resume_lines,
    }
}

/// Aborts the bridge task mid-step (its destructors run, but no further step: nothing queued
/// is sent, nothing more is committed), leaves the vehicles alone for five seconds, and starts
/// a bridge that resumes from the journal.
async fn kill_and_resume(
    bridge: Running,
    state: &Path,
    fp: &str,
    config: crate::fleet::FleetConfig,
    log: &SharedLog,
    relay: &Relay,
    lines: &mut Vec<String>,
) -> Result<Running, SoakError> {
    bridge.task.abort();
    let _ = bridge.task.await;
    relay.set(None);
    tokio::time::sleep(Duration::from_secs(5)).await;
    let (journal, loaded) = SqliteJournal::open(state, fp)?;
    let now_ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64);
    let elapsed = Duration::from_millis((now_ms - loaded.created_unix_ms).max(0) as u64);
    let recovered = replay(&loaded.records);
    let from = lock(log).resume.len();
    let running = start_bridge(
        config,
        Start::Resume {
            recovered: Box::new(recovered),
            elapsed,
        },
        journal,
        log.clone(),
        relay,
    )
    .await?;
    // The resume's own account, once it is over (at most the start-up wait).
    for _ in 0..120 {
        let events = lock(log).resume[from..].to_vec();
        if let Some(e) = events
            .iter()
            .find(|e| matches!(e.kind, EventKind::Resumed { .. }))
        {
            lines.extend(
                events
                    .iter()
                    .filter(|e| {
                        matches!(
                            e.kind,
                            EventKind::Resuming { .. } | EventKind::Resumed { .. }
                        )
                    })
                    .map(ToString::to_string),
            );
            let kept = events
                .iter()
                .filter(|e| matches!(e.kind, EventKind::VehicleResumed { adopted: true, .. }))
                .count();
            lines.push(format!(
                "{kept} vehicles kept on their missions (at {:.1} s)",
                e.t
            ));
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    Ok(running)
}

/// The report as Markdown.
pub fn render(o: &SoakOptions, r: &SoakReport, cpu_model: &str) -> String {
    let mut s = String::new();
    let failsafe = o.fs_gcs_timeout_s.map_or("no GCS failsafe".into(), |t| {
        format!("GCS failsafe RTL after {t} s, bridge heartbeat timeout {HEARTBEAT_TIMEOUT_S} s")
    });
    let _ = writeln!(
        s,
        "## soak: {} vehicles, {:.0}% loss each way, {} min of chaos (speedup {}), {failsafe}, {cpu_model}",
        o.vehicles,
        o.loss * 100.0,
        o.minutes,
        o.speedup
    );
    let _ = writeln!(s, "| measure | value |\n|---|---|");
    let _ = writeln!(s, "| targets (configured + operator) | {} |", r.targets);
    let _ = writeln!(s, "| flown (vehicles' records) | {} |", r.flown);
    let _ = writeln!(s, "| lost (never flown) | {} {:?} |", r.lost.len(), r.lost);
    let twice: Vec<String> = r
        .twice
        .iter()
        .map(|(t, by)| format!("{t} by {}", by.join(", ")))
        .collect();
    let _ = writeln!(
        s,
        "| flown more than once | {} {:?} |",
        r.twice.len(),
        twice
    );
    let _ = writeln!(
        s,
        "| visited in the bridge's account | {} |",
        r.bridge_visited
    );
    let _ = writeln!(
        s,
        "| replans (of them stale_mission) | {} ({}) |",
        r.replans, r.stale_replans
    );
    let _ = writeln!(
        s,
        "| vehicles leaving their mission (failsafe) | {} |",
        r.left_mission
    );
    let _ = writeln!(s, "| vehicle silences | {} |", r.silences);
    let _ = writeln!(s, "| operator uploads | {} |", r.operator_uploads);
    let rss: Vec<String> = r
        .rss
        .iter()
        .map(|(m, k)| format!("{m:.1} min {} MiB", k / 1024))
        .collect();
    let _ = writeln!(s, "| VmRSS samples | {} |", rss.join(", "));
    let _ = writeln!(
        s,
        "| peak memory (VmHWM) | {} |",
        r.peak_kib
            .map_or("?".into(), |k| format!("{} MiB", k / 1024))
    );
    let _ = writeln!(
        s,
        "| CPU (user + system) / wall | {} / {:.0} s |",
        r.cpu_s.map_or("?".into(), |c| format!("{c:.0} s")),
        r.wall_s
    );
    for l in &r.resume_lines {
        let _ = writeln!(s, "\nresume: {}", l.trim());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soak_fleet_file_is_valid_and_journalled() {
        let o = SoakOptions {
            minutes: 1.0,
            vehicles: 50,
            loss: 0.1,
            speedup: 10.0,
            operator_every_s: 5.0,
            silence_every_s: 4.0,
            fs_gcs_timeout_s: Some(2.0),
            seed: 1,
            dir: PathBuf::from("/tmp"),
        };
        let doc =
            scenario_file::read(Source::text(&fleet_text(&o), Path::new("/x/soak.toml"))).unwrap();
        let b = doc.bridge.unwrap();
        assert_eq!(b.state.as_deref(), Some(Path::new("/x/soak-state.db")));
        assert_eq!(doc.vehicles.len(), 50);
        assert_eq!(b.operators, vec![250]);
    }
}
