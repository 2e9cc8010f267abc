//! `mavfleet sim`: simulated vehicles on their own UDP sockets until Ctrl-C (the binary's edge
//! of `mavfleet::sim`).

use anyhow::Context;

use mavfleet::sim::{Flavour, GcsFailsafe, GcsFailsafeAction};

use crate::cli::bridge::start_tlog;
use crate::{parse_home, InputError};

#[derive(clap::Args)]
#[command(
    after_help = "Several --connect addresses: the vehicles are spread over them in \
    order, as evenly as they go (the first addresses take one more when they do not divide), \
    and each address is a system-id space of its own: `--system-id 1 --count 500 --connect A \
    --connect B` runs systems 1..250 to A and systems 1..250 to B. Several --system-id are \
    spread the same way, in the order given."
)]
pub(crate) struct SimArgs {
    /// System id of a vehicle (repeat for several).
    #[arg(long = "system-id", required = true, value_parser = clap::value_parser!(u8).range(1..=254))]
    system_id: Vec<u8>,
    /// Start this many vehicles in all: on each --connect address, ids count up from the
    /// first --system-id.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    count: u32,
    /// Where to send: udpout:HOST:PORT (the ground station's udpin port). Repeat to spread
    /// the vehicles over several ground-station ports or radio networks, each with its own
    /// system ids.
    #[arg(long, required = true)]
    connect: Vec<String>,
    /// Home position LAT,LON,ALT (degrees, degrees, metres).
    #[arg(long, default_value = "-35.3632,149.1652,584.0")]
    home: String,
    /// The autopilot's own cruise speed, m/s, until a DO_CHANGE_SPEED (default 10; 5 with
    /// --px4, PX4's MPC_XY_CRUISE).
    #[arg(long)]
    speed: Option<f64>,
    /// Simulated seconds per real second.
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Fraction of messages dropped in each direction.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Seed of the loss pattern.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Behave like ArduCopter SITL as observed on the wire (see README).
    #[arg(long, conflicts_with = "px4")]
    ardupilot: bool,
    /// Behave like PX4 SITL as observed on the wire (see README).
    #[arg(long)]
    px4: bool,
    /// Refuse arming until this many simulated seconds after boot (default: ArduPilot 4.8,
    /// PX4 the position delay + 2).
    #[arg(long)]
    arm_after: Option<f64>,
    /// PX4: send no position until this many simulated seconds after boot (default 30).
    #[arg(long, requires = "px4")]
    position_after: Option<f64>,
    /// Enable ArduCopter's GCS failsafe: after this many seconds (real time; FS_GCS_TIMEOUT,
    /// 2 to 120) without a HEARTBEAT from --sysid-mygcs, take --fs-gcs-action. Off by default,
    /// as FS_GCS_ENABLE = 0 on ArduCopter.
    #[arg(long, value_name = "S")]
    fs_gcs_timeout: Option<f64>,
    /// What the GCS failsafe does in flight (FS_GCS_ENABLE 1 = rtl, 5 = land).
    #[arg(long, value_enum, default_value_t = FsAction::Rtl, requires = "fs_gcs_timeout")]
    fs_gcs_action: FsAction,
    /// The only system whose HEARTBEATs keep the GCS failsafe quiet (SYSID_MYGCS; the bridge
    /// sends as its `[bridge] system_id`, 245 by default).
    #[arg(long, default_value_t = mavfleet::sim::failsafe::SYSID_MYGCS_DEFAULT, requires = "fs_gcs_timeout")]
    sysid_mygcs: u8,
    /// The MAVLink channel of each vehicle's link (ArduPilot numbers its serial ports so;
    /// SITL's serial0 = 0, the default): the link id of its signed frames; channel 0 takes
    /// unsigned frames even while signing is on, any other only signed ones (and RADIO_STATUS).
    #[arg(long, default_value_t = 0)]
    mavlink_channel: u8,
    /// A signing key stored before boot (64 hex digits, base64 of 32 bytes, or a passphrase
    /// hashed with SHA-256, as the bridge reads key files): signing on from the start.
    /// Without it signing starts at a SETUP_SIGNING (ArduPilot and generic flavours).
    #[arg(long, value_name = "FILE")]
    signing_key: Option<std::path::PathBuf>,
    /// The UDP port the vehicle with system id 1 sends from, the others counting up (PX4 SITL
    /// instance i sends from 18570 + i: the default with --px4); 0 = an ephemeral port each
    /// (the default otherwise, as ArduPilot's udpclient). The vehicles of the k-th --connect
    /// (from 0) add 254 * k.
    #[arg(long, value_name = "PORT")]
    local_port: Option<u16>,
    /// Record every frame in and out of the vehicles as a .tlog.
    #[arg(long, value_name = "FILE.tlog")]
    tlog: Option<std::path::PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum FsAction {
    Rtl,
    Land,
}

/// The settings every simulated vehicle of the command shares.
struct Common {
    flavour: Flavour,
    speed: Option<f64>,
    speedup: f64,
    arm_after: Option<std::time::Duration>,
    position_after: Option<std::time::Duration>,
    gcs_failsafe: GcsFailsafe,
    mavlink_channel: u8,
    signing_key: Option<mavfleet::mavlink::signing::SigningKey>,
    /// The port vehicle 1 sends from (0 or none: ephemeral).
    base_port: Option<u16>,
}

/// The key of `--signing-key FILE`, read as the bridge reads key files.
fn read_key(
    path: Option<&std::path::Path>,
) -> Result<Option<mavfleet::mavlink::signing::SigningKey>, InputError> {
    let Some(path) = path else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError(format!("--signing-key {}: {e}", path.display())))?;
    mavfleet::mavlink::signing::SigningKey::parse(&text)
        .map(Some)
        .map_err(|e| InputError(format!("--signing-key {}: {e}", path.display())))
}

