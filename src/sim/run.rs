//! The I/O edge of a simulated vehicle: one connected UDP socket per vehicle (it sends from its
//! own address and accepts datagrams only from the address it sends to, like ArduPilot SITL),
//! seeded loss in each direction, a silence switch to simulate a lost vehicle, and the link's
//! signing (`sim::signing`).

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::net::UdpSocket;
use tokio::sync::watch;

use super::signing::{LinkSigning, Reception};
use super::vehicle::{SimConfig, SimVehicle};
use crate::link::signing_now;
use crate::mavlink::codec::{encode_v2, Decoder};
use crate::mavlink::{Endpoint, COMP_AUTOPILOT};

/// Shared switches and counters of a running simulated vehicle.
#[derive(Debug, Default)]
pub struct SimControl {
    /// While set the vehicle neither sends nor hears anything (a lost link).
    pub silent: AtomicBool,
    pub dropped_in: AtomicU64,
    pub dropped_out: AtomicU64,
    pub sent: AtomicU64,
    /// Frames dropped by the signing rules (`sim::signing`).
    pub refused_signing: AtomicU64,
}

/// Link settings of one simulated vehicle.
#[derive(Debug, Clone, Copy)]
pub struct SimLink {
    pub connect: SocketAddr,
    /// Fraction of messages dropped in each direction.
    pub loss: f64,
    pub seed: u64,
    /// The local port to send from; `None` = an ephemeral one (ArduPilot SITL's
    /// `udpclient`). PX4 SITL instance i sends from 18570 + i (`mavfleet sim` chooses).
    pub bind_port: Option<u16>,
}

/// Runs one simulated vehicle on its own UDP socket until `stop` turns true. The vehicle's
/// state is shared for inspection by tests.
pub async fn spawn_udp(
    cfg: SimConfig,
    link: SimLink,
    control: Arc<SimControl>,
    state: Arc<std::sync::Mutex<Option<SimSnapshot>>>,
    mut stop: watch::Receiver<bool>,
) -> std::io::Result<()> {
    let ip: std::net::IpAddr = if link.connect.is_ipv4() {
        std::net::Ipv4Addr::LOCALHOST.into()
    } else {
        std::net::Ipv6Addr::LOCALHOST.into()
    };
    let bind = SocketAddr::new(ip, link.bind_port.unwrap_or(0));
    let socket = UdpSocket::bind(bind)
        .await
        .map_err(|e| std::io::Error::new(e.kind(), format!("binding {bind}: {e}")))?;
    socket.connect(link.connect).await?;
    let mut rng = ChaCha8Rng::seed_from_u64(link.seed ^ u64::from(cfg.system_id));
    let mut signing = LinkSigning::new(
        cfg.mavlink_channel,
        cfg.signing_key.clone().map(|k| (k, signing_now())),
        cfg.flavour.takes_setup_signing(),
    );
    let mut vehicle = SimVehicle::new(cfg, tokio::time::Instant::now().into_std());
    let mut decoder = Decoder::new();
    let mut seq: u8 = 0;
    let mut buf = vec![0u8; 2048];
    loop {
        let deadline = tokio::time::Instant::from_std(vehicle.poll_timeout());
        tokio::select! {
            _ = stop.changed() => {
                if *stop.borrow() { return Ok(()); }
            }
            r = socket.recv(&mut buf) => {
                // A refused send (nobody listening yet) surfaces here on Linux: keep going.
                let n = match r { Ok(n) => n, Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => 0, Err(e) => return Err(e) };
                decoder.push(&buf[..n]);
                let now = tokio::time::Instant::now().into_std();
                while let Some(frame) = decoder.next_frame() {
                    if control.silent.load(Ordering::Relaxed) {
                        continue;
                    }
                    if link.loss > 0.0 && rng.gen_bool(link.loss.min(1.0)) {
                        control.dropped_in.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    if let Reception::Refused(_) = signing.receive(vehicle.system_id(), &frame, signing_now()) {
                        control.refused_signing.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    vehicle.handle_frame(Endpoint::new(frame.system, frame.component), &frame.msg, frame.version, now);
                }
            }
            _ = tokio::time::sleep_until(deadline) => {
                vehicle.handle_timeout(tokio::time::Instant::now().into_std());
            }
        }
        while let Some(msg) = vehicle.poll_transmit() {
            if control.silent.load(Ordering::Relaxed) {
                continue;
            }
            if link.loss > 0.0 && rng.gen_bool(link.loss.min(1.0)) {
                control.dropped_out.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let mut bytes = encode_v2(vehicle.system_id(), COMP_AUTOPILOT, seq, &msg);
            seq = seq.wrapping_add(1);
            signing.sign(&mut bytes, vehicle.has_gps_time().then(signing_now));
            match socket.send(&bytes).await {
                Ok(_) => {
                    control.sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(e) => return Err(e),
            }
        }
        if let Ok(mut s) = state.lock() {
            *s = Some(SimSnapshot::of(&vehicle));
        }
    }
}

/// What a test may inspect of a running vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSnapshot {
    pub mission: Vec<crate::mavlink::items::MissionItem>,
    pub fence: Vec<crate::mavlink::items::MissionItem>,
    pub reached: Vec<u16>,
    pub armed: bool,
    /// HEARTBEAT.custom_mode in the flavour's encoding.
    pub mode: u32,
    pub position_enu: [f64; 3],
    /// The speed it flies now (its own cruise speed until a DO_CHANGE_SPEED), m/s.
    pub cruise_m_s: f64,
    /// Each item it reached as (command, degE7 latitude, longitude), in the order reached,
    /// as it flew the item (`SimVehicle::flown`): the vehicle's own record of what it flew,
    /// whatever missions it was given since. (A finishing LOITER_UNLIM sits on the last target: count
    /// NAV_WAYPOINTs to count targets.)
    pub flown: Vec<(u16, i32, i32)>,
}

impl SimSnapshot {
    fn of(v: &SimVehicle) -> Self {
        let p = v.position_enu();
        Self {
            mission: v.mission().to_vec(),
            fence: v.fence().to_vec(),
            reached: v.reached().to_vec(),
            armed: v.is_armed(),
            mode: v.mode(),
            position_enu: [p.x, p.y, p.z],
            cruise_m_s: v.cruise_m_s(),
            flown: v.flown().to_vec(),
        }
    }
}
