//! Both simulated vehicles (ours in Rust, the independent one on pymavlink) reproduce what a
//! real ArduCopter and a real PX4 did on the wire (research notes 9, 9.1, 9.2): one checklist
//! per flavour, run over loopback UDP against each implementation, with our ground-station
//! engines.

use std::collections::HashMap;
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavfleet::geodesy::{deg_to_e7, LatLonAlt};
use mavfleet::link::{LinkEvent, LinkHandle};
use mavfleet::mavlink::autopilot::{ardupilot_mode, px4_mode, Family};
use mavfleet::mavlink::dialect::{self, MavAutopilot, MavCmd, MavModeFlag, MavResult};
use mavfleet::mavlink::items::{
    fence_items, FenceRegion, MissionItem, CMD_DO_CHANGE_SPEED, CMD_NAV_LOITER_TIME,
    CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, FRAME_MISSION,
};
use mavfleet::mavlink::readback;
use mavfleet::mavlink::transfer::{Download, Outcome, Transfer, TransferError, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT};
use mavfleet::sim::{spawn_udp, Flavour, SimConfig, SimControl, SimLink};
use tokio::sync::{mpsc, watch};

use crate::mavlink_links::{fixture_link, GCS};

const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);
const SYSTEM: u8 = 7;
const RETRY: RetryConfig = RetryConfig {
    step_timeout: Duration::from_millis(400),
    retries: 5,
};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Implementation {
    Rust,
    Pymavlink,
}

/// A vehicle under test and how it was started.
#[derive(Debug, Clone, Copy)]
struct Spec {
    flavour: Flavour,
    speedup: f64,
    arm_after: f64,
    position_after: Option<f64>,
}