/// The vehicles of one `--connect` address, with the system ids they have there.
struct Group {
    connect: String,
    ids: Vec<u8>,
}

/// The `k`-th of `parts` as even as they go of `n` things in order: (first, length); the first
/// parts take one more when `parts` does not divide `n`.
fn share(n: usize, parts: usize, k: usize) -> (usize, usize) {
    let (each, more) = (n / parts, n % parts);
    (k * each + k.min(more), each + usize::from(k < more))
}

/// The vehicles spread over the `--connect` addresses in order: `--count` of them numbered from
/// the one `--system-id` on each address, or the several `--system-id` given.
fn groups(a: &SimArgs) -> Result<Vec<Group>, InputError> {
    let parts = a.connect.len();
    let mut out = Vec::new();
    for (k, connect) in a.connect.iter().enumerate() {
        let ids: Vec<u8> = if a.system_id.len() > 1 {
            let (first, len) = share(a.system_id.len(), parts, k);
            a.system_id[first..first + len].to_vec()
        } else {
            let first = a.system_id[0];
            let (_, len) = share(a.count as usize, parts, k);
            (0..len)
                .map(|n| {
                    u8::try_from(n)
                        .ok()
                        .and_then(|n| first.checked_add(n))
                        .filter(|id| *id <= 254)
                })
                .collect::<Option<Vec<u8>>>()
                .ok_or_else(|| {
                    let on = if parts > 1 { " on one --connect" } else { "" };
                    InputError(format!(
                        "--system-id {first} --count {}: {len} vehicles{on} run past system id 254",
                        a.count
                    ))
                })?
        };
        out.push(Group {
            connect: connect.clone(),
            ids,
        });
    }
    Ok(out)
}

/// The port vehicle `id` of the `k`-th `--connect` sends from (`base`: that of system 1 on the
/// first).
fn local_port(base: u16, k: usize, id: u8) -> Option<u16> {
    let shift = u16::try_from(k).ok()?.checked_mul(254)?;
    mavfleet::sim::flavour::instance_port(base.checked_add(shift)?, id)
}

/// Checks the arguments that clap cannot (numbers, the failsafe's range, the ids).
fn checked(a: &SimArgs) -> anyhow::Result<(Common, Vec<Group>)> {
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !a.speed.is_none_or(positive) || !positive(a.speedup) {
        return Err(InputError("--speed and --speedup must be positive numbers".into()).into());
    }
    let seconds = |flag: &str, x: Option<f64>| match x {
        Some(s) if !(s.is_finite() && s >= 0.0) => Err(InputError(format!(
            "{flag} {s}: must be a number of seconds >= 0"
        ))),
        _ => Ok(x.map(std::time::Duration::from_secs_f64)),
    };
    if !(0.0..1.0).contains(&a.loss) {
        return Err(InputError(format!("--loss {}: must be in [0, 1)", a.loss)).into());
    }
    let gcs_failsafe = match a.fs_gcs_timeout {
        None => GcsFailsafe::default(),
        Some(t) => {
            let action = match a.fs_gcs_action {
                FsAction::Rtl => GcsFailsafeAction::Rtl,
                FsAction::Land => GcsFailsafeAction::Land,
            };
            GcsFailsafe::enabled(action, t, a.sysid_mygcs)
                .map_err(|e| InputError(format!("--fs-gcs-timeout: {e}")))?
        }
    };
    let flavour = match (a.ardupilot, a.px4) {
        (true, _) => Flavour::ArduPilot,
        (_, true) => Flavour::Px4,
        _ => Flavour::Generic,
    };
    let common = Common {
        flavour,
        speed: a.speed,
        speedup: a.speedup,
        arm_after: seconds("--arm-after", a.arm_after)?,
        position_after: seconds("--position-after", a.position_after)?,
        gcs_failsafe,
        mavlink_channel: a.mavlink_channel,
        signing_key: read_key(a.signing_key.as_deref())?,
        base_port: a
            .local_port
            .or(flavour.default_base_port())
            .filter(|p| *p != 0),
    };
    let groups = groups(a)?;
    if let Some(base) = common.base_port {
        for (k, g) in groups.iter().enumerate() {
            if let Some(last) = g.ids.iter().find(|id| local_port(base, k, **id).is_none()) {
                return Err(InputError(format!(
                    "--local-port {base}: vehicle {last} of --connect {} would send from a \
                     port past 65535",
                    g.connect
                ))
                .into());
            }
        }
    }
    Ok((common, groups))
}

