//! `mavfleet bench --fleet N`: a large fleet on one bridge, as an operator of a drone-show or
//! survey fleet would run it. The bridge is a separate `mavfleet bridge` process (so its CPU
//! time and peak memory are its own, read from `/proc`); N simulated ArduCopters run in this
//! process at speed-up 10, spread over named links of at most 250 vehicles each (system ids
//! 1..250 on every link), with T targets in a 3 km square. Once a third of the targets are
//! visited, 10% of the vehicles (every tenth, across all links) are killed at once: they stop
//! dead. The vehicles' own records of the waypoints they reached say which targets were flown
//! never, once or more; the bridge's JSON event log says when each stage happened.
//!
//! Owns the bench's processes and files. May not touch the bridge's internals: everything it
//! reports comes from the bridge's event log, `/proc` and the simulated vehicles.

use std::fmt::Write;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::sync::watch;

use crate::bench::demo::DEMO_ORIGIN;
use crate::bench::soak::flown_by;
use crate::geodesy::{deg_to_e7, LatLonAlt, LocalFrame};
use crate::io::events::EventLine;
use crate::sim::{spawn_udp, SimConfig, SimControl, SimLink, SimSnapshot};

/// How long the offline reference search of the start-up problem runs.
pub const REFERENCE_SEARCH_S: f64 = 30.0;

/// Most vehicles per link: system ids 1..250 (245 is the bridge's own id, so the link numbering
/// skips it).
pub const PER_LINK: usize = 250;

/// The bench's knobs (all printed with the result).
#[derive(Debug, Clone)]
pub struct FleetOptions {
    pub vehicles: usize,
    pub targets: usize,
    /// Side of the square the targets lie in, metres.
    pub area_m: f64,
    pub speedup: f64,
    /// Fraction of the vehicles killed at once mid-mission.
    pub kill: f64,
    pub seed: u64,
    /// The `mavfleet` binary that runs the bridge.
    pub exe: PathBuf,
    /// Where the fleet file and the event log are written.
    pub dir: PathBuf,
    /// Give up on a run after this long (real seconds).
    pub timeout_s: f64,
}

impl FleetOptions {
    pub fn new(vehicles: usize, exe: PathBuf, dir: PathBuf) -> Self {
        Self {
            vehicles,
            targets: 2 * vehicles,
            area_m: 3000.0,
            speedup: 10.0,
            kill: 0.1,
            seed: 7,
            exe,
            dir,
            timeout_s: 600.0,
        }
    }
}

/// Why the bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum FleetBenchError {
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the bridge did not come up: {0}")]
    Bridge(String),
    #[error("the run did not finish within {0} s")]
    Timeout(f64),
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> FleetBenchError {
    let what = what.into();
    move |source| FleetBenchError::Io { what, source }
}

/// What one run measured.
#[derive(Debug, Clone, Default)]
pub struct FleetReport {
    pub vehicles: usize,
    pub targets: usize,
    pub links: usize,
    /// First heartbeat (first `vehicle_discovered`) to the last vehicle discovered.
    pub discovered_s: f64,
    /// First heartbeat to every start-up mission verified / every tasked vehicle started.
    pub verified_s: f64,
    pub started_s: f64,
    /// The last vehicle discovered to every tasked vehicle started (the target is 10 s).
    pub started_after_last_s: f64,
    /// The start-up plan: its J, latency and geometry time.
    pub startup_j: f64,
    pub startup_latency_ms: f64,
    pub startup_geometry_ms: f64,
    /// J of the best plan the anytime search adopted before the kill.
    pub improved_j: Option<f64>,
    /// J of the same start-up problem searched for [`REFERENCE_SEARCH_S`], offline.
    pub reference_j: f64,
    /// The plans after the kill: (trigger, latency, geometry, solve, tiers (name, ms), re-uploaded).
    pub replans: Vec<ReplanStage>,
    /// Last `vehicle_lost` of the kill to the last upload of those replans verified.
    pub loss_to_verified_s: Option<f64>,
    pub lost_events: usize,
    /// Bridge CPU while flying (seconds of CPU per second), over `cpu_window_s`.
    pub cpu_share: f64,
    pub cpu_window_s: f64,
    pub peak_rss_mb: f64,
    pub never_flown: usize,
    pub flown_twice: usize,
    pub all_visited: bool,
    pub wall_s: f64,
}

