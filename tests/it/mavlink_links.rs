//! Transfers over real loopback UDP against the Rust simulated vehicle, with seeded loss in
//! both directions; several vehicles behind one `udpin` port; malformed input on a link.

use std::sync::Arc;
use std::time::{Duration, Instant};

use mavfleet::geodesy::LatLonAlt;
use mavfleet::link::session::{run_transfer, wait_for_system};
use mavfleet::link::{self, Identity, LinkAddress, LinkEvent, LinkHandle};
use mavfleet::mavlink::items::{fence_items, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
use mavfleet::mavlink::transfer::{Download, Outcome, Upload};
use mavfleet::mavlink::{Endpoint, MissionKind, RetryConfig, COMP_AUTOPILOT, COMP_MISSIONPLANNER};
use mavfleet::sim::{spawn_udp, SimConfig, SimControl, SimLink};
use tokio::sync::{mpsc, watch};

pub const GCS: Endpoint = Endpoint::new(245, COMP_MISSIONPLANNER);
const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

pub struct Fixture {
    pub link: LinkHandle,
    pub events: mpsc::UnboundedReceiver<LinkEvent>,
    pub stop: watch::Sender<bool>,
    pub controls: Vec<Arc<SimControl>>,
}

/// A ground-station `udpin` link on a free loopback port, open.
pub async fn fixture_link() -> (LinkHandle, mpsc::UnboundedReceiver<LinkEvent>) {
    let (tx, events) = mpsc::unbounded_channel();
    let link = link::spawn(
        0,
        LinkAddress::parse("udpin:127.0.0.1:0").unwrap(),
        Identity {
            system: GCS.system,
            component: GCS.component,
            heartbeat: Some(Duration::from_millis(200)),
        },
        tx,
    );
    let mut events = events;
    assert!(matches!(
        events.recv().await,
        Some(LinkEvent::Opened { link: 0 })
    ));
    (link, events)
}

/// A ground-station link and simulated vehicles `systems` sending to it, all heard.
pub async fn fixture(systems: &[u8], loss: f64, seed: u64, ardupilot: bool) -> Fixture {
    let (link, mut events) = fixture_link().await;
    let addr = link.local_addr().unwrap();
    let (stop, stop_rx) = watch::channel(false);
    let mut controls = Vec::new();
    for &sys in systems {
        let mut cfg = SimConfig::new(sys, HOME);
        if ardupilot {
            cfg.flavour = mavfleet::sim::Flavour::ArduPilot;
        }
        cfg.speedup = 20.0;
        let control = Arc::new(SimControl::default());
        controls.push(control.clone());
        let state = Arc::new(std::sync::Mutex::new(None));
        tokio::spawn(spawn_udp(
            cfg,
            SimLink {
                connect: addr,
                loss,
                seed,
                bind_port: None,
            },
            control,
            state,
            stop_rx.clone(),
        ));
    }
    for &sys in systems {
        wait_for_system(&mut events, sys)
            .await
            .expect("vehicle heard");
    }
    Fixture {
        link,
        events,
        stop,
        controls,
    }
}

fn mission(n: u16) -> Vec<MissionItem> {
    (0..n)
        .map(|i| {
            MissionItem::global(
                i,
                CMD_NAV_WAYPOINT,
                -353_632_000 + 100 * i32::from(i),
                1_491_652_000 - 37 * i32::from(i),
                20.0 + f32::from(i),
            )
        })
        .collect()
}

const FAST: RetryConfig = RetryConfig {
    step_timeout: Duration::from_millis(60),
    retries: 6,
};

async fn upload_download(
    f: &mut Fixture,
    sys: u8,
    kind: MissionKind,
    items: Vec<MissionItem>,
) -> (Result<Outcome, String>, Option<Vec<MissionItem>>, Duration) {
    let target = Endpoint::new(sys, COMP_AUTOPILOT);
    let started = Instant::now();
    let mut up = Upload::new(GCS, target, kind, items, FAST, started);
    let up_result = run_transfer(&mut up, &f.link, sys, &mut f.events)
        .await
        .map_err(|e| e.to_string());
    let mut down = Download::new(GCS, target, kind, FAST, Instant::now());
    let down_result = run_transfer(&mut down, &f.link, sys, &mut f.events).await;
    let items = match down_result {
        Ok(Outcome::Items(v)) => Some(v),
        _ => None,
    };
    (up_result, items, started.elapsed())
}

#[tokio::test]
async fn transfers_survive_five_percent_loss_exactly() {
    let mut f = fixture(&[11], 0.05, 5, false).await;
    for round in 0..3 {
        let items = mission(50);
        let (up, down, took) =
            upload_download(&mut f, 11, MissionKind::Mission, items.clone()).await;
        assert!(up.is_ok(), "round {round}: {up:?}");
        assert_eq!(
            down.as_deref(),
            Some(&items[..]),
            "round {round}: exact round trip"
        );
        assert!(took <= FAST.bound(51) * 2, "{took:?}");
    }
    let fence = fence_items(&[
        FenceRegion::Polygon {
            vertices: vec![(1, 2), (3, 4), (5, 6)],
            inclusion: false,
        },
        FenceRegion::Polygon {
            vertices: vec![(10, 20), (30, 40), (50, 60), (70, 80)],
            inclusion: false,
        },
    ]);
    let (up, down, _) = upload_download(&mut f, 11, MissionKind::Fence, fence.clone()).await;
    assert!(up.is_ok(), "{up:?}");
    assert_eq!(down, Some(fence));
    assert!(
        f.controls[0]
            .dropped_in
            .load(std::sync::atomic::Ordering::Relaxed)
            > 0,
        "loss was really injected"
    );
    let _ = f.stop.send(true);
}

#[tokio::test]
async fn transfers_at_thirty_percent_loss_end_within_their_bound_and_are_exact_when_they_complete()
{
    let mut f = fixture(&[12], 0.30, 30, false).await;
    let mut completed = 0;
    for round in 0..6 {
        let items = mission(20);
        let (up, down, took) =
            upload_download(&mut f, 12, MissionKind::Mission, items.clone()).await;
        // Each transfer is bounded by (retries + 1) * (steps + 1) step timeouts.
        assert!(
            took <= FAST.bound(21) * 2 + Duration::from_secs(1),
            "round {round} took {took:?}"
        );
        if up.is_ok() {
            if let Some(d) = down {
                assert_eq!(d, items, "round {round}: a completed transfer is exact");
                completed += 1;
            }
        }
    }
    assert!(completed >= 1, "some transfers complete even at 30% loss");
    let _ = f.stop.send(true);
}

#[tokio::test]
async fn several_vehicles_on_one_udpin_port_each_get_their_own_mission() {
    let systems = [21, 22, 23, 24];
    let mut f = fixture(&systems, 0.0, 1, true).await;
    for (k, &sys) in systems.iter().enumerate() {
        let items = mission(5 + k as u16);
        // ArduPilot flavour: the first second after boot refuses uploads; retry on NO_SPACE.
        let mut accepted = false;
        for _ in 0..40 {
            let target = Endpoint::new(sys, COMP_AUTOPILOT);
            let mut up = Upload::new(
                GCS,
                target,
                MissionKind::Mission,
                items.clone(),
                FAST,
                Instant::now(),
            );
            match run_transfer(&mut up, &f.link, sys, &mut f.events).await {
                Ok(_) => {
                    accepted = true;
                    break;
                }
                Err(e) if e.denial() == Some(4) => {
                    tokio::time::sleep(Duration::from_millis(25)).await
                }
                Err(e) => panic!("vehicle {sys}: {e}"),
            }
        }
        assert!(accepted, "vehicle {sys} accepted after its boot refusal");
    }
    for (k, &sys) in systems.iter().enumerate() {
        let mut down = Download::new(
            GCS,
            Endpoint::new(sys, COMP_AUTOPILOT),
            MissionKind::Mission,
            FAST,
            Instant::now(),
        );
        let Ok(Outcome::Items(got)) = run_transfer(&mut down, &f.link, sys, &mut f.events).await
        else {
            panic!()
        };
        // Its own mission, in ArduPilot's stored form (seq 0 reads back as home).
        assert_eq!(got.len(), 5 + k);
        let family = mavfleet::mavlink::autopilot::Family::ArduPilot;
        let same = mavfleet::mavlink::readback::compare(
            family,
            MissionKind::Mission,
            &mission(5 + k as u16),
            &got,
        );
        assert_eq!(same, Ok(()), "vehicle {sys}");
    }
    let _ = f.stop.send(true);
}

#[tokio::test]
async fn malformed_frames_on_a_link_are_counted_and_skipped() {
    let mut f = fixture(&[31], 0.0, 1, false).await;
    let addr = f.link.local_addr().unwrap();
    let junk = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut bad = mavfleet::mavlink::codec::encode_v2(
        99,
        1,
        0,
        &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
    );
    let n = bad.len();
    bad[n - 2] ^= 0x55;
    junk.send_to(&bad, addr).await.unwrap();
    junk.send_to(
        &[0xFD, 3, 0, 0, 0, 99, 1, 0xEF, 0xBE, 0x0A, 1, 2, 3, 0, 0],
        addr,
    )
    .await
    .unwrap();
    junk.send_to(b"hello, not mavlink", addr).await.unwrap();
    // Then a good frame from the same sender: the link is still working.
    junk.send_to(
        &mavfleet::mavlink::codec::encode_v2(
            98,
            1,
            0,
            &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
        ),
        addr,
    )
    .await
    .unwrap();
    wait_for_system(&mut f.events, 98)
        .await
        .expect("good frame after junk");
    let s = f.link.stats();
    assert_eq!(s.bad_crc, 1, "{s:?}");
    assert_eq!(s.unknown_id, 1, "{s:?}");
    assert!(s.junk_bytes > 0);
    let _ = f.stop.send(true);
}

#[tokio::test]
async fn sim_command_line_rejects_contradictory_flavours_with_exit_2() {
    for args in [
        vec!["--ardupilot", "--px4"],
        vec!["--position-after", "3"],
        vec!["--px4", "--arm-after", "-1"],
    ] {
        let out = tokio::process::Command::new(env!("CARGO_BIN_EXE_mavfleet"))
            .args(["sim", "--system-id", "5", "--connect", "udpout:127.0.0.1:9"])
            .args(&args)
            .output()
            .await
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!out.stderr.is_empty(), "{args:?}: a message");
    }
}

