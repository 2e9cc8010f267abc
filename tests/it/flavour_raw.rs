//! Both simulators with frames from a raw socket: a fence transfer over MAVLink 1 (ArduPilot
//! refuses it, "Need mavlink2 for item transfer"; PX4 serves it), and a stranger's command
//! (ignored: each vehicle takes datagrams only from the address it sends to, research 9), and
//! PX4's port layout (instance i sends from 18570 + i).

use std::time::Duration;

use mavfleet::mavlink::codec::{encode_v2, Decoder};
use mavfleet::mavlink::dialect::{self, MavCmd, MavMissionResult};
use mavfleet::mavlink::{MissionKind, Msg};
use mavfleet::sim::Flavour;
use mavlink::Message;
use tokio::net::UdpSocket;

use crate::flavour_gcs::{connect_raw, Implementation};
use crate::flavour_steps::count;
use crate::mavlink_links::GCS;

/// A MAVLink 1 frame of `msg` with the extension bytes a MAVLink 2 serialiser writes (a
/// MAVLink 1 frame may carry them; receivers read what is there).
fn v1_frame(msg: &Msg) -> Vec<u8> {
    let v2 = encode_v2(GCS.system, GCS.component, 0, msg);
    let len = usize::from(v2[1]);
    let id = u8::try_from(msg.message_id()).expect("a MAVLink 1 message id");
    let mut f = vec![0xFE, v2[1], 0, GCS.system, GCS.component, id];
    f.extend_from_slice(&v2[10..10 + len]);
    let crc = mavlink::calculate_crc(&f[1..], Msg::extra_crc(msg.message_id()));
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

fn command(cmd: MavCmd, p1: f32, p2: f32) -> Msg {
    Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
        command: cmd,
        param1: p1,
        param2: p2,
        target_system: crate::flavour_gcs::SYSTEM,
        target_component: 1,
        ..Default::default()
    })
}

/// Frames from the vehicle until `pred` holds (or 5 s pass), with the texts on the way.
async fn until(
    sock: &UdpSocket,
    dec: &mut Decoder,
    texts: &mut Vec<String>,
    mut pred: impl FnMut(&Msg) -> bool,
) -> Option<Msg> {
    let mut buf = [0u8; 2048];
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        while let Some(f) = dec.next_frame() {
            if let Msg::STATUSTEXT(t) = &f.msg {
                let end = t.text.iter().position(|&b| b == 0).unwrap_or(t.text.len());
                texts.push(String::from_utf8_lossy(&t.text[..end]).to_string());
            }
            if pred(&f.msg) {
                return Some(f.msg);
            }
        }
        let n = tokio::time::timeout_at(deadline, sock.recv(&mut buf))
            .await
            .ok()?
            .ok()?;
        dec.push(&buf[..n]);
    }
}