/// One plan applied after the kill.
#[derive(Debug, Clone, Default)]
pub struct ReplanStage {
    pub trigger: String,
    pub latency_ms: f64,
    pub geometry_ms: f64,
    pub solve_ms: f64,
    pub tiers: String,
    pub touched: usize,
}

/// The fleet file: named links of at most [`PER_LINK`] vehicles, the targets, a quiet bridge.
fn fleet_file(o: &FleetOptions, targets: &[(f64, f64)]) -> String {
    let links = o.vehicles.div_ceil(PER_LINK).max(1);
    let mut s = format!(
        "coordinates = \"local\"\n[origin]\nlat = {}\nlon = {}\nalt = {}\n[bridge]\nlinks = [",
        DEMO_ORIGIN.lat_deg, DEMO_ORIGIN.lon_deg, DEMO_ORIGIN.alt_m
    );
    for l in 0..links {
        let sep = if l > 0 { ", " } else { "" };
        let _ = write!(
            s,
            "{sep}{{ address = \"udpin:127.0.0.1:0\", name = \"link{}\" }}",
            l + 1
        );
    }
    s += "]\non_finish = \"loiter\"\n[planner]\nalpha = 0.1\n";
    for v in 0..o.vehicles {
        let (l, k) = (v / PER_LINK, v % PER_LINK);
        let _ = write!(
            s,
            "[[vehicle]]\nid = \"l{}v{}\"\nsystem_id = {}\nlink = \"link{}\"\nspeed = 10.0\n",
            l + 1,
            k + 1,
            system_id(k),
            l + 1
        );
    }
    for (k, (e, n)) in targets.iter().enumerate() {
        let _ = write!(
            s,
            "[[waypoint]]\nid = \"t{}\"\npos = [{e:.1}, {n:.1}]\n",
            k + 1
        );
    }
    s
}

/// The k-th system id of a link: 1.. skipping the bridge's own 245.
fn system_id(k: usize) -> u8 {
    let id = k + 1;
    (if id >= usize::from(crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID) {
        id + 1
    } else {
        id
    }) as u8
}

/// Home of vehicle v: a grid 15 m apart in the middle of the area.
fn home(v: usize, n: usize) -> Vector3<f64> {
    let side = (n as f64).sqrt().ceil() as usize;
    let (r, c) = (v / side, v % side);
    let half = 15.0 * side as f64 / 2.0;
    Vector3::new(15.0 * c as f64 - half, 15.0 * r as f64 - half, 0.0)
}

/// The running bridge process and the addresses of its links.
struct BridgeProcess {
    child: Child,
    links: Vec<SocketAddr>,
}

impl Drop for BridgeProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `mavfleet bridge` and waits for its "bridge ready, links open on ..." line; its
/// further output is read and dropped on a thread (a full pipe would stall it).
fn start_bridge(
    o: &FleetOptions,
    config: &Path,
    events: &Path,
) -> Result<BridgeProcess, FleetBenchError> {
    let mut child = Command::new(&o.exe)
        .arg("bridge")
        .arg("--config")
        .arg(config)
        .arg("--events")
        .arg(events)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(io(format!("starting {}", o.exe.display())))?;
    let stdout = child
        .stdout
        .take()
        .ok_or_else(|| FleetBenchError::Bridge("no stdout".into()))?;
    let mut lines = BufReader::new(stdout).lines();
    let mut process = BridgeProcess {
        child,
        links: Vec::new(),
    };
    for line in lines.by_ref() {
        let line = line.map_err(io("reading the bridge's output"))?;
        if let Some(rest) = line.strip_prefix("bridge ready, links open on ") {
            let list = rest.split(';').next().unwrap_or(rest);
            for a in list.split(", ") {
                let addr = a
                    .trim()
                    .parse()
                    .map_err(|_| FleetBenchError::Bridge(format!("bad address in {line:?}")))?;
                process.links.push(addr);
            }
            break;
        }
    }
    if process.links.is_empty() {
        return Err(FleetBenchError::Bridge(
            "it exited before its links opened".into(),
        ));
    }
    std::thread::spawn(move || for _ in lines {});
    Ok(process)
}

