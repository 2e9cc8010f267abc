//! ArduCopter's GCS failsafe in both simulated vehicles (ours and the pymavlink one, run from
//! the venv scripts/setup.sh makes), over loopback UDP: a ground station (system 245, the
//! bridge's default, set as SYSID_MYGCS) sends its HEARTBEATs by hand, stops, and starts
//! again. The exact timing is the Rust model's unit test (`sim::vehicle::failsafe_tests`, `src/sim/vehicle/tests/failsafe.rs`).

use std::process::Stdio;
use std::sync::Arc;
use std::time::Duration;

use mavfleet::geodesy::{deg_to_e7, LatLonAlt};
use mavfleet::link::{self, Identity, LinkAddress, LinkEvent, LinkHandle};
use mavfleet::mavlink::autopilot::ardupilot_mode;
use mavfleet::mavlink::dialect::{self, MavCmd, MavResult};
use mavfleet::mavlink::heartbeat::gcs_heartbeat;
use mavfleet::mavlink::items::{
    MissionItem, CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT,
};
use mavfleet::mavlink::transfer::{Transfer, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT};
use mavfleet::sim::{spawn_udp, GcsFailsafe, GcsFailsafeAction, SimConfig, SimLink};
use tokio::sync::{mpsc, watch};

const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);
const SYSTEM: u8 = 9;
const GCS: Endpoint = Endpoint::new(245, 190);

enum Vehicle {
    Rust(#[allow(dead_code)] watch::Sender<bool>),
    Python(#[allow(dead_code)] tokio::process::Child),
}

fn start(python: bool, port: u16) -> Vehicle {
    if !python {
        let mut cfg = SimConfig::new(SYSTEM, HOME);
        cfg.gcs_failsafe = GcsFailsafe::enabled(GcsFailsafeAction::Rtl, 2.0, GCS.system).unwrap();
        let (stop, rx) = watch::channel(false);
        let link = SimLink {
            connect: ([127, 0, 0, 1], port).into(),
            loss: 0.0,
            seed: 0,
            bind_port: None,
        };
        let state = Arc::new(std::sync::Mutex::new(None));
        tokio::spawn(spawn_udp(cfg, link, Arc::default(), state, rx));
        return Vehicle::Rust(stop);
    }
    let child = tokio::process::Command::new(crate::interop::python())
        .arg(crate::interop::sitl("vehicle.py"))
        .args(["--system-id", &SYSTEM.to_string(), "--connect"])
        .arg(format!("udpout:127.0.0.1:{port}"))
        .arg(format!(
            "--home={},{},{}",
            HOME.lat_deg, HOME.lon_deg, HOME.alt_m
        ))
        .args(["--fs-gcs-timeout", "2", "--sysid-mygcs", "245"])
        .stdout(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    Vehicle::Python(child)
}

/// A ground station that sends its heartbeats only when told to.
struct Station {
    link: LinkHandle,
    events: mpsc::UnboundedReceiver<LinkEvent>,
    texts: Vec<String>,
    /// custom_mode of the vehicle's latest HEARTBEAT.
    mode: Option<u32>,
    _vehicle: Vehicle,
}

impl Station {
    async fn new(python: bool) -> Self {
        let (tx, mut events) = mpsc::unbounded_channel();
        let me = Identity {
            system: GCS.system,
            component: GCS.component,
            heartbeat: None,
        };
        let link = link::spawn(0, LinkAddress::parse("udpin:127.0.0.1:0").unwrap(), me, tx);
        assert!(matches!(
            events.recv().await,
            Some(LinkEvent::Opened { .. })
        ));
        let port = link.local_addr().unwrap().port();
        let mut s = Self {
            link,
            events,
            texts: Vec::new(),
            mode: None,
            _vehicle: start(python, port),
        };
        assert!(s.until(Duration::from_secs(20), |s| s.mode.is_some()).await);
        s
    }

    /// Takes the vehicle's frames for up to `limit`, a HEARTBEAT every second when `beating`,
    /// until `done`; true when it held.
    async fn run(&mut self, limit: Duration, beating: bool, done: impl Fn(&Self) -> bool) -> bool {
        let end = tokio::time::Instant::now() + limit;
        let mut beat = tokio::time::Instant::now();
        while tokio::time::Instant::now() < end {
            if done(self) {
                return true;
            }
            if beating && tokio::time::Instant::now() >= beat {
                self.link.send(Some(SYSTEM), gcs_heartbeat());
                beat += Duration::from_secs(1);
            }
            let until = if beating { beat.min(end) } else { end };
            let Ok(Some(ev)) = tokio::time::timeout_at(until, self.events.recv()).await else {
                continue;
            };
            let LinkEvent::Frame { frame, .. } = ev else {
                continue;
            };
            self.on_frame(&frame.msg);
        }
        done(self)
    }

    async fn until(&mut self, limit: Duration, done: impl Fn(&Self) -> bool) -> bool {
        self.run(limit, true, done).await
    }

    fn on_frame(&mut self, msg: &Msg) {
        match msg {
            Msg::HEARTBEAT(h) => self.mode = Some(h.custom_mode),
            Msg::STATUSTEXT(t) => {
                let end = t.text.iter().position(|&b| b == 0).unwrap_or(t.text.len());
                self.texts
                    .push(String::from_utf8_lossy(&t.text[..end]).to_string());
            }
            _ => {}
        }
    }

    async fn command(&mut self, cmd: MavCmd, p1: f32, p2: f32) {
        let msg = Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            command: cmd,
            target_system: SYSTEM,
            target_component: COMP_AUTOPILOT,
            ..Default::default()
        });
        self.link.send(Some(SYSTEM), msg);
        let end = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            let ev = tokio::time::timeout_at(end, self.events.recv()).await;
            let Ok(Some(LinkEvent::Frame { frame, .. })) = ev else {
                assert!(ev.is_ok(), "{cmd:?}: no COMMAND_ACK");
                continue;
            };
            if let Msg::COMMAND_ACK(a) = &frame.msg {
                if a.command == cmd {
                    assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED, "{cmd:?}");
                    return;
                }
            }
            self.on_frame(&frame.msg);
        }
    }

    /// Uploads a takeoff, a waypoint 1 km north (a long way at 10 m/s) and RTL, and starts it.
    async fn fly(&mut self) {
        let (lat, lon) = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
        let items: Vec<MissionItem> = [
            (CMD_NAV_TAKEOFF, lat, lon, 20.0),
            (CMD_NAV_WAYPOINT, lat - 90_000, lon, 20.0),
            (CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0),
        ]
        .iter()
        .enumerate()
        .map(|(i, &(c, x, y, z))| MissionItem::global(i as u16, c, x, y, z))
        .collect();
        let retry = RetryConfig {
            step_timeout: Duration::from_millis(500),
            retries: 5,
        };
        let target = Endpoint::new(SYSTEM, COMP_AUTOPILOT);
        let now = std::time::Instant::now();
        let mut up = Upload::new(GCS, target, MissionKind::Mission, items, retry, now);
        while up.outcome().is_none() {
            while let Some(m) = up.poll_transmit() {
                self.link.send(Some(SYSTEM), m);
            }
            let until = tokio::time::Instant::from_std(up.poll_timeout().unwrap());
            match tokio::time::timeout_at(until, self.events.recv()).await {
                Ok(Some(LinkEvent::Frame { frame, .. })) => {
                    up.handle_message(target, &frame.msg, std::time::Instant::now())
                }
                _ => up.handle_timeout(std::time::Instant::now()),
            }
        }
        assert!(matches!(up.outcome(), Some(Ok(_))), "{:?}", up.outcome());
        let guided = ardupilot_mode::GUIDED as f32;
        self.command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, guided).await;
        self.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
            .await;
        self.command(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0).await;
    }
}