#[allow(deprecated)] // MISSION_REQUEST is what PX4 asks seq 0 with
async fn raw_frames(imp: Implementation, flavour: Flavour) {
    let (gcs, mut dec, vehicle, _vehicle) = connect_raw(imp, flavour, 0).await;
    let mut texts = Vec::new();
    gcs.send(&v1_frame(&count(MissionKind::Fence, 3)))
        .await
        .unwrap();
    let answer = until(&gcs, &mut dec, &mut texts, |m| {
        matches!(
            m,
            Msg::MISSION_ACK(_) | Msg::MISSION_REQUEST(_) | Msg::MISSION_REQUEST_INT(_)
        )
    })
    .await;
    if flavour == Flavour::ArduPilot {
        assert!(
            matches!(&answer, Some(Msg::MISSION_ACK(a)) if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED),
            "{imp:?}: {answer:?}"
        );
        until(&gcs, &mut dec, &mut texts, |m| {
            matches!(m, Msg::STATUSTEXT(_))
        })
        .await;
        assert!(
            texts.iter().any(|t| t == "Need mavlink2 for item transfer"),
            "{imp:?}: {texts:?}"
        );
    } else {
        assert!(
            matches!(&answer, Some(Msg::MISSION_REQUEST(r)) if r.seq == 0),
            "{imp:?}: PX4 takes it: {answer:?}"
        );
    }
    // A stranger's command first, then ours: ours is answered, the stranger's never.
    let stranger = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let speed = command(MavCmd::MAV_CMD_DO_CHANGE_SPEED, 1.0, 3.0);
    stranger
        .send_to(&encode_v2(GCS.system, GCS.component, 1, &speed), vehicle)
        .await
        .unwrap();
    let interval = command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 200_000.0);
    gcs.send(&encode_v2(GCS.system, GCS.component, 2, &interval))
        .await
        .unwrap();
    let mut acks = Vec::new();
    let ours = until(&gcs, &mut dec, &mut texts, |m| match m {
        Msg::COMMAND_ACK(a) => {
            acks.push(a.command);
            a.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
        }
        _ => false,
    })
    .await;
    assert!(ours.is_some(), "{imp:?}: our command answered");
    assert_eq!(acks, vec![MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL], "{imp:?}");
    let mut scratch = [0u8; 64];
    assert!(
        stranger.try_recv_from(&mut scratch).is_err(),
        "{imp:?}: a reply went to the stranger"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rust_sim_refuses_mavlink_1_fences_like_ardupilot_and_ignores_strangers() {
    raw_frames(Implementation::Rust, Flavour::ArduPilot).await;
    raw_frames(Implementation::Rust, Flavour::Px4).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_sim_refuses_mavlink_1_fences_like_ardupilot_and_ignores_strangers() {
    raw_frames(Implementation::Pymavlink, Flavour::ArduPilot).await;
    raw_frames(Implementation::Pymavlink, Flavour::Px4).await;
}

/// A port `p` with `p + 1` free too, found by binding both at 0-chosen addresses and letting
/// them go (the simulators bind them next; another process taking one meanwhile makes the
/// simulator fail loudly, not this test pass wrongly).
fn two_free_ports() -> u16 {
    for _ in 0..50 {
        let a = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let p = a.local_addr().unwrap().port();
        if p < u16::MAX && std::net::UdpSocket::bind(("127.0.0.1", p + 1)).is_ok() {
            return p;
        }
    }
    panic!("no two consecutive free UDP ports");
}

/// PX4 SITL instance i sends its ground-station link from 18570 + i (research §7, 9.2): both
/// simulators' command lines with `--px4` send vehicle `s` from `--local-port` + s - 1.
async fn px4_port_layout(simulator: &str) {
    let gcs = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let base = two_free_ports();
    let connect = format!("udpout:127.0.0.1:{}", gcs.local_addr().unwrap().port());
    let args = [
        "--system-id",
        "1",
        "--count",
        "2",
        "--px4",
        "--position-after",
        "0",
        "--connect",
        &connect,
        "--local-port",
        &base.to_string(),
    ];
    let mut command = if simulator == "rust" {
        let mut c = tokio::process::Command::new(env!("CARGO_BIN_EXE_mavfleet"));
        c.arg("sim");
        c
    } else {
        let mut c = tokio::process::Command::new(crate::interop::python());
        c.arg(crate::interop::sitl("vehicle.py"));
        c
    };
    let _child = command
        .args(args)
        .stdout(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut seen = std::collections::BTreeMap::new();
    let mut buf = [0u8; 2048];
    while seen.len() < 2 {
        let (n, from) = tokio::time::timeout(Duration::from_secs(20), gcs.recv_from(&mut buf))
            .await
            .unwrap_or_else(|_| panic!("{simulator}: both vehicles speak ({seen:?})"))
            .unwrap();
        let mut dec = Decoder::new();
        dec.push(&buf[..n]);
        while let Some(f) = dec.next_frame() {
            seen.insert(f.system, from.port());
        }
    }
    let expected: std::collections::BTreeMap<u8, u16> = [(1, base), (2, base + 1)].into();
    assert_eq!(seen, expected, "{simulator}: system id -> source port");
}

#[tokio::test]
async fn both_px4_sims_send_each_instance_from_its_own_port_as_px4_sitl() {
    px4_port_layout("rust").await;
    px4_port_layout("pymavlink").await;
}