/// The simulated fleet: the stop of the vehicles to be killed, the stop of the rest, and every
/// vehicle's last snapshot.
struct Fleet {
    doomed: Vec<bool>,
    kill: watch::Sender<bool>,
    stop: watch::Sender<bool>,
    states: Vec<Arc<Mutex<Option<SimSnapshot>>>>,
}

fn start_fleet(o: &FleetOptions, links: &[SocketAddr], frame: &LocalFrame) -> Fleet {
    let (kill, kill_rx) = watch::channel(false);
    let (stop, stop_rx) = watch::channel(false);
    let every = (1.0 / o.kill.max(1e-9)).round().max(1.0) as usize;
    let mut fleet = Fleet {
        doomed: Vec::new(),
        kill,
        stop,
        states: Vec::new(),
    };
    for v in 0..o.vehicles {
        let g = frame.to_geodetic(home(v, o.vehicles));
        let mut cfg = SimConfig::new(
            system_id(v % PER_LINK),
            LatLonAlt::new(g.lat_deg, g.lon_deg, DEMO_ORIGIN.alt_m),
        );
        cfg.speedup = o.speedup;
        let doomed = o.kill > 0.0 && v % every == every / 2;
        let snap = Arc::new(Mutex::new(None));
        fleet.states.push(snap.clone());
        fleet.doomed.push(doomed);
        let link = SimLink {
            connect: links[v / PER_LINK],
            loss: 0.0,
            seed: o.seed,
            bind_port: None,
        };
        let rx = if doomed {
            kill_rx.clone()
        } else {
            stop_rx.clone()
        };
        tokio::spawn(spawn_udp(
            cfg,
            link,
            Arc::new(SimControl::default()),
            snap,
            rx,
        ));
    }
    fleet
}

/// The bridge's JSON event log, read as it grows.
struct EventLog {
    path: PathBuf,
    read: usize,
    events: Vec<EventLine>,
}

impl EventLog {
    fn poll(&mut self) {
        let Ok(text) = std::fs::read_to_string(&self.path) else {
            return;
        };
        // Only whole lines: the last one may still be being written.
        let whole = text.rfind('\n').map_or(0, |k| k + 1);
        if whole <= self.read {
            return;
        }
        for line in text[self.read..whole].lines() {
            self.events.extend(EventLine::parse(line));
        }
        self.read = whole;
    }

    fn named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a EventLine> + 'a {
        self.events.iter().filter(move |e| e.name() == name)
    }

    fn count(&self, name: &str) -> usize {
        self.named(name).count()
    }
}

/// CPU seconds (user + system) of process `pid` so far, from `/proc/<pid>/stat`.
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on Linux.
    Some(ticks / 100.0)
}