#[tokio::test]
async fn sim_command_line_runs_each_vehicle_on_its_own_socket() {
    let socket = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let port = socket.local_addr().unwrap().port();
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args([
            "sim",
            "--system-id",
            "61",
            "--count",
            "3",
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--ardupilot",
            "--speedup",
            "5",
        ])
        .stdout(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut seen: std::collections::HashMap<u8, std::net::SocketAddr> =
        std::collections::HashMap::new();
    let mut buf = vec![0u8; 2048];
    let mut decoder =
        std::collections::HashMap::<std::net::SocketAddr, mavfleet::mavlink::codec::Decoder>::new();
    while seen.len() < 3 {
        let (n, from) = tokio::time::timeout(Duration::from_secs(20), socket.recv_from(&mut buf))
            .await
            .expect("heartbeats")
            .unwrap();
        let d = decoder.entry(from).or_default();
        d.push(&buf[..n]);
        while let Some(f) = d.next_frame() {
            if matches!(f.msg, mavfleet::mavlink::Msg::HEARTBEAT(_)) {
                seen.insert(f.system, from);
            }
        }
    }
    let mut ids: Vec<u8> = seen.keys().copied().collect();
    ids.sort();
    assert_eq!(ids, vec![61, 62, 63]);
    let addrs: std::collections::HashSet<_> = seen.values().collect();
    assert_eq!(addrs.len(), 3, "each vehicle sends from its own address");
    child.kill().await.ok();
}

#[tokio::test]
async fn the_ground_station_link_sends_its_heartbeat_to_every_peer() {
    let (link, mut events) = fixture_link().await;
    let addr = link.local_addr().unwrap();
    let peers = [
        tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap(),
        tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap(),
    ];
    for (k, p) in peers.iter().enumerate() {
        let hb = mavfleet::mavlink::codec::encode_v2(
            70 + k as u8,
            1,
            0,
            &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
        );
        p.send_to(&hb, addr).await.unwrap();
        wait_for_system(&mut events, 70 + k as u8).await.unwrap();
    }
    for p in &peers {
        let mut buf = vec![0u8; 512];
        let mut d = mavfleet::mavlink::codec::Decoder::new();
        let frame = loop {
            let n = tokio::time::timeout(Duration::from_secs(5), p.recv(&mut buf))
                .await
                .expect("a heartbeat")
                .unwrap();
            d.push(&buf[..n]);
            if let Some(f) = d.next_frame() {
                break f;
            }
        };
        assert_eq!((frame.system, frame.component), (GCS.system, GCS.component));
        assert!(
            matches!(frame.msg, mavfleet::mavlink::Msg::HEARTBEAT(h) if h.mavtype == mavfleet::mavlink::dialect::MavType::MAV_TYPE_GCS)
        );
    }
}

#[tokio::test]
async fn tcp_links_carry_frames_both_ways_and_a_failed_link_is_reopened() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    // tcpin: a client (a vehicle) connects and talks; replies reach it.
    let (tx, mut events) = mpsc::unbounded_channel();
    let me = Identity {
        system: GCS.system,
        component: GCS.component,
        heartbeat: None,
    };
    let server = link::spawn(0, LinkAddress::parse("tcpin:127.0.0.1:0").unwrap(), me, tx);
    assert!(matches!(
        events.recv().await,
        Some(LinkEvent::Opened { link: 0 })
    ));
    let mut client = tokio::net::TcpStream::connect(server.local_addr().unwrap())
        .await
        .unwrap();
    let hb = mavfleet::mavlink::codec::encode_v2(
        81,
        1,
        0,
        &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
    );
    // Split one frame over two writes: the stream decoder must join them.
    client.write_all(&hb[..5]).await.unwrap();
    client.write_all(&hb[5..]).await.unwrap();
    wait_for_system(&mut events, 81).await.unwrap();
    server.send(Some(81), mavfleet::mavlink::heartbeat::gcs_heartbeat());
    let mut buf = vec![0u8; 64];
    let n = client.read(&mut buf).await.unwrap();
    let mut d = mavfleet::mavlink::codec::Decoder::new();
    d.push(&buf[..n]);
    assert_eq!(d.next_frame().unwrap().system, GCS.system);

    // tcpout to a port nobody listens on: reported, then reopened once a listener exists.
    let probe = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = probe.local_addr().unwrap().port();
    drop(probe);
    let (tx, mut events) = mpsc::unbounded_channel();
    let out = link::spawn(
        1,
        LinkAddress::parse(&format!("tcpout:127.0.0.1:{port}")).unwrap(),
        me,
        tx,
    );
    match events.recv().await {
        Some(LinkEvent::Error { link: 1, .. }) => {}
        other => panic!("expected a link error, got {other:?}"),
    }
    // (The listener appears after the failure; the link retries after REOPEN_AFTER.)
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", port))
        .await
        .unwrap();
    let (mut vehicle, _) = tokio::time::timeout(Duration::from_secs(10), listener.accept())
        .await
        .expect("reconnects")
        .unwrap();
    vehicle
        .write_all(&mavfleet::mavlink::codec::encode_v2(
            82,
            1,
            0,
            &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
        ))
        .await
        .unwrap();
    wait_for_system(&mut events, 82).await.unwrap();
    drop(out);
}