/// Keeps a vehicle running until dropped.
enum Running {
    Rust(#[allow(dead_code)] watch::Sender<bool>),
    Python(#[allow(dead_code)] tokio::process::Child),
}

fn start(imp: Implementation, spec: Spec, port: u16) -> Running {
    match imp {
        Implementation::Rust => {
            let mut cfg = SimConfig::new(SYSTEM, HOME);
            cfg.flavour = spec.flavour;
            cfg.speedup = spec.speedup;
            cfg.arm_after = Some(Duration::from_secs_f64(spec.arm_after));
            if let Some(p) = spec.position_after {
                cfg.position_after = Duration::from_secs_f64(p);
            }
            let (stop, rx) = watch::channel(false);
            tokio::spawn(spawn_udp(
                cfg,
                SimLink {
                    connect: ([127, 0, 0, 1], port).into(),
                    loss: 0.0,
                    seed: 0,
                },
                Arc::new(SimControl::default()),
                Arc::new(std::sync::Mutex::new(None)),
                rx,
            ));
            Running::Rust(stop)
        }
        Implementation::Pymavlink => {
            let mut args = vec![
                "--system-id".to_string(),
                SYSTEM.to_string(),
                "--connect".into(),
                format!("udpout:127.0.0.1:{port}"),
                format!("--home={},{},{}", HOME.lat_deg, HOME.lon_deg, HOME.alt_m),
                "--speedup".into(),
                spec.speedup.to_string(),
                "--arm-after".into(),
                spec.arm_after.to_string(),
            ];
            args.push(match spec.flavour {
                Flavour::ArduPilot => "--ardupilot".into(),
                Flavour::Px4 => "--px4".into(),
                Flavour::Generic => unreachable!("the checklists are per flavour"),
            });
            if let Some(p) = spec.position_after {
                args.extend(["--position-after".into(), p.to_string()]);
            }
            let child = tokio::process::Command::new(crate::interop::python())
                .arg(crate::interop::sitl("vehicle.py"))
                .args(&args)
                .stdout(Stdio::null())
                .kill_on_drop(true)
                .spawn()
                .unwrap();
            Running::Python(child)
        }
    }
}

/// Our ground-station side: a link, every frame the vehicle sent, its STATUSTEXTs reassembled.
struct Gcs {
    link: LinkHandle,
    events: mpsc::UnboundedReceiver<LinkEvent>,
    target: Endpoint,
    texts: Vec<String>,
    chunks: HashMap<u16, String>,
    /// Message ids seen (e.g. to know which item requests the vehicle sent).
    seen: Vec<Msg>,
    /// The first HEARTBEAT, received right after the vehicle booted.
    boot_heartbeat: dialect::HEARTBEAT_DATA,
    _vehicle: Running,
}

impl Gcs {
    async fn connect(imp: Implementation, spec: Spec) -> Self {
        let (link, events) = fixture_link().await;
        let port = link.local_addr().unwrap().port();
        let vehicle = start(imp, spec, port);
        let mut gcs = Self {
            link,
            events,
            target: Endpoint::new(SYSTEM, COMP_AUTOPILOT),
            texts: Vec::new(),
            chunks: HashMap::new(),
            seen: Vec::new(),
            boot_heartbeat: dialect::HEARTBEAT_DATA::default(),
            _vehicle: vehicle,
        };
        match gcs
            .wait(Duration::from_secs(20), |m| matches!(m, Msg::HEARTBEAT(_)))
            .await
        {
            Some(Msg::HEARTBEAT(h)) => gcs.boot_heartbeat = h,
            other => panic!("{imp:?}: no heartbeat ({other:?})"),
        }
        gcs
    }

    /// The next frame from the vehicle within `timeout`; STATUSTEXTs are collected on the way.
    async fn next(&mut self, until: tokio::time::Instant) -> Option<Msg> {
        loop {
            let ev = tokio::time::timeout_at(until, self.events.recv())
                .await
                .ok()??;
            let LinkEvent::Frame { frame, .. } = ev else {
                continue;
            };
            if frame.system != SYSTEM {
                continue;
            }
            if let Msg::STATUSTEXT(t) = &frame.msg {
                self.on_text(t);
            }
            self.seen.push(frame.msg.clone());
            return Some(frame.msg);
        }
    }

    fn on_text(&mut self, t: &dialect::STATUSTEXT_DATA) {
        let end = t.text.iter().position(|&b| b == 0);
        let part = String::from_utf8_lossy(&t.text[..end.unwrap_or(t.text.len())]).to_string();
        if t.id == 0 {
            self.texts.push(part);
            return;
        }
        let whole = self.chunks.entry(t.id).or_default();
        whole.push_str(&part);
        if end.is_some() {
            let text = std::mem::take(whole);
            self.texts.push(text);
        }
    }

    async fn wait(&mut self, timeout: Duration, mut pred: impl FnMut(&Msg) -> bool) -> Option<Msg> {
        let until = tokio::time::Instant::now() + timeout;
        while let Some(m) = self.next(until).await {
            if pred(&m) {
                return Some(m);
            }
        }
        None
    }

    /// Sends a command and returns the vehicle's answer.
    async fn command(&mut self, cmd: MavCmd, p: [f32; 3]) -> MavResult {
        let msg = Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: cmd,
            target_system: SYSTEM,
            target_component: COMP_AUTOPILOT,
            confirmation: 0,
        });
        self.link.send(Some(SYSTEM), msg);
        let ack = self
            .wait(
                Duration::from_secs(5),
                |m| matches!(m, Msg::COMMAND_ACK(a) if a.command == cmd),
            )
            .await;
        match ack {
            Some(Msg::COMMAND_ACK(a)) => a.result,
            other => panic!("{cmd:?}: no COMMAND_ACK ({other:?})"),
        }
    }

    /// Runs a transfer engine to its end, keeping every frame seen.
    async fn transfer(&mut self, engine: &mut impl Transfer) -> Result<Outcome, TransferError> {
        loop {
            while let Some(m) = engine.poll_transmit() {
                self.link.send(Some(SYSTEM), m);
            }
            if let Some(o) = engine.outcome() {
                return o.clone();
            }
            let until = engine
                .poll_timeout()
                .map(tokio::time::Instant::from_std)
                .unwrap_or_else(|| tokio::time::Instant::now() + Duration::from_secs(5));
            match self.next(until).await {
                Some(m) => engine.handle_message(self.target, &m, Instant::now()),
                None => engine.handle_timeout(Instant::now()),
            }
        }
    }

