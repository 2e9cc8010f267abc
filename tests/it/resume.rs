//! The durable journal end to end: the real `mavfleet bridge` binary flies simulated vehicles
//! over loopback UDP, is SIGKILLed mid-mission, and is restarted with `--resume`; the vehicles'
//! own record of the items they reached says every target was flown exactly once. Also the
//! refusals: `--resume` without `[bridge] state`, a file that is no journal, another fleet's
//! journal, and an unfinished run started without `--resume`.

use std::io::BufRead;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use mavfleet::bench::soak::Relay;
use mavfleet::bridge::journal::{JournalRecord, JournalSink};
use mavfleet::geodesy::{deg_to_e7, LocalFrame};
use mavfleet::io::journal::{fingerprint, SqliteJournal};
use mavfleet::io::scenario_file::{read, Source};
use mavfleet::mavlink::items::CMD_NAV_WAYPOINT;
use mavfleet::sim::Flavour;
use nalgebra::Vector3;
use tokio::sync::mpsc;

use crate::bridge_support::{fleet_file, start_sims_with, ORIGIN};

/// A bridge process that is killed and reaped however the test ends (a leaked bridge would
/// hold its port and the build lock's inherited descriptors).
struct Bridge {
    child: Child,
    lines: mpsc::UnboundedReceiver<String>,
    seen: Vec<String>,
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Bridge {
    fn spawn(config: &Path, extra: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
            .args(["bridge", "--config", config.to_str().unwrap()])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::unbounded_channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits (at most `limit`) for a line containing `needle`; returns it.
    async fn wait_for(&mut self, needle: &str, limit: Duration) -> String {
        let found = tokio::time::timeout(limit, async {
            while let Some(line) = self.lines.recv().await {
                self.seen.push(line.clone());
                if line.contains(needle) {
                    return Some(line);
                }
            }
            None
        })
        .await;
        match found {
            Ok(Some(line)) => line,
            _ => panic!("no {needle:?} from the bridge:\n{}", self.seen.join("\n")),
        }
    }

    /// The address its link opened on, from "bridge ready, links open on ADDR; ...".
    async fn ready(&mut self) -> SocketAddr {
        let line = self.wait_for("bridge ready", Duration::from_secs(30)).await;
        let addr = line
            .split("links open on ")
            .nth(1)
            .and_then(|s| s.split(';').next())
            .unwrap();
        addr.parse().unwrap()
    }

    fn sigkill(&mut self) {
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGKILL) };
        let _ = self.child.wait();
    }
}

fn targets() -> Vec<(f64, f64)> {
    vec![
        (150.0, -20.0),
        (180.0, 40.0),
        (150.0, 100.0),
        (220.0, 10.0),
        (230.0, 90.0),
        (120.0, 140.0),
    ]
}