/// Peak resident memory of process `pid` (VmHWM), MB.
fn peak_rss_mb(pid: u32) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs the bench once.
pub async fn run(o: &FleetOptions) -> Result<FleetReport, FleetBenchError> {
    std::fs::create_dir_all(&o.dir).map_err(io(format!("creating {}", o.dir.display())))?;
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let half = o.area_m / 2.0;
    // To the decimetre, as the fleet file writes them.
    let dm = |x: f64| (x * 10.0).round() / 10.0;
    let targets: Vec<(f64, f64)> = (0..o.targets)
        .map(|_| {
            (
                dm(rng.gen_range(-half..half)),
                dm(rng.gen_range(-half..half)),
            )
        })
        .collect();
    let config = o.dir.join("fleet.toml");
    let events = o.dir.join("events.jsonl");
    std::fs::write(&config, fleet_file(o, &targets)).map_err(io("writing the fleet file"))?;
    let _ = std::fs::remove_file(&events);
    let started = Instant::now();
    let bridge = start_bridge(o, &config, &events)?;
    let pid = bridge.child.id();
    let frame = LocalFrame::new(DEMO_ORIGIN);
    let fleet = start_fleet(o, &bridge.links, &frame);
    let target_e7: Vec<(i32, i32)> = targets
        .iter()
        .map(|&(e, n)| {
            let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        })
        .collect();
    let mut log = EventLog {
        path: events,
        read: 0,
        events: Vec::new(),
    };
    let mut r = FleetReport {
        vehicles: o.vehicles,
        targets: o.targets,
        links: bridge.links.len(),
        ..FleetReport::default()
    };
    let deadline = started + Duration::from_secs_f64(o.timeout_s);
    let mut cpu_from: Option<(Instant, f64)> = None;
    let mut killed_at_event: Option<usize> = None;
    loop {
        tokio::time::sleep(Duration::from_millis(200)).await;
        log.poll();
        if Instant::now() > deadline {
            r.peak_rss_mb = peak_rss_mb(pid).unwrap_or(0.0);
            let _ = fleet.stop.send(true);
            let _ = fleet.kill.send(true);
            return Err(FleetBenchError::Timeout(o.timeout_s));
        }
        if cpu_from.is_none() && log.count("mission_started") > 0 {
            cpu_from = cpu_seconds(pid).map(|c| (Instant::now(), c));
        }
        let visited = log.count("target_reached");
        if killed_at_event.is_none() && visited * 3 >= o.targets && o.kill > 0.0 {
            if let (Some((t0, c0)), Some(c1)) = (cpu_from, cpu_seconds(pid)) {
                r.cpu_window_s = t0.elapsed().as_secs_f64();
                r.cpu_share = (c1 - c0) / r.cpu_window_s.max(1e-9);
            }
            let _ = fleet.kill.send(true);
            killed_at_event = Some(log.events.len());
        }
        if log.count("all_targets_visited") > 0 {
            r.all_visited = true;
            break;
        }
    }
    r.peak_rss_mb = peak_rss_mb(pid).unwrap_or(0.0);
    r.wall_s = started.elapsed().as_secs_f64();
    let by = flown_by(&target_e7, &fleet.states);
    r.never_flown = by.iter().filter(|b| b.is_empty()).count();
    r.flown_twice = by.iter().filter(|b| b.len() > 1).count();
    let _ = fleet.stop.send(true);
    let _ = fleet.kill.send(true);
    drop(bridge);
    measure(&log, killed_at_event.unwrap_or(log.events.len()), &mut r);
    let text = fleet_file(o, &targets);
    let n = o.vehicles;
    r.reference_j = tokio::task::spawn_blocking(move || reference_j(&text, n))
        .await
        .unwrap_or(f64::NAN);
    Ok(r)
}

/// J of the start-up problem (every vehicle at its home, every target open) planned offline
/// with [`REFERENCE_SEARCH_S`] and the fleet file's planner settings: what the start-up plan's
/// J is compared with.
fn reference_j(fleet_text: &str, vehicles: usize) -> f64 {
    use crate::io::scenario_file::{read, Source};
    let Ok(doc) = read(Source::text(fleet_text, Path::new("fleet.toml"))) else {
        return f64::NAN;
    };
    let scenario = crate::scenario::Scenario {
        planner: doc.planner.clone(),
        vehicles: doc
            .vehicles
            .iter()
            .take(vehicles)
            .enumerate()
            .map(|(v, fv)| {
                let h = home(v, vehicles);
                crate::scenario::Vehicle {
                    id: fv.id.clone(),
                    start: crate::geometry::Point::new(h.x, h.y),
                    speed: fv.speed,
                    capabilities: fv.capabilities.clone(),
                    dynamics: fv.dynamics,
                    velocity: crate::geometry::Point::new(0.0, 0.0),
                }
            })
            .collect(),
        waypoints: doc.waypoints.clone(),
        zones: Vec::new(),
        timing: Vec::new(),
        area: None,
    };
    let options = crate::plan::PlanOptions {
        method: scenario.planner.method,
        costs: crate::plan::CostMethod::Dp,
    };
    let request = crate::plan::Request::new(options).within(REFERENCE_SEARCH_S);
    crate::plan::plan(&scenario, request).map_or(f64::NAN, |p| p.objective)
}