    async fn upload(
        &mut self,
        kind: MissionKind,
        items: &[MissionItem],
    ) -> Result<Outcome, TransferError> {
        let mut up = Upload::new(
            GCS,
            self.target,
            kind,
            items.to_vec(),
            RETRY,
            Instant::now(),
        );
        self.transfer(&mut up).await
    }

    async fn download(&mut self, kind: MissionKind) -> Vec<MissionItem> {
        let mut down = Download::new(GCS, self.target, kind, RETRY, Instant::now());
        match self.transfer(&mut down).await {
            Ok(Outcome::Items(items)) => items,
            other => panic!("{kind:?} download: {other:?}"),
        }
    }

    fn text_starting(&self, prefix: &str) -> bool {
        self.texts.iter().any(|t| t.starts_with(prefix))
    }
}

/// A mission: [home slot], takeoff (at `takeoff`), 8 m/s, a waypoint 100 m north with a 4.2 s
/// loiter, RTL.
fn mission(home_slot: bool, takeoff: (i32, i32)) -> Vec<MissionItem> {
    let (lat, lon) = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let north = lat - 9_000; // about 100 m
    let mut items = Vec::new();
    if home_slot {
        items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, lat, lon, 0.0));
    }
    items.push(MissionItem::global(
        0,
        CMD_NAV_TAKEOFF,
        takeoff.0,
        takeoff.1,
        20.0,
    ));
    let mut speed = MissionItem::global(0, CMD_DO_CHANGE_SPEED, 0, 0, 0.0);
    (speed.frame, speed.param1, speed.param2, speed.param3) = (FRAME_MISSION, 1.0, 8.0, -1.0);
    items.push(speed);
    items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, north, lon, 20.0));
    let mut loiter = MissionItem::global(0, CMD_NAV_LOITER_TIME, north, lon, 20.0);
    loiter.param1 = 4.2;
    items.push(loiter);
    items.push(MissionItem::global(0, CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0));
    for (i, it) in items.iter_mut().enumerate() {
        it.seq = i as u16;
    }
    items
}

fn fence() -> Vec<MissionItem> {
    fence_items(&[FenceRegion::Polygon {
        vertices: vec![
            (-353_620_000, 1_491_660_000),
            (-353_620_000, 1_491_675_000),
            (-353_630_000, 1_491_675_000),
        ],
        inclusion: false,
    }])
}

#[allow(deprecated)] // MISSION_REQUEST is what ArduPilot and PX4 send
fn requests(seen: &[Msg]) -> Vec<(bool, u16)> {
    seen.iter()
        .filter_map(|m| match m {
            Msg::MISSION_REQUEST(r) => Some((true, r.seq)),
            Msg::MISSION_REQUEST_INT(r) => Some((false, r.seq)),
            _ => None,
        })
        .collect()
}