/// The fleet file with a journal beside it.
fn write_fleet(dir: &Path, n: usize) -> PathBuf {
    let text = fleet_file(n, &targets(), "").replace(
        "[bridge]\n",
        "[bridge]\nstate = \"mavfleet-state.db\"\nstart = true\n",
    );
    let p = dir.join("fleet.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// How many times the vehicles reached each target, from their own records.
fn flown_per_target(sims: &crate::bridge_support::Sims) -> Vec<usize> {
    let frame = LocalFrame::new(ORIGIN);
    let points: Vec<(i32, i32)> = targets()
        .iter()
        .map(|&(e, n)| {
            let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
            (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
        })
        .collect();
    let mut counts = vec![0; points.len()];
    for s in &sims.states {
        let snap = s
            .lock()
            .unwrap()
            .clone()
            .unwrap_or_else(|| panic!("a vehicle never ran"));
        // Waypoints only: the finishing loiter sits on the last target.
        for (_, x, y) in snap
            .flown
            .into_iter()
            .filter(|&(c, _, _)| c == CMD_NAV_WAYPOINT)
        {
            for (k, &(tx, ty)) in points.iter().enumerate() {
                if (x - tx).abs() <= 1 && (y - ty).abs() <= 1 {
                    counts[k] += 1;
                }
            }
        }
    }
    counts
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sigkilled_bridge_resumes_and_every_target_is_flown_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let config = write_fleet(dir.path(), 3);
    // The vehicles send to a relay that outlives both bridges (each binds a port of its own).
    let relay = Relay::bind().await.unwrap();
    let sims = start_sims_with(relay.front, 3, 4.0, 0.0, |_, cfg| {
        cfg.flavour = Flavour::ArduPilot
    });
    let mut first = Bridge::spawn(&config, &[]);
    relay.set(Some(first.ready().await));
    first
        .wait_for("target_reached", Duration::from_secs(120))
        .await;
    first
        .wait_for("target_reached", Duration::from_secs(120))
        .await;
    first.sigkill();
    relay.set(None);
    let at_kill: usize = flown_per_target(&sims).iter().sum();
    // The vehicles fly on without a ground station: wait until one more target is reached
    // that no bridge saw.
    tokio::time::timeout(Duration::from_secs(120), async {
        while flown_per_target(&sims).iter().sum::<usize>() == at_kill {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await
    .expect("a target is reached while the bridge is down");
    assert!(dir.path().join("mavfleet-state.db").exists());

    // Without --resume the unfinished run is refused (exit 2, before any link opens).
    let out = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(["bridge", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("mavfleet-state.db") && err.contains("unfinished") && err.contains("--resume"),
        "{err}"
    );

    let mut second = Bridge::spawn(&config, &["--resume"]);
    relay.set(Some(second.ready().await));
    second
        .wait_for("all_targets_visited", Duration::from_secs(180))
        .await;
    let counts = flown_per_target(&sims);
    assert_eq!(
        counts,
        vec![1; targets().len()],
        "times each target was flown, by the vehicles' own records ({:?}):\nfirst:\n{}\nsecond:\n{}",
        sims.states
            .iter()
            .map(|s| s.lock().unwrap().clone().map(|s| (s.flown, s.reached, s.mission.len())))
            .collect::<Vec<_>>(),
        first.seen.join("\n"),
        second.seen.join("\n")
    );
    let log = second.seen.join("\n");
    assert!(log.contains("resuming"), "{log}");
    assert!(log.contains("kept on its mission"), "{log}");
    // No vehicle was given a new mission: each one kept flying what the journal gave it.
    assert!(!log.contains("upload_started"), "{log}");
    let _ = sims.stop.send(true);
}

fn assert_exit_2(config: &Path, args: &[&str], needles: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(["bridge", "--config", config.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
}

#[test]
fn resume_without_a_state_file_setting_is_a_cli_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fleet.toml");
    std::fs::write(&p, fleet_file(2, &targets(), "")).unwrap();
    assert_exit_2(
        &p,
        &["--resume"],
        &["--resume", "fleet.toml", "[bridge] state"],
    );
    assert_exit_2(&p, &["--fresh"], &["--fresh", "[bridge] state"]);
}

#[test]
fn resume_without_a_journal_file_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_fleet(dir.path(), 2);
    assert_exit_2(
        &p,
        &["--resume"],
        &["mavfleet-state.db", "no journal to resume from"],
    );
}

#[test]
fn a_file_that_is_no_journal_is_refused_with_or_without_resume() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_fleet(dir.path(), 2);
    std::fs::write(dir.path().join("mavfleet-state.db"), "x = 1\n".repeat(1000)).unwrap();
    for args in [&["--resume"][..], &[][..]] {
        assert_exit_2(
            &p,
            args,
            &[
                "mavfleet-state.db",
                "not a mavfleet journal",
                "not an SQLite database",
            ],
        );
    }
}

#[test]
fn another_fleets_journal_is_refused_and_an_unfinished_one_needs_resume_or_fresh() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_fleet(dir.path(), 2);
    let state = dir.path().join("mavfleet-state.db");
    // A journal of a three-vehicle fleet.
    let three = read(Source::text(
        &fleet_file(3, &targets(), ""),
        Path::new("other.toml"),
    ))
    .unwrap();
    drop(SqliteJournal::create(&state, &fingerprint(&three)).unwrap());
    assert_exit_2(
        &p,
        &["--resume"],
        &["mavfleet-state.db", "another fleet configuration"],
    );
    std::fs::remove_file(&state).unwrap();
    // This fleet's journal with a run under way.
    let doc = read(Source::file(&p)).unwrap();
    let mut j = SqliteJournal::create(&state, &fingerprint(&doc)).unwrap();
    j.append(&[JournalRecord::VehicleLost {
        vehicle: "uav1".into(),
    }])
    .unwrap();
    drop(j);
    assert_exit_2(
        &p,
        &[],
        &["mavfleet-state.db", "unfinished run (0 of 6", "--fresh"],
    );
}