/// A serial link through a pseudo-terminal pair: the link opens the pty's device path with
/// tokio-serial; the test plays the vehicle on the other end.
#[tokio::test]
async fn serial_link_reads_and_writes_frames_through_a_pty() {
    use std::io::{Read, Write};
    use std::os::fd::FromRawFd;
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty writes two fds into the pointers we pass; the name buffer is unused.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(rc, 0, "openpty");
    // SAFETY: ptsname returns a pointer to a static NUL-terminated buffer for a valid master fd.
    let path = unsafe { std::ffi::CStr::from_ptr(libc::ptsname(master)) }
        .to_string_lossy()
        .into_owned();
    // SAFETY: `master` is a valid, owned fd from openpty; File takes ownership.
    let mut vehicle = unsafe { std::fs::File::from_raw_fd(master) };
    let (tx, mut events) = mpsc::unbounded_channel();
    let me = Identity {
        system: GCS.system,
        component: GCS.component,
        heartbeat: None,
    };
    let serial = link::spawn(
        2,
        LinkAddress::parse(&format!("serial:{path}:57600")).unwrap(),
        me,
        tx,
    );
    match tokio::time::timeout(Duration::from_secs(10), events.recv())
        .await
        .unwrap()
    {
        Some(LinkEvent::Opened { link: 2 }) => {}
        other => panic!("serial link did not open: {other:?}"),
    }
    let hb = mavfleet::mavlink::codec::encode_v2(
        91,
        1,
        0,
        &mavfleet::mavlink::heartbeat::gcs_heartbeat(),
    );
    vehicle.write_all(&hb).unwrap();
    tokio::time::timeout(Duration::from_secs(10), wait_for_system(&mut events, 91))
        .await
        .expect("frame over serial")
        .unwrap();
    serial.send(Some(91), mavfleet::mavlink::heartbeat::gcs_heartbeat());
    let got = tokio::task::spawn_blocking(move || {
        let mut d = mavfleet::mavlink::codec::Decoder::new();
        let mut buf = [0u8; 256];
        loop {
            let n = vehicle.read(&mut buf).unwrap();
            d.push(&buf[..n]);
            if let Some(f) = d.next_frame() {
                return f;
            }
        }
    });
    let frame = tokio::time::timeout(Duration::from_secs(10), got)
        .await
        .expect("reply over serial")
        .unwrap();
    assert_eq!(frame.system, GCS.system);
    // SAFETY: closing the slave fd we own (the link opened its own handle by path).
    unsafe { libc::close(slave) };
}