/// Where the vehicles send: the resolved udpout address.
fn remote(connect: &str) -> anyhow::Result<std::net::SocketAddr> {
    match mavfleet::link::LinkAddress::parse(connect).map_err(|e| InputError(e.to_string()))? {
        mavfleet::link::LinkAddress::UdpOut(a) => {
            use std::net::ToSocketAddrs;
            Ok((a.host.as_str(), a.port)
                .to_socket_addrs()
                .ok()
                .and_then(|mut i| i.next())
                .ok_or_else(|| InputError(format!("--connect {connect}: cannot resolve {a}")))?)
        }
        _ => Err(InputError(format!(
            "--connect {connect}: the simulator sends with udpout:HOST:PORT"
        ))
        .into()),
    }
}

pub(crate) fn run_sim(a: SimArgs) -> anyhow::Result<()> {
    let home = parse_home(&a.home)?;
    let (common, groups) = checked(&a)?;
    let remotes = groups
        .iter()
        .map(|g| remote(&g.connect))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (loss, seed) = (a.loss, a.seed);
    let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let remotes = {
        let _inside = rt.enter();
        match start_tlog(a.tlog.as_deref())? {
            // The vehicles talk through relays (one per address) that copy every datagram to
            // the log.
            Some(tap) => remotes
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    let relay = mavfleet::link::relay::udp_relay_from(*r, tap.clone(), k as u64);
                    rt.block_on(relay).context("starting the tlog relay")
                })
                .collect::<anyhow::Result<Vec<_>>>()?,
            None => remotes,
        }
    };
    rt.block_on(async move {
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let mut tasks = Vec::new();
        for (k, (g, remote)) in groups.iter().zip(&remotes).enumerate() {
            for id in &g.ids {
                let link = mavfleet::sim::SimLink {
                    connect: *remote,
                    loss,
                    // Each address its own loss patterns; the first's as with one address.
                    seed: seed ^ ((k as u64) << 8),
                    bind_port: common.base_port.and_then(|b| local_port(b, k, *id)),
                };
                let (cfg, rx) = (vehicle_config(&common, *id, home), stop_rx.clone());
                let state = std::sync::Arc::new(std::sync::Mutex::new(None));
                let control = std::sync::Arc::new(mavfleet::sim::SimControl::default());
                let (id, to) = (*id, *remote);
                tasks.push(tokio::spawn(async move {
                    // One vehicle's failure is reported and does not stop the others.
                    if let Err(e) = mavfleet::sim::spawn_udp(cfg, link, control, state, rx).await {
                        eprintln!("vehicle {id} (to {to}): {e}");
                    }
                }));
            }
            let from = match common.base_port {
                Some(b) => format!(
                    " from port {} + system id - 1",
                    u32::from(b) + 254 * k as u32
                ),
                None => String::new(),
            };
            let last = k + 1 == groups.len();
            let stops = if last { "; Ctrl-C stops" } else { "" };
            println!(
                "simulating vehicles {:?}, sending to {remote}{from}{stops}",
                g.ids
            );
        }
        let _ = tokio::signal::ctrl_c().await;
        let _ = stop.send(true);
        for t in tasks {
            let _ = t.await;
        }
    });
    Ok(())
}

/// The simulated vehicle with system id `id`, as the command's settings say.
fn vehicle_config(
    common: &Common,
    id: u8,
    home: mavfleet::geodesy::LatLonAlt,
) -> mavfleet::sim::SimConfig {
    let mut cfg = mavfleet::sim::SimConfig::new(id, home);
    cfg.speed_m_s = common.speed;
    cfg.speedup = common.speedup;
    cfg.flavour = common.flavour;
    cfg.arm_after = common.arm_after;
    cfg.gcs_failsafe = common.gcs_failsafe;
    cfg.mavlink_channel = common.mavlink_channel;
    cfg.signing_key = common.signing_key.clone();
    if let Some(p) = common.position_after {
        cfg.position_after = p;
    }
    cfg
}

#[cfg(test)]
mod tests {
    use super::share;

    #[test]
    fn vehicles_spread_over_the_addresses_in_order() {
        let parts = |n, p| (0..p).map(|k| share(n, p, k)).collect::<Vec<_>>();
        assert_eq!(parts(500, 2), [(0, 250), (250, 250)]);
        assert_eq!(parts(5, 3), [(0, 2), (2, 2), (4, 1)]);
        assert_eq!(parts(1, 2), [(0, 1), (1, 0)]);
        assert_eq!(parts(7, 1), [(0, 7)]);
    }
}