async fn failsafe_checklist(python: bool) {
    let mut s = Station::new(python).await;
    s.fly().await;
    let auto = |s: &Station| s.mode == Some(ardupilot_mode::AUTO);
    assert!(s.until(Duration::from_secs(5), auto).await, "{:?}", s.mode);
    // Heard for three more seconds: it keeps flying its mission.
    assert!(!s.until(Duration::from_secs(3), |s| !auto(s)).await);
    assert!(s.texts.is_empty(), "{:?}", s.texts);
    // Silent: after FS_GCS_TIMEOUT (2 s) it returns to launch, saying why.
    let rtl = |s: &Station| s.mode == Some(ardupilot_mode::RTL);
    assert!(
        s.run(Duration::from_secs(15), false, rtl).await,
        "python {python}: {:?} {:?}",
        s.mode,
        s.texts
    );
    assert_eq!(s.texts, vec!["GCS Failsafe".to_string()]);
    // Heard again: cleared, and it stays in RTL.
    let cleared = |s: &Station| s.texts.len() == 2;
    assert!(s.until(Duration::from_secs(10), cleared).await);
    assert_eq!(s.texts[1], "GCS Failsafe Cleared");
    assert!(!s.until(Duration::from_secs(3), |s| !rtl(s)).await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn our_vehicle_returns_home_when_its_gcs_falls_silent_and_stays_in_rtl() {
    failsafe_checklist(false).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_vehicle_returns_home_when_its_gcs_falls_silent_and_stays_in_rtl() {
    failsafe_checklist(true).await;
}