async fn ardupilot_checklist(imp: Implementation) {
    let spec = Spec {
        flavour: Flavour::ArduPilot,
        speedup: 2.0,
        arm_after: 3.0,
        position_after: None,
    };
    let mut g = Gcs::connect(imp, spec).await;
    let booted = tokio::time::Instant::now();
    let h = g.boot_heartbeat.clone();
    assert_eq!(
        (h.autopilot, h.custom_mode),
        (MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 0),
        "{imp:?}"
    );
    // An upload before the first position (2 simulated s = 1 s here) is refused.
    let home = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let early = g.upload(MissionKind::Mission, &mission(true, home)).await;
    assert_eq!(early.unwrap_err().denial(), Some(4), "{imp:?}: NO_SPACE");
    // Arming is refused with FAILED and the reason.
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_FAILED
    );
    assert!(g.text_starting("Arm: "), "{imp:?}: {:?}", g.texts);
    // No position stream until asked.
    assert!(
        !g.seen
            .iter()
            .any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_))),
        "{imp:?}"
    );
    let interval = [33.0, 200_000.0, 0.0];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, interval)
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let fix = g
        .wait(
            Duration::from_secs(5),
            |m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat != 0),
        )
        .await;
    assert!(fix.is_some(), "{imp:?}: a position once the GPS is ready");
    assert!(
        booted.elapsed() >= Duration::from_millis(700),
        "{imp:?}: lat/lon 0 for 2 simulated s"
    );
    // Items requested with MISSION_REQUEST; read back in ArduPilot's form.
    let sent = mission(true, home);
    g.seen.clear();
    assert!(matches!(
        g.upload(MissionKind::Mission, &sent).await,
        Ok(Outcome::Accepted { .. })
    ));
    assert!(
        requests(&g.seen).iter().all(|(legacy, _)| *legacy),
        "{imp:?}: {:?}",
        requests(&g.seen)
    );
    let read = g.download(MissionKind::Mission).await;
    assert_eq!(
        readback::compare(Family::ArduPilot, MissionKind::Mission, &sent, &read),
        Ok(()),
        "{imp:?}: {read:?}"
    );
    assert!(
        readback::compare(Family::Generic, MissionKind::Mission, &sent, &read).is_err(),
        "not byte-identical"
    );
    assert_eq!(read[1].frame, 3, "{imp:?}: frame 6 reads back as 3");
    assert_eq!(
        (read[4].param1, read[4].param3),
        (4.0, 1.0),
        "{imp:?}: whole-second loiter, param3 1"
    );
    assert_eq!(read[5].frame, 0, "{imp:?}: RTL without a position: frame 0");
    assert_eq!((read[0].x, read[0].y), home, "{imp:?}: seq 0 is home");
    let fence = fence();
    assert!(g.upload(MissionKind::Fence, &fence).await.is_ok());
    assert_eq!(
        g.download(MissionKind::Fence).await,
        fence,
        "{imp:?}: fence read back unchanged"
    );
    // Armed after the window; MISSION_START only with (0, 0), then AUTO from seq 1.
    tokio::time::sleep_until(booted + Duration::from_millis(1600)).await;
    assert_eq!(
        g.command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, ardupilot_mode::GUIDED as f32, 0.0]
        )
        .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let armed = g.wait(Duration::from_secs(3), |m| matches!(m, Msg::HEARTBEAT(h) if h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))).await;
    assert!(armed.is_some(), "{imp:?}: the heartbeat says armed");
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_DENIED,
        "{imp:?}"
    );
    g.seen.clear();
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}"
    );
    let auto = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::HEARTBEAT(h) if h.custom_mode == ardupilot_mode::AUTO),
        )
        .await;
    assert!(auto.is_some(), "{imp:?}: AUTO");
    let reached = g
        .wait(Duration::from_secs(10), |m| {
            matches!(m, Msg::MISSION_ITEM_REACHED(_))
        })
        .await;
    assert!(reached.is_some());
    let first = g.seen.iter().find_map(|m| match m {
        Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
        _ => None,
    });
    assert_eq!(first, Some(1), "{imp:?}: the takeoff at seq 1 first");
    let set = [4.0, 0.0, 0.0];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, set).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let current = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::MISSION_CURRENT(c) if c.seq == 4),
        )
        .await;
    assert!(current.is_some(), "{imp:?}: MISSION_CURRENT 4");
}