/// The events of `evs` named `name`.
fn named<'a>(evs: &'a [EventLine], name: &str) -> Vec<&'a EventLine> {
    evs.iter().filter(|e| e.name() == name).collect()
}

/// The stages' times, from the event log (`kill`: the first event after the kill).
fn measure(log: &EventLog, kill: usize, r: &mut FleetReport) {
    let (before, after) = log.events.split_at(kill.min(log.events.len()));
    measure_start(before, r);
    let lost = named(after, "vehicle_lost");
    r.lost_events = lost.len();
    let replans = named(after, "replan");
    for p in named(after, "plan") {
        let replan = replans.iter().find(|e| (e.t() - p.t()).abs() < 1e-6);
        let tiers = replan
            .map(|e| e.items("tiers_tried"))
            .unwrap_or_default()
            .iter()
            .map(|x| {
                let ms = x.num("ms").unwrap_or(0.0);
                format!("{} {ms:.0}", x.text("tier").unwrap_or("?"))
            })
            .collect::<Vec<_>>()
            .join(", ");
        r.replans.push(ReplanStage {
            trigger: p.text("trigger").unwrap_or("").to_string(),
            latency_ms: p.num("latency_ms").unwrap_or(f64::NAN),
            geometry_ms: p.num("geometry_ms").unwrap_or(f64::NAN),
            solve_ms: p.num("solve_ms").unwrap_or(f64::NAN),
            tiers,
            touched: replan.map_or(0, |e| e.items("vehicles_touched").len()),
        });
    }
    if let Some(last_lost) = lost.last().map(|e| e.t()) {
        let uploads = named(after, "upload_done");
        r.loss_to_verified_s = uploads.last().map(|u| u.t() - last_lost);
    }
}

/// From the first heartbeat to every vehicle started, and the start-up plan.
fn measure_start(before: &[EventLine], r: &mut FleetReport) {
    let discovered = named(before, "vehicle_discovered");
    let first = discovered.first().map_or(0.0, |e| e.t());
    let last_discovered = discovered.last().map_or(0.0, |e| e.t());
    r.discovered_s = last_discovered - first;
    let plans = named(before, "plan");
    r.improved_j = plans
        .iter()
        .rev()
        .filter(|p| p.text("trigger") == Some("improved"))
        .find_map(|p| p.num("objective"));
    let Some(p) = plans.first() else { return };
    r.startup_j = p.num("objective").unwrap_or(f64::NAN);
    r.startup_latency_ms = p.num("latency_ms").unwrap_or(f64::NAN);
    r.startup_geometry_ms = p.num("geometry_ms").unwrap_or(f64::NAN);
    let tasked = p
        .items("assignments")
        .iter()
        .filter(|x| !x.items("targets").is_empty())
        .count();
    let done: Vec<f64> = named(before, "upload_done")
        .iter()
        .map(|e| e.t())
        .filter(|&t| t >= p.t() - 1e-9)
        .collect();
    r.verified_s = done
        .get(r.vehicles.saturating_sub(1))
        .map_or(f64::NAN, |t| t - first);
    let starts: Vec<f64> = named(before, "mission_started")
        .iter()
        .map(|e| e.t())
        .collect();
    let all_started = starts
        .get(tasked.saturating_sub(1))
        .copied()
        .unwrap_or(f64::NAN);
    r.started_s = all_started - first;
    r.started_after_last_s = all_started - last_discovered;
}

/// The report as Markdown, runs side by side.
pub fn render(o: &FleetOptions, runs: &[FleetReport], machine: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## fleet: {} % killed mid-mission, targets in a {:.0} m square, sims at speed-up {}, {machine}\n",
        o.kill * 100.0,
        o.area_m,
        o.speedup
    );
    let head: Vec<String> = runs
        .iter()
        .map(|r| {
            format!(
                "{} vehicles x {} targets ({} links)",
                r.vehicles, r.targets, r.links
            )
        })
        .collect();
    let _ = writeln!(s, "| | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|{}|", vec!["---"; runs.len()].join("|"));
    render_start(&mut s, runs);
    render_after_the_kill(&mut s, runs);
    s
}

