//! The flavour checklists' harness: a vehicle of either implementation started on loopback
//! UDP, and our ground-station side of it (a link, every frame seen, STATUSTEXTs reassembled,
//! commands and transfers with our engines).

use std::collections::HashMap;
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavfleet::geodesy::LatLonAlt;
use mavfleet::link::{LinkEvent, LinkHandle};
use mavfleet::mavlink::dialect::{self, MavCmd, MavResult};
use mavfleet::mavlink::items::MissionItem;
use mavfleet::mavlink::transfer::{Download, Outcome, Transfer, TransferError, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, Msg, RetryConfig, COMP_AUTOPILOT};
use mavfleet::sim::{spawn_udp, Flavour, SimConfig, SimControl, SimLink};
use tokio::sync::{mpsc, watch};

use crate::mavlink_links::{fixture_link, GCS};

pub(crate) const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);
pub(crate) const SYSTEM: u8 = 7;
const RETRY: RetryConfig = RetryConfig {
    step_timeout: Duration::from_millis(400),
    retries: 5,
};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Implementation {
    Rust,
    Pymavlink,
}

/// A vehicle under test and how it was started.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Spec {
    pub(crate) flavour: Flavour,
    pub(crate) speedup: f64,
    pub(crate) arm_after: f64,
    pub(crate) position_after: Option<f64>,
    /// The vehicle link's MAVLink channel (0 = SITL's serial0, which takes unsigned frames).
    pub(crate) mavlink_channel: u8,
}

/// Keeps a vehicle running until dropped.
pub(crate) enum Running {
    Rust(#[allow(dead_code)] watch::Sender<bool>),
    Python(#[allow(dead_code)] tokio::process::Child),
}

pub(crate) fn start(imp: Implementation, spec: Spec, port: u16) -> Running {
    match imp {
        Implementation::Rust => {
            let mut cfg = SimConfig::new(SYSTEM, HOME);
            cfg.flavour = spec.flavour;
            cfg.speedup = spec.speedup;
            cfg.arm_after = Some(Duration::from_secs_f64(spec.arm_after));
            if let Some(p) = spec.position_after {
                cfg.position_after = Duration::from_secs_f64(p);
            }
            cfg.mavlink_channel = spec.mavlink_channel;
            let (stop, rx) = watch::channel(false);
            tokio::spawn(spawn_udp(
                cfg,
                SimLink {
                    connect: ([127, 0, 0, 1], port).into(),
                    loss: 0.0,
                    seed: 0,
                    bind_port: None,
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
                "--mavlink-channel".into(),
                spec.mavlink_channel.to_string(),
                // Ephemeral ports: PX4's 18570 + instance would collide between tests.
                "--local-port".into(),
                "0".into(),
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

/// A vehicle in real time, arming at once (PX4: a position at once), sending to a raw UDP
/// socket that is then connected to it: the socket, a decoder holding the first datagram, the
/// vehicle's address, and the running vehicle.
pub(crate) async fn connect_raw(
    imp: Implementation,
    flavour: Flavour,
    mavlink_channel: u8,
) -> (
    tokio::net::UdpSocket,
    mavfleet::mavlink::codec::Decoder,
    std::net::SocketAddr,
    Running,
) {
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let spec = Spec {
        flavour,
        speedup: 1.0,
        arm_after: 0.0,
        position_after: (flavour == Flavour::Px4).then_some(0.0),
        mavlink_channel,
    };
    let vehicle = start(imp, spec, sock.local_addr().unwrap().port());
    let mut buf = [0u8; 2048];
    let (n, from) = tokio::time::timeout(Duration::from_secs(20), sock.recv_from(&mut buf))
        .await
        .expect("the vehicle speaks")
        .unwrap();
    sock.connect(from).await.unwrap();
    let mut dec = mavfleet::mavlink::codec::Decoder::new();
    dec.push(&buf[..n]);
    (sock, dec, from, vehicle)
}

/// Our ground-station side: a link, every frame the vehicle sent, its STATUSTEXTs reassembled.
pub(crate) struct Gcs {
    pub(crate) link: LinkHandle,
    events: mpsc::UnboundedReceiver<LinkEvent>,
    target: Endpoint,
    pub(crate) texts: Vec<String>,
    chunks: HashMap<u16, String>,
    /// Message ids seen (e.g. to know which item requests the vehicle sent).
    pub(crate) seen: Vec<Msg>,
    /// The first HEARTBEAT, received right after the vehicle booted.
    pub(crate) boot_heartbeat: dialect::HEARTBEAT_DATA,
    _vehicle: Running,
}

impl Gcs {
    pub(crate) async fn connect(imp: Implementation, spec: Spec) -> Self {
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

    pub(crate) async fn wait(
        &mut self,
        timeout: Duration,
        mut pred: impl FnMut(&Msg) -> bool,
    ) -> Option<Msg> {
        let until = tokio::time::Instant::now() + timeout;
        while let Some(m) = self.next(until).await {
            if pred(&m) {
                return Some(m);
            }
        }
        None
    }

    /// Sends a command and returns the vehicle's answer.
    pub(crate) async fn command(&mut self, cmd: MavCmd, p: [f32; 3]) -> MavResult {
        self.command7(cmd, p, 0.0).await
    }

    /// A command with its param7 too.
    pub(crate) async fn command7(&mut self, cmd: MavCmd, p: [f32; 3], param7: f32) -> MavResult {
        let msg = Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7,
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

    pub(crate) async fn upload(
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

    pub(crate) async fn download(&mut self, kind: MissionKind) -> Vec<MissionItem> {
        let mut down = Download::new(GCS, self.target, kind, RETRY, Instant::now());
        match self.transfer(&mut down).await {
            Ok(Outcome::Items(items)) => items,
            other => panic!("{kind:?} download: {other:?}"),
        }
    }

    pub(crate) fn text_starting(&self, prefix: &str) -> bool {
        self.texts.iter().any(|t| t.starts_with(prefix))
    }
}