async fn px4_checklist(imp: Implementation) {
    let spec = Spec {
        flavour: Flavour::Px4,
        speedup: 4.0,
        arm_after: 6.0,
        position_after: Some(4.0),
    };
    let mut g = Gcs::connect(imp, spec).await;
    let booted = tokio::time::Instant::now();
    let h = g.boot_heartbeat.clone();
    let boot_mode = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER);
    assert_eq!(
        (h.autopilot, h.custom_mode),
        (MavAutopilot::MAV_AUTOPILOT_PX4, boot_mode),
        "{imp:?}"
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "{imp:?}"
    );
    let denied = "Arming denied: Resolve system health failures first";
    assert!(
        g.texts.iter().any(|t| t == denied),
        "{imp:?}: {:?}",
        g.texts
    );
    // No position at all until the estimator settles (4 simulated s = 1 s here), then streamed
    // without being asked.
    let first = g
        .wait(Duration::from_secs(5), |m| {
            matches!(m, Msg::GLOBAL_POSITION_INT(_))
        })
        .await;
    assert!(
        matches!(first, Some(Msg::GLOBAL_POSITION_INT(p)) if p.lat != 0),
        "{imp:?}"
    );
    assert!(
        booted.elapsed() >= Duration::from_millis(800),
        "{imp:?}: no position before"
    );
    // A takeoff at 0, 0 invalidates the whole mission; seq 0 requested the legacy way.
    g.seen.clear();
    g.texts.clear();
    assert!(g
        .upload(MissionKind::Mission, &mission(false, (0, 0)))
        .await
        .is_ok());
    let req = requests(&g.seen);
    assert_eq!(req.first(), Some(&(true, 0)), "{imp:?}: {req:?}");
    assert!(
        req[1..].iter().all(|(legacy, _)| !legacy),
        "{imp:?}: {req:?}"
    );
    g.wait(Duration::from_millis(300), |_| false).await;
    assert!(
        g.text_starting("First waypoint too far away: "),
        "{imp:?}: {:?}",
        g.texts
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_DENIED
    );
    assert!(
        g.text_starting("Mission start denied! No valid mission"),
        "{imp:?}: {:?}",
        g.texts
    );
    // A valid mission reads back as sent but for the active item; the fence in PX4's form.
    let home = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let sent = mission(false, home);
    assert!(g.upload(MissionKind::Mission, &sent).await.is_ok());
    let read = g.download(MissionKind::Mission).await;
    assert_eq!(
        readback::compare(Family::Px4, MissionKind::Mission, &sent, &read),
        Ok(()),
        "{imp:?}"
    );
    assert_eq!(
        (read[0].current, read[0].frame),
        (1, 6),
        "{imp:?}: active item current, frame 6 kept"
    );
    let fence = fence();
    assert!(g.upload(MissionKind::Fence, &fence).await.is_ok());
    let rf = g.download(MissionKind::Fence).await;
    assert!(
        rf.iter().all(|it| it.frame == 5 && it.autocontinue == 0),
        "{imp:?}: {rf:?}"
    );
    assert_eq!(
        rf.iter().map(|it| it.current).collect::<Vec<_>>(),
        vec![1, 0, 0],
        "{imp:?}"
    );
    assert_eq!(
        readback::compare(Family::Px4, MissionKind::Fence, &fence, &rf),
        Ok(())
    );
    assert_ne!(rf, fence, "not byte-identical");
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_UNSUPPORTED,
        "{imp:?}"
    );
    // Armed (after 6 simulated s) and left on the ground, it disarms itself 10 s later.
    tokio::time::sleep_until(booted + Duration::from_millis(1700)).await;
    let hold = [1.0, px4_mode::MAIN_AUTO as f32, px4_mode::SUB_LOITER as f32];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MODE, hold).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let disarmed = g
        .wait(Duration::from_secs(6), |m| {
            matches!(m, Msg::HEARTBEAT(h) if !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
        })
        .await;
    assert!(disarmed.is_some(), "{imp:?}: disarmed again");
    assert!(
        g.text_starting("Disarmed by auto preflight disarming"),
        "{imp:?}: {:?}",
        g.texts
    );
    // Armed again and started with the first-item parameter: AUTO/MISSION, items reached and the
    // last one repeated.
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mission_mode = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_MISSION);
    let m = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::HEARTBEAT(h) if h.custom_mode == mission_mode),
        )
        .await;
    assert!(m.is_some(), "{imp:?}: AUTO/MISSION");
    g.seen.clear();
    g.wait(Duration::from_millis(2500), |_| false).await;
    let reached: Vec<u16> = g
        .seen
        .iter()
        .filter_map(|m| match m {
            Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .collect();
    let last = *reached.last().expect("items reached");
    assert!(
        reached.iter().filter(|&&s| s == last).count() >= 2,
        "{imp:?}: repeated: {reached:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rust_sim_reproduces_ardupilot_on_the_wire() {
    ardupilot_checklist(Implementation::Rust).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_sim_reproduces_ardupilot_on_the_wire() {
    ardupilot_checklist(Implementation::Pymavlink).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rust_sim_reproduces_px4_on_the_wire() {
    px4_checklist(Implementation::Rust).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_sim_reproduces_px4_on_the_wire() {
    px4_checklist(Implementation::Pymavlink).await;
}