/// A simulated vehicle that goes silent is declared lost by the fleet monitor after its
/// timeout, and returns when it speaks again.
#[tokio::test]
async fn a_silent_vehicle_is_lost_and_comes_back() {
    use mavfleet::mavlink::fleet::{FleetEvent, FleetMonitor, VehicleKey};
    let mut f = fixture(&[101], 0.0, 1, false).await;
    let key = VehicleKey::any_link(101);
    let lost_after = Duration::from_millis(600);
    let mut fleet = FleetMonitor::new(lost_after);
    let mut saw = Vec::new();
    let started = Instant::now();
    while saw.len() < 3 && started.elapsed() < Duration::from_secs(20) {
        let deadline = fleet.poll_timeout().map(tokio::time::Instant::from_std);
        tokio::select! {
            ev = f.events.recv() => {
                if let Some(LinkEvent::Frame { link, frame }) = ev {
                    let from = VehicleKey::any_link(frame.system);
                    if let Some(e) = fleet.on_frame(from, link, frame.component, &frame.msg, Instant::now()) {
                        saw.push(e.clone());
                        if e == (FleetEvent::Discovered { key, link: 0 }) {
                            f.controls[0].silent.store(true, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                }
            }
            _ = async { match deadline { Some(d) => tokio::time::sleep_until(d).await, None => std::future::pending().await } } => {
                for e in fleet.check(Instant::now()) {
                    saw.push(e.clone());
                    f.controls[0].silent.store(false, std::sync::atomic::Ordering::Relaxed);
                }
            }
        }
    }
    assert_eq!(
        saw,
        vec![
            FleetEvent::Discovered { key, link: 0 },
            FleetEvent::Lost { key },
            FleetEvent::Returned { key }
        ]
    );
    let _ = f.stop.send(true);
}

/// A link is its owner's: once the last handle is dropped the link task ends (and with it its
/// heartbeat and its copy of the tap), even while a peer keeps talking and the event receiver
/// is alive. It used to live on — its own task and heartbeat held senders of its queue — and
/// kept logging the ground station's heartbeats after a bridge run had ended.
#[tokio::test]
async fn a_link_ends_with_its_last_handle_and_closes_its_tap() {
    let (tap, mut raw) = mpsc::unbounded_channel();
    let (tx, mut events) = mpsc::unbounded_channel();
    let gcs = link::spawn_tapped(
        0,
        LinkAddress::parse("udpin:127.0.0.1:0").unwrap(),
        Identity {
            system: GCS.system,
            component: GCS.component,
            heartbeat: Some(Duration::from_millis(50)),
        },
        tx,
        Some(tap),
    );
    assert!(matches!(
        events.recv().await,
        Some(LinkEvent::Opened { link: 0 })
    ));
    let (peer_tx, _peer_events) = mpsc::unbounded_channel();
    let _peer = link::spawn(
        1,
        LinkAddress::UdpOut(gcs.local_addr().unwrap().into()),
        Identity {
            system: 1,
            component: 1,
            heartbeat: Some(Duration::from_millis(50)),
        },
        peer_tx,
    );
    // The peer is heard, and the link's own heartbeat goes out to it (source 1: sent).
    let step = Duration::from_secs(30);
    loop {
        let chunk = tokio::time::timeout(step, raw.recv())
            .await
            .unwrap()
            .unwrap();
        if chunk.source == 1 {
            break;
        }
    }
    drop(gcs);
    // What was queued drains, then the tap closes: the link task has ended.
    while tokio::time::timeout(step, raw.recv())
        .await
        .expect("the link ends once its handle is dropped")
        .is_some()
    {}
    drop(events);
}
