//! A UDP relay that copies every datagram to a raw tap: `mavfleet sim --tlog` puts it between
//! its vehicles and the ground station, so the log holds exactly the bytes on the wire without
//! the simulator knowing. Each vehicle gets its own upstream socket, so the ground station
//! still sees one address per vehicle and replies reach the right one.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

use tokio::net::UdpSocket;

use super::{RawChunk, RawTap};

/// Binds the relay on loopback and returns the address the vehicles send to; datagrams go on
/// to `upstream`, answers come back to the vehicle they are for. Runs until the process ends.
pub async fn udp_relay(upstream: SocketAddr, tap: RawTap) -> std::io::Result<SocketAddr> {
    udp_relay_from(upstream, tap, 0).await
}

/// [`udp_relay`] as relay number `relay` of several sharing one tap: its sources (`RawChunk`)
/// are numbered apart from the others' (from `relay << 32`).
pub async fn udp_relay_from(
    upstream: SocketAddr,
    tap: RawTap,
    relay: u64,
) -> std::io::Result<SocketAddr> {
    let first_source = relay << 32;
    let local = Arc::new(UdpSocket::bind(("127.0.0.1", 0)).await?);
    let addr = local.local_addr()?;
    tokio::spawn(async move {
        let mut buf = vec![0u8; 65_536];
        let mut peers: HashMap<SocketAddr, (u64, Arc<UdpSocket>)> = HashMap::new();
        loop {
            let Ok((n, from)) = local.recv_from(&mut buf).await else {
                continue;
            };
            if !peers.contains_key(&from) {
                let Ok(up) = open_upstream(upstream).await else {
                    continue;
                };
                let source = first_source + 2 * peers.len() as u64;
                tokio::spawn(answers(
                    up.clone(),
                    local.clone(),
                    from,
                    tap.clone(),
                    source + 1,
                ));
                peers.insert(from, (source, up));
            }
            let (source, up) = &peers[&from];
            copy(&tap, *source, &buf[..n]);
            // Nobody listening upstream yet (ICMP refused) is not the relay's failure.
            let _ = up.send(&buf[..n]).await;
        }
    });
    Ok(addr)
}

async fn open_upstream(upstream: SocketAddr) -> std::io::Result<Arc<UdpSocket>> {
    let bind: SocketAddr = if upstream.is_ipv4() {
        ([0, 0, 0, 0], 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let up = UdpSocket::bind(bind).await?;
    up.connect(upstream).await?;
    Ok(Arc::new(up))
}

/// What the ground station sends to one vehicle's upstream socket goes back to that vehicle.
async fn answers(
    up: Arc<UdpSocket>,
    local: Arc<UdpSocket>,
    to: SocketAddr,
    tap: RawTap,
    source: u64,
) {
    let mut buf = vec![0u8; 65_536];
    loop {
        match up.recv(&mut buf).await {
            Ok(n) => {
                copy(&tap, source, &buf[..n]);
                let _ = local.send_to(&buf[..n], to).await;
            }
            // Refused sends surface here on Linux: the ground station is not up yet.
            Err(_) => tokio::time::sleep(std::time::Duration::from_millis(10)).await,
        }
    }
}

fn copy(tap: &RawTap, source: u64, bytes: &[u8]) {
    let _ = tap.send(RawChunk {
        at: std::time::SystemTime::now(),
        source,
        bytes: bytes.to_vec(),
    });
}
