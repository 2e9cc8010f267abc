//! The operators' tools at the command line, each against the real binary: `bridge --qgc`
//! writes the missions the vehicles accepted as QGroundControl plans (re-imported here with
//! our importer) and rewrites them after a loss; `bridge --http` answers `/api/state` while it
//! runs; `bridge --tlog` and `sim --tlog` record both directions, read back by pymavlink from
//! the venv (scripts/setup.sh). Children are started with `kill_on_drop`, so a failing
//! assertion never leaves one running; the bridge binds port 0 and says where.

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use serde_json::Value;
use tokio::io::{AsyncBufReadExt, BufReader, Lines};
use tokio::process::{Child, ChildStdout, Command};

use mavfleet::io::qgc;
use mavfleet::sim::Flavour;

use crate::bridge_support::{fleet_file, start_sims};
use crate::formats::{pymavlink_read, unix_now};

/// The longest any step below may take (a plan and its uploads take well under a second).
const STEP: Duration = Duration::from_secs(60);

/// A running `mavfleet` child and its stdout, line by line.
struct Bin {
    child: Child,
    lines: Lines<BufReader<ChildStdout>>,
    seen: Vec<String>,
}

impl Bin {
    fn start(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .kill_on_drop(true)
            .spawn()
            .unwrap();
        let lines = BufReader::new(child.stdout.take().unwrap()).lines();
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// The next line containing `needle` (earlier lines are kept in `seen`).
    async fn line(&mut self, needle: &str) -> String {
        loop {
            let next = tokio::time::timeout(STEP, self.lines.next_line()).await;
            match next {
                Ok(Ok(Some(l))) if l.contains(needle) => return l,
                Ok(Ok(Some(l))) => self.seen.push(l),
                other => panic!(
                    "no line with `{needle}` ({other:?}); so far: {:#?}",
                    self.seen
                ),
            }
        }
    }

    /// The bridge's link address from its "bridge ready, links open on ADDR" line.
    async fn bridge_addr(&mut self) -> std::net::SocketAddr {
        let l = self.line("bridge ready, links open on ").await;
        let (_, addr) = l.split_once("links open on ").unwrap();
        let addr = addr.split(';').next().unwrap();
        addr.parse().unwrap()
    }

    /// Ctrl-C, then the exit status.
    async fn interrupt(mut self) -> std::process::ExitStatus {
        let pid = self.child.id().expect("still running") as i32;
        // SAFETY: sending SIGINT to our own child process.
        unsafe { libc::kill(pid, libc::SIGINT) };
        // Drain stdout so the child never blocks on a full pipe while it stops.
        while let Ok(Ok(Some(l))) = tokio::time::timeout(STEP, self.lines.next_line()).await {
            self.seen.push(l);
        }
        tokio::time::timeout(STEP, self.child.wait())
            .await
            .expect("stops on Ctrl-C")
            .unwrap()
    }
}

/// A fleet file of three vehicles and six targets that the bridge plans and uploads but does
/// not start: nothing is visited, so every plan's assignment is exactly what gets uploaded.
fn held_fleet(dir: &Path) -> std::path::PathBuf {
    let targets = [
        (60.0, 0.0),
        (120.0, 30.0),
        (80.0, 90.0),
        (20.0, 120.0),
        (140.0, 140.0),
        (100.0, -40.0),
    ];
    let text = fleet_file(3, &targets, "").replace("[bridge]\n", "[bridge]\nstart = false\n");
    let p = dir.join("fleet.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The last `plan` event's assignment in an events file: vehicle -> targets.
fn last_assignment(events: &Path) -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(events).unwrap();
    let plan: Value = text
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .rfind(|e| e["event"] == "plan")
        .expect("a plan event");
    plan["assignments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let ts = a["targets"].as_array().unwrap();
            let ts = ts.iter().map(|t| t.as_str().unwrap().to_owned()).collect();
            (a["vehicle"].as_str().unwrap().to_owned(), ts)
        })
        .collect()
}

/// Re-imports every plan `fleet.json` lists and checks it against fleet.json and the bridge's
/// latest assignment; returns the vehicles listed.
fn check_qgc_dir(dir: &Path, events: &Path) -> Vec<String> {
    let fleet: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fleet.json")).unwrap()).unwrap();
    let assigned = last_assignment(events);
    let mut listed = Vec::new();
    for v in fleet["vehicles"].as_array().unwrap() {
        let id = v["vehicle"].as_str().unwrap();
        let plan = qgc::read(&dir.join(v["file"].as_str().unwrap())).unwrap();
        let got: Vec<String> = plan.targets.iter().map(|t| t.id.clone().unwrap()).collect();
        let listed_targets: Vec<String> = v["targets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(got, listed_targets, "{id}: the .plan and fleet.json agree");
        let want = assigned.iter().find(|(a, _)| a == id).map(|(_, t)| t);
        assert_eq!(
            Some(&got),
            want,
            "{id}: the .plan holds its assigned targets"
        );
        assert!(v["finish_time"].as_f64().unwrap() > 0.0 || got.is_empty());
        assert_eq!(plan.home.map(|h| h.2), Some(584.0), "{id}: home");
        listed.push(id.to_owned());
    }
    listed
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bridge_qgc_writes_the_uploaded_missions_and_rewrites_them_after_a_loss() {
    let dir = tempfile::tempdir().unwrap();
    let fleet = held_fleet(dir.path());
    let out = dir.path().join("qgc");
    let events = dir.path().join("events.jsonl");
    let mut bin = Bin::start(&[
        "bridge",
        "--config",
        fleet.to_str().unwrap(),
        "--qgc",
        out.to_str().unwrap(),
        "--events",
        events.to_str().unwrap(),
    ]);
    let addr = bin.bridge_addr().await;
    let sims = start_sims(addr, 3, Flavour::ArduPilot, 1.0);

    bin.line("qgc: 3 plans").await;
    let mut all = check_qgc_dir(&out, &events);
    all.sort();
    assert_eq!(all, ["uav1", "uav2", "uav3"]);
    let fleet_json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).unwrap()).unwrap();
    let mut targets: Vec<&str> = fleet_json["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|v| v["targets"].as_array().unwrap())
        .map(|t| t.as_str().unwrap())
        .collect();
    targets.sort();
    assert_eq!(targets, ["t1", "t2", "t3", "t4", "t5", "t6"]);

    // uav1 goes silent: the bridge replans for the other two and rewrites the directory.
    sims.controls[0]
        .silent
        .store(true, std::sync::atomic::Ordering::Relaxed);
    bin.line("qgc: 2 plans").await;
    let mut left = check_qgc_dir(&out, &events);
    left.sort();
    assert_eq!(left, ["uav2", "uav3"]);
    assert!(
        !out.join("uav1.plan").exists(),
        "the lost vehicle's plan is removed"
    );
    let fleet_json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).unwrap()).unwrap();
    let n: usize = fleet_json["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["targets"].as_array().unwrap().len())
        .sum();
    assert_eq!(n, 6, "the two left share all six targets: {fleet_json}");
    let _ = sims.stop.send(true);
    assert!(bin.interrupt().await.success());
}

/// One HTTP/1.1 GET with `Connection: close`: the status line and the body.
async fn http_get(addr: &str, path: &str) -> (String, String) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    let req = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    s.write_all(req.as_bytes()).await.unwrap();
    let mut raw = String::new();
    tokio::time::timeout(STEP, s.read_to_string(&mut raw))
        .await
        .expect("an answer")
        .unwrap();
    let (head, body) = raw.split_once("\r\n\r\n").unwrap();
    (head.lines().next().unwrap().to_owned(), body.to_owned())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bridge_http_answers_its_state_and_bridge_tlog_records_both_directions() {
    let dir = tempfile::tempdir().unwrap();
    let fleet = held_fleet(dir.path());
    let log = dir.path().join("bridge.tlog");
    let t0 = unix_now() - 1.0;
    let mut bin = Bin::start(&[
        "bridge",
        "--config",
        fleet.to_str().unwrap(),
        "--http",
        "127.0.0.1:0",
        "--tlog",
        log.to_str().unwrap(),
    ]);
    let map = bin.line("live map on http://").await;
    let (_, http) = map.split_once("http://").unwrap();
    let http = http.trim_end_matches('/').to_owned();
    let addr = bin.bridge_addr().await;
    let sims = start_sims(addr, 3, Flavour::ArduPilot, 1.0);
    // Three accepted missions: the state then names every vehicle with its targets.
    for _ in 0..3 {
        bin.line("upload_done").await;
    }
    let (status, body) = http_get(&http, "/api/state").await;
    assert!(status.contains("200"), "{status}");
    let state: Value = serde_json::from_str(&body).unwrap();
    let mut ids: Vec<&str> = state["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["id"].as_str().unwrap())
        .collect();
    ids.sort();
    assert_eq!(ids, ["uav1", "uav2", "uav3"], "{state}");
    assert_eq!(state["targets"].as_array().unwrap().len(), 6, "{state}");

    let _ = sims.stop.send(true);
    assert!(bin.interrupt().await.success());
    // The bridge has exited: its recorder wrote everything before the process ended.
    let got = pymavlink_read(&log, t0, unix_now());
    let c = &got["counts"];
    let has = |k: &str| c[k].as_u64().unwrap_or(0) > 0;
    // ArduPilot asks for items with MISSION_REQUEST.
    for k in ["1:HEARTBEAT", "2:MISSION_ACK", "3:MISSION_REQUEST"] {
        assert!(has(k), "{k} from a vehicle: {got}");
    }
    for k in ["245:HEARTBEAT", "245:MISSION_COUNT", "245:MISSION_ITEM_INT"] {
        assert!(has(k), "{k} from the bridge: {got}");
    }
    assert_eq!(got["ordered"], true, "{got}");
    assert_eq!(got["inside"], true, "{got}");
    assert!(c.get("BAD_DATA").is_none(), "{got}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_tlog_records_the_frames_in_and_out_of_the_simulated_vehicles() {
    use mavfleet::link::{self, Identity, LinkAddress, LinkEvent};
    use mavfleet::mavlink::{dialect, Msg};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("sim.tlog");
    let t0 = unix_now() - 1.0;
    // The ground station: a udpin link on port 0 with its own heartbeat.
    let (tx, mut events) = tokio::sync::mpsc::unbounded_channel();
    let me = Identity {
        system: 245,
        component: 190,
        heartbeat: Some(Duration::from_millis(200)),
    };
    let gcs = link::spawn(0, LinkAddress::parse("udpin:127.0.0.1:0").unwrap(), me, tx);
    while gcs.local_addr().is_none() {
        match tokio::time::timeout(STEP, events.recv()).await {
            Ok(Some(LinkEvent::Opened { .. })) => {}
            other => panic!("the link opens: {other:?}"),
        }
    }
    let port = gcs.local_addr().unwrap().port();
    let bin = Bin::start(&[
        "sim",
        "--system-id",
        "7",
        "--count",
        "2",
        "--connect",
        &format!("udpout:127.0.0.1:{port}"),
        "--ardupilot",
        "--tlog",
        log.to_str().unwrap(),
    ]);
    // Ask each vehicle for its mission count once it is heard, and wait for both answers.
    let mut asked = std::collections::BTreeSet::new();
    let mut answered = std::collections::BTreeSet::new();
    while answered.len() < 2 {
        let ev = tokio::time::timeout(STEP, events.recv())
            .await
            .expect("frames");
        let Some(LinkEvent::Frame { frame, .. }) = ev else {
            continue;
        };
        match frame.msg {
            Msg::HEARTBEAT(_) if asked.insert(frame.system) => {
                let ask = dialect::MISSION_REQUEST_LIST_DATA {
                    target_system: frame.system,
                    target_component: 1,
                    mission_type: dialect::MavMissionType::MAV_MISSION_TYPE_MISSION,
                };
                assert!(gcs.send(Some(frame.system), Msg::MISSION_REQUEST_LIST(ask)));
            }
            Msg::MISSION_COUNT(_) => {
                answered.insert(frame.system);
            }
            _ => {}
        }
    }
    assert!(bin.interrupt().await.success());
    let got = pymavlink_read(&log, t0, unix_now());
    let c = &got["counts"];
    let has = |k: &str| c[k].as_u64().unwrap_or(0) > 0;
    for k in [
        "7:HEARTBEAT",
        "8:HEARTBEAT",
        "7:MISSION_COUNT",
        "8:MISSION_COUNT",
        "245:MISSION_REQUEST_LIST",
    ] {
        assert!(has(k), "{k} in the log: {got}");
    }
    assert_eq!(got["ordered"], true, "{got}");
    assert_eq!(got["inside"], true, "{got}");
    assert!(c.get("BAD_DATA").is_none(), "{got}");
}

/// The bridge's mission uploads in a .tlog, read by pymavlink: per target system, the items of
/// its last MISSION_COUNT (mission plan type) as `[command, x, y]`, by seq.
fn uploads_in_tlog(log: &Path) -> std::collections::BTreeMap<u8, Vec<[i64; 3]>> {
    let script = r#"
import json, sys
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], dialect="common")
last = {}
while True:
    msg = m.recv_match()
    if msg is None:
        break
    if msg.get_srcSystem() != 245 or getattr(msg, "mission_type", 0) != 0:
        continue
    t = msg.get_type()
    if t == "MISSION_COUNT":
        last[msg.target_system] = [None] * msg.count
    elif t == "MISSION_ITEM_INT" and msg.target_system in last:
        items = last[msg.target_system]
        if msg.seq < len(items):
            items[msg.seq] = [msg.command, msg.x, msg.y]
print(json.dumps({str(k): v for k, v in last.items()}))
"#;
    let out = std::process::Command::new(crate::interop::python())
        .args(["-c", script, log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pymavlink (run scripts/setup.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: std::collections::BTreeMap<String, Vec<Option<[i64; 3]>>> =
        serde_json::from_slice(&out.stdout).unwrap();
    got.into_iter()
        .map(|(k, items)| {
            let items: Option<Vec<[i64; 3]>> = items.into_iter().collect();
            (
                k.parse().unwrap(),
                items.unwrap_or_else(|| panic!("system {k}: an item never sent")),
            )
        })
        .collect()
}

/// 40 targets within 300 m of the shared home and a cluster of 8 about 900 m away (a fixed
/// pattern: the same every run).
fn near_and_far() -> Vec<(f64, f64)> {
    let mut ts: Vec<(f64, f64)> = (0..40)
        .map(|k| {
            let k = f64::from(k);
            (40.0 + (k * 37.0) % 260.0, -150.0 + (k * 71.0) % 300.0)
        })
        .collect();
    ts.extend((0..8).map(|k| (850.0 + 12.0 * f64::from(k), 250.0 + 11.0 * f64::from(k))));
    ts
}

/// Issue 20 as operators met it, on the real binaries: `mavfleet sim --count` puts a fleet at
/// one home, part of it is killed mid-mission, and the loss replan tasks vehicles that never
/// left the ground. The bridge's own tlog, read by pymavlink, must hold for every vehicle a
/// last upload with a waypoint at every target the last plan gave it that was still open.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_a_batch_loss_at_one_home_every_upload_in_the_tlog_flies_its_plan() {
    let dir = tempfile::tempdir().unwrap();
    let targets = near_and_far();
    let text = fleet_file(30, &targets, "")
        .replace(
            "[bridge]\n",
            "[bridge]\nwithhold_s = 0\nreplan = \"full\"\n",
        )
        .replace("[planner]\n", "[planner]\niterations = 300\n");
    let fleet = dir.path().join("fleet.toml");
    std::fs::write(&fleet, text).unwrap();
    let (log, events) = (
        dir.path().join("bridge.tlog"),
        dir.path().join("events.jsonl"),
    );
    let mut bin = Bin::start(&[
        "bridge",
        "--config",
        fleet.to_str().unwrap(),
        "--tlog",
        log.to_str().unwrap(),
        "--events",
        events.to_str().unwrap(),
    ]);
    let addr = bin.bridge_addr().await.to_string();
    let sim = |first: &str, count: &str| {
        let connect = format!("udpout:{addr}");
        let args = [
            "sim",
            "--system-id",
            first,
            "--count",
            count,
            "--connect",
            &connect,
        ];
        Bin::start(&[&args[..], &["--ardupilot", "--speedup", "4"]].concat())
    };
    // The planner tasks the first vehicles of the fleet file when all share a home.
    let (doomed, stay) = (sim("1", "8"), sim("9", "22"));
    bin.line(" plan ").await;
    bin.line("target_reached").await;
    // uav1..uav8 vanish at once, mid-mission. Once all eight are lost, the replan after the
    // last loss is the last plan (a trigger while a plan is solved supersedes it): wait for it
    // and for every mission upload started since.
    drop(doomed);
    for _ in 0..8 {
        bin.line("vehicle_lost").await;
    }
    let mut pending = std::collections::BTreeSet::new();
    let mut replanned = false;
    let vehicle = |l: &str| {
        l.split_whitespace()
            .nth(2)
            .unwrap()
            .trim_end_matches(':')
            .to_owned()
    };
    // A guard against a hang only (link_stats lines keep `line` from timing out).
    let deadline = tokio::time::Instant::now() + 4 * STEP;
    while !(replanned && pending.is_empty()) {
        let l = bin.line("").await;
        assert!(!l.contains("plan_failed"), "{l}\n{:#?}", bin.seen);
        assert!(
            tokio::time::Instant::now() < deadline,
            "no loss replan with its uploads done: {:#?}",
            bin.seen
        );
        if l.contains("upload_started") && l.contains(": mission of") {
            pending.insert(vehicle(&l));
        } else if l.contains("upload_done") && l.contains(": mission accepted")
            || l.contains("upload_failed") && l.contains("(giving up)")
            || l.contains("mission_incomplete")
        {
            pending.remove(&vehicle(&l));
        }
        replanned |= l.contains("replan ") && l.contains("vehicle_lost:");
        bin.seen.push(l);
    }
    assert!(bin.interrupt().await.success());
    drop(stay);

    // The last plan's open targets, per vehicle, from the events file.
    let lines: Vec<Value> = std::fs::read_to_string(&events)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let last_plan = lines.iter().rposition(|e| e["event"] == "plan").unwrap();
    let reached: std::collections::BTreeSet<&str> = lines[..last_plan]
        .iter()
        .filter(|e| e["event"] == "target_reached")
        .map(|e| e["target"].as_str().unwrap())
        .collect();
    let uploads = uploads_in_tlog(&log);
    let mut checked = 0;
    for a in lines[last_plan]["assignments"].as_array().unwrap() {
        let vehicle = a["vehicle"].as_str().unwrap();
        let system: u8 = vehicle.trim_start_matches("uav").parse().unwrap();
        let items = uploads.get(&system);
        for t in a["targets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
        {
            if reached.contains(t) {
                continue;
            }
            let k: usize = t.trim_start_matches('t').parse().unwrap();
            let (lat, lon) = crate::bridge_support::geodetic_e7(targets[k - 1].0, targets[k - 1].1);
            let flown = items.is_some_and(|items| {
                items.iter().any(|&[cmd, x, y]| {
                    cmd == 16 && (x - i64::from(lat)).abs() <= 2 && (y - i64::from(lon)).abs() <= 2
                })
            });
            assert!(
                flown,
                "{t} of {vehicle} is in no waypoint of its last upload: {items:?}"
            );
            checked += 1;
        }
    }
    assert!(checked > 0, "{}", lines[last_plan]);
    // Not vacuous: the loss replan tasked vehicles still on the ground, and no mission had to
    // be refused for lacking a target (the bridge's own check, `mission_incomplete`).
    let first_plan = lines.iter().position(|e| e["event"] == "plan").unwrap();
    let tasked = |plan: &Value| -> std::collections::BTreeSet<String> {
        let a = plan["assignments"].as_array().unwrap().iter();
        a.filter(|a| !a["targets"].as_array().unwrap().is_empty())
            .map(|a| a["vehicle"].as_str().unwrap().to_owned())
            .collect()
    };
    let (before, after) = (tasked(&lines[first_plan]), tasked(&lines[last_plan]));
    assert!(
        after.difference(&before).count() > 0,
        "no grounded vehicle was tasked: {before:?} -> {after:?}\n{}\n{}",
        lines[first_plan],
        lines[last_plan]
    );
    let refused: Vec<&Value> = lines
        .iter()
        .filter(|e| e["event"] == "mission_incomplete" || e["event"] == "plan_failed")
        .collect();
    assert!(refused.is_empty(), "{refused:?}");
}