/// One row of the table: `f` of every run.
fn row(s: &mut String, runs: &[FleetReport], name: &str, f: &dyn Fn(&FleetReport) -> String) {
    let cells: Vec<String> = runs.iter().map(f).collect();
    let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
}

/// The rows up to the start-up plan's J.
fn render_start(s: &mut String, runs: &[FleetReport]) {
    let row =
        |s: &mut String, name: &str, f: &dyn Fn(&FleetReport) -> String| row(s, runs, name, f);
    row(s, "first to last vehicle discovered", &|r| {
        format!("{:.1} s", r.discovered_s)
    });
    row(s, "first heartbeat to every mission verified", &|r| {
        format!("{:.1} s", r.verified_s)
    });
    row(s, "first heartbeat to every tasked vehicle started", &|r| {
        format!("{:.1} s", r.started_s)
    });
    row(
        s,
        "last vehicle discovered to every tasked vehicle started",
        &|r| format!("{:.1} s", r.started_after_last_s),
    );
    row(s, "start-up plan: latency (geometry)", &|r| {
        format!(
            "{:.0} ms ({:.0} ms)",
            r.startup_latency_ms, r.startup_geometry_ms
        )
    });
    row(
        s,
        "start-up J; adopted improvement's J; 30 s search's J",
        &|r| {
            let imp = r.improved_j.map_or("none".into(), |j| format!("{j:.1}"));
            format!(
                "{:.1} ({:+.1}%); {imp}; {:.1}",
                r.startup_j,
                100.0 * (r.startup_j / r.reference_j - 1.0),
                r.reference_j
            )
        },
    );
}

/// The rows of the kill and after.
fn render_after_the_kill(s: &mut String, runs: &[FleetReport]) {
    let row =
        |s: &mut String, name: &str, f: &dyn Fn(&FleetReport) -> String| row(s, runs, name, f);
    row(s, "vehicles lost at the kill", &|r| {
        r.lost_events.to_string()
    });
    row(
        s,
        "plans after the kill: trigger, latency (geometry, tiers, routes), uploads",
        &|r| {
            r.replans
                .iter()
                .map(|p| {
                    format!(
                        "{} {:.0} ms ({:.0}; {}; {:.0}), {}",
                        p.trigger, p.latency_ms, p.geometry_ms, p.tiers, p.solve_ms, p.touched
                    )
                })
                .collect::<Vec<_>>()
                .join("<br>")
        },
    );
    row(s, "last loss to last upload verified", &|r| {
        r.loss_to_verified_s
            .map_or("-".into(), |t| format!("{t:.1} s"))
    });
    row(
        s,
        "bridge CPU while flying (share of one core; per vehicle)",
        &|r| {
            format!(
                "{:.2} over {:.0} s; {:.2} ms/s",
                r.cpu_share,
                r.cpu_window_s,
                1e3 * r.cpu_share / r.vehicles.max(1) as f64
            )
        },
    );
    row(s, "bridge peak memory", &|r| {
        format!("{:.0} MB", r.peak_rss_mb)
    });
    row(s, "targets never flown / flown twice", &|r| {
        format!("{} / {}", r.never_flown, r.flown_twice)
    });
    row(s, "all targets visited; wall time", &|r| {
        format!("{}; {:.0} s", r.all_visited, r.wall_s)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_carry_at_most_250_vehicles_and_skip_the_bridges_system_id() {
        let o = FleetOptions::new(501, PathBuf::from("mavfleet"), PathBuf::from("."));
        let text = fleet_file(&o, &[(0.0, 0.0)]);
        assert_eq!(text.matches("name = \"link").count(), 3);
        assert!(text.contains("id = \"l3v1\"\nsystem_id = 1\nlink = \"link3\""));
        assert_eq!(system_id(243), 244);
        assert_eq!(system_id(244), 246);
        assert_eq!(system_id(PER_LINK - 1), 251);
        let doc = crate::io::scenario_file::read(crate::io::scenario_file::Source::text(
            &text,
            Path::new("fleet.toml"),
        ));
        assert!(doc.is_ok(), "{:?}", doc.err());
    }
}
