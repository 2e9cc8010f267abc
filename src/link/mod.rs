//! Transports: the only library code that touches sockets. One tokio task per link reads
//! bytes, decodes frames with the sans-IO codec, reports them with the link they came from, and
//! writes outbound messages. `udpin` owns its socket and keeps a system-id -> address map, so a
//! reply to a vehicle goes to that vehicle's address, never to whoever spoke last; `tcpin`
//! keeps one connection per client. A link that fails is reported and reopened after a pause.
//!
//! Owns the sockets, the serial ports and their tasks, each link's peer table and its raw tap.
//! May not touch the bridge, the planner, the simulator or the file formats: it names only
//! `crate::mavlink` (the codec, signing, the heartbeat and, for `session`, the transfer
//! engines); what the frames mean is the caller's.

mod address;
pub(crate) mod peers;
pub mod relay;
pub mod session;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{mpsc, Mutex};

pub use address::{AddressError, HostPort, LinkAddress};

use crate::mavlink::codec::{encode_v2, DecodeStats, Decoder, Frame};
use crate::mavlink::heartbeat::HeartbeatEmitter;
use crate::mavlink::signing::{
    timestamp_from_unix_micros, SignatureCheck, Signer, SigningKey, Verifier,
};
use crate::mavlink::Msg;
use peers::{PeerTable, Verdict};

/// Pause before a failed link is reopened.
pub const REOPEN_AFTER: Duration = Duration::from_secs(1);

/// What a link reports.
// Frames are the common case and move through a channel once; boxing them would allocate each.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum LinkEvent {
    /// The link is open (bound, connected or the port opened); sent again after each reopen.
    Opened {
        link: usize,
    },
    Frame {
        link: usize,
        frame: Frame,
    },
    /// A frame claiming a system that this link hears from another peer, which is still
    /// speaking (a system keeps its first peer until that one has been silent for
    /// [`LinkOptions::relearn_after`]): perhaps a spoofer. Replies keep going to the known peer.
    Suspect {
        link: usize,
        frame: Frame,
        /// The peer the frame came from, and the system's known peer (addresses or TCP clients).
        from: String,
        known: String,
    },
    /// The link failed; it is reopened after [`REOPEN_AFTER`].
    Error {
        link: usize,
        error: String,
    },
}

/// A chunk of bytes a link received or sent, for a telemetry log (`io::tlog`).
#[derive(Debug, Clone)]
pub struct RawChunk {
    pub at: std::time::SystemTime,
    /// Who produced the bytes: `2 * link` for what it received, `2 * link + 1` for what it
    /// sent (a recorder keeps an incomplete frame per source until the rest arrives).
    pub source: u64,
    pub bytes: Vec<u8>,
}

/// Where a link copies every byte it receives and sends (never awaited: a slow log cannot
/// hold the link up).
pub type RawTap = mpsc::UnboundedSender<RawChunk>;

/// A message to send: to one system (`Some(sysid)`) or to every peer of the link (`None`).
#[derive(Debug, Clone)]
pub struct Outbound {
    pub target_system: Option<u8>,
    pub msg: Msg,
}

/// Sender identity stamped on every outbound frame, and the ground-station heartbeat the link
/// broadcasts to all its peers (`None`: no heartbeat, e.g. for a vehicle-side link).
#[derive(Debug, Clone, Copy)]
pub struct Identity {
    pub system: u8,
    pub component: u8,
    pub heartbeat: Option<Duration>,
}

/// How a link judges its peers.
#[derive(Debug, Clone)]
pub struct LinkOptions {
    /// A system heard from a new peer is re-learned there only after its known peer has been
    /// silent this long (the bridge uses its `heartbeat_timeout_s`).
    pub relearn_after: Duration,
    /// MAVLink 2 signing of this link, if any.
    pub signing: Option<LinkSigning>,
    /// Copies every byte received and sent (for the tlog), if given.
    pub tap: Option<RawTap>,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            relearn_after: Duration::from_secs(3),
            signing: None,
            tap: None,
        }
    }
}

/// A signed link: every outbound frame is signed (link id = the link's index); inbound frames
/// with a bad signature or a replayed timestamp are dropped, unsigned ones too when `required`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSigning {
    pub key: SigningKey,
    pub required: bool,
}

/// What a signed link accepted and dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SigningStats {
    pub signed_ok: u64,
    pub unsigned_accepted: u64,
    pub unsigned_dropped: u64,
    pub bad_signature: u64,
    pub replayed: u64,
}

/// The current time in MAVLink signing units (the links, and the simulated vehicles' link, are
/// the edges that read the clock).
pub fn signing_now() -> u64 {
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros());
    timestamp_from_unix_micros(us)
}

/// A running link: send with `send`, inspect decoder counters with `stats`. The link ends
/// when its last handle is dropped (its task and heartbeat hold no sender of their own).
#[derive(Clone)]
pub struct LinkHandle {
    tx: mpsc::UnboundedSender<Outbound>,
    shared: Shared,
}

/// What the link task reports to its handles.
#[derive(Clone, Default)]
struct Shared {
    stats: Arc<std::sync::Mutex<DecodeStats>>,
    signing: Arc<std::sync::Mutex<SigningStats>>,
    local: Arc<std::sync::Mutex<Option<SocketAddr>>>,
}

impl LinkHandle {
    /// Queues a message; false when the link task has ended.
    pub fn send(&self, target_system: Option<u8>, msg: Msg) -> bool {
        self.tx.send(Outbound { target_system, msg }).is_ok()
    }

    pub fn stats(&self) -> DecodeStats {
        self.shared.stats.lock().map(|s| *s).unwrap_or_default()
    }

    pub fn signing_stats(&self) -> SigningStats {
        self.shared.signing.lock().map(|s| *s).unwrap_or_default()
    }

    /// The bound local address (useful with port 0), once open.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.shared.local.lock().ok().and_then(|a| *a)
    }
}

/// [`spawn`], copying every byte received and sent to `tap` when given.
pub fn spawn_tapped(
    id: usize,
    address: LinkAddress,
    me: Identity,
    events: mpsc::UnboundedSender<LinkEvent>,
    tap: Option<RawTap>,
) -> LinkHandle {
    let options = LinkOptions {
        tap,
        ..LinkOptions::default()
    };
    spawn_with(id, address, me, options, events)
}

/// Starts the task of link `id` at `address` with default options; frames and errors go to
/// `events`.
pub fn spawn(
    id: usize,
    address: LinkAddress,
    me: Identity,
    events: mpsc::UnboundedSender<LinkEvent>,
) -> LinkHandle {
    spawn_with(id, address, me, LinkOptions::default(), events)
}

/// Starts the task of link `id` at `address`; frames and errors go to `events`.
pub fn spawn_with(
    id: usize,
    address: LinkAddress,
    me: Identity,
    options: LinkOptions,
    events: mpsc::UnboundedSender<LinkEvent>,
) -> LinkHandle {
    let (tx, rx) = mpsc::unbounded_channel();
    let handle = LinkHandle {
        tx,
        shared: Shared::default(),
    };
    if let Some(period) = me.heartbeat {
        // Fed through the link's own queue, by a weak sender: the heartbeat neither keeps the
        // link alive once its owner dropped every handle nor outlives it.
        let weak = handle.tx.downgrade();
        tokio::spawn(async move {
            let mut emitter = HeartbeatEmitter::new(period, tokio::time::Instant::now().into_std());
            loop {
                tokio::time::sleep_until(tokio::time::Instant::from_std(emitter.poll_timeout()))
                    .await;
                if let Some(msg) = emitter.poll(tokio::time::Instant::now().into_std()) {
                    let Some(tx) = weak.upgrade() else { return };
                    if tx
                        .send(Outbound {
                            target_system: None,
                            msg,
                        })
                        .is_err()
                    {
                        return;
                    }
                }
            }
        });
    }
    let h = handle.shared.clone();
    tokio::spawn(async move {
        let rx = Arc::new(Mutex::new(rx));
        loop {
            let result = run_once(id, &address, me, &options, &events, &rx, &h).await;
            let error = match result {
                // The owner dropped its handle: nothing more to do.
                Ok(()) => return,
                Err(e) => e.to_string(),
            };
            if events.send(LinkEvent::Error { link: id, error }).is_err() {
                return;
            }
            tokio::time::sleep(REOPEN_AFTER).await;
        }
    });
    handle
}

type Rx = Arc<Mutex<mpsc::UnboundedReceiver<Outbound>>>;

struct Ctx<'a> {
    id: usize,
    me: Identity,
    options: &'a LinkOptions,
    signer: Option<Signer>,
    verifier: Option<Verifier>,
    events: &'a mpsc::UnboundedSender<LinkEvent>,
    handle: &'a Shared,
    seq: u8,
    tap: Option<RawTap>,
}

impl Ctx<'_> {
    fn encode(&mut self, msg: &Msg) -> Vec<u8> {
        let mut bytes = encode_v2(self.me.system, self.me.component, self.seq, msg);
        self.seq = self.seq.wrapping_add(1);
        if let Some(s) = self.signer.as_mut() {
            s.sign(&mut bytes, signing_now());
        }
        self.copy_to_tap(1, &bytes);
        bytes
    }

    /// Whether a frame passes the link's signing policy (counted either way).
    fn signature_ok(&mut self, frame: &Frame) -> bool {
        let Some(v) = self.verifier.as_mut() else {
            return true;
        };
        let check = v.check(
            frame.system,
            frame.component,
            frame.signature.as_ref(),
            signing_now(),
        );
        let required = self.options.signing.as_ref().is_some_and(|s| s.required);
        let Ok(mut st) = self.handle.signing.lock() else {
            return check == SignatureCheck::Valid;
        };
        match check {
            SignatureCheck::Valid => st.signed_ok += 1,
            SignatureCheck::Unsigned if !required => st.unsigned_accepted += 1,
            SignatureCheck::Unsigned => st.unsigned_dropped += 1,
            SignatureCheck::BadSignature => st.bad_signature += 1,
            SignatureCheck::Replayed => st.replayed += 1,
        }
        check == SignatureCheck::Valid || (check == SignatureCheck::Unsigned && !required)
    }

    /// Copies bytes to the tap, if any (`direction` 0 received, 1 sent).
    fn copy_to_tap(&self, direction: u64, bytes: &[u8]) {
        if let Some(tap) = &self.tap {
            // A closed log only stops the logging.
            let _ = tap.send(RawChunk {
                at: std::time::SystemTime::now(),
                source: 2 * self.id as u64 + direction,
                bytes: bytes.to_vec(),
            });
        }
    }

    /// Decodes what arrived from `peer`, judging each frame's claimed system against the
    /// link's peer table. Err when nobody listens.
    fn deliver<K: Copy + Eq + std::fmt::Debug>(
        &mut self,
        decoder: &mut Decoder,
        bytes: &[u8],
        peers: &mut PeerTable<K>,
        peer: K,
    ) -> Result<(), ()> {
        let before = decoder.stats();
        self.copy_to_tap(0, bytes);
        decoder.push(bytes);
        while let Some(frame) = decoder.next_frame() {
            // A frame the signing policy drops is not heard at all: it teaches no route.
            if !self.signature_ok(&frame) {
                continue;
            }
            let now = tokio::time::Instant::now().into_std();
            let event = match peers.on_frame(frame.system, peer, now) {
                Verdict::Suspect { known } => LinkEvent::Suspect {
                    link: self.id,
                    frame,
                    from: format!("{peer:?}"),
                    known: format!("{known:?}"),
                },
                _ => LinkEvent::Frame {
                    link: self.id,
                    frame,
                },
            };
            self.events.send(event).map_err(|_| ())?;
        }
        // A link may run one decoder per peer; the handle shows the link's total.
        if let Ok(mut s) = self.handle.stats.lock() {
            s.add_progress(before, decoder.stats());
        }
        Ok(())
    }
}

async fn run_once(
    id: usize,
    address: &LinkAddress,
    me: Identity,
    options: &LinkOptions,
    events: &mpsc::UnboundedSender<LinkEvent>,
    rx: &Rx,
    handle: &Shared,
) -> std::io::Result<()> {
    let mut ctx = Ctx {
        id,
        me,
        options,
        signer: options
            .signing
            .as_ref()
            .map(|s| Signer::new(s.key.clone(), id as u8)),
        verifier: options
            .signing
            .as_ref()
            .map(|s| Verifier::new(s.key.clone())),
        events,
        handle,
        seq: 0,
        tap: options.tap.clone(),
    };
    let mut rx = rx.lock().await;
    match address {
        LinkAddress::UdpIn(bind) => {
            let socket = UdpSocket::bind(resolve(bind).await?).await?;
            ctx.opened(socket.local_addr().ok());
            udp_loop(&mut ctx, socket, None, &mut rx).await
        }
        LinkAddress::UdpOut(remote) => {
            let remote = &resolve(remote).await?;
            let bind: SocketAddr = if remote.is_ipv4() {
                ([0, 0, 0, 0], 0).into()
            } else {
                (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
            };
            let socket = UdpSocket::bind(bind).await?;
            ctx.opened(socket.local_addr().ok());
            udp_loop(&mut ctx, socket, Some(*remote), &mut rx).await
        }
        LinkAddress::TcpOut(remote) => {
            let stream = TcpStream::connect(resolve(remote).await?).await?;
            ctx.opened(stream.local_addr().ok());
            let (r, w) = stream.into_split();
            stream_loop(&mut ctx, r, w, &mut rx).await
        }
        LinkAddress::TcpIn(bind) => {
            let listener = TcpListener::bind(resolve(bind).await?).await?;
            ctx.opened(listener.local_addr().ok());
            tcp_server_loop(&mut ctx, listener, &mut rx).await
        }
        LinkAddress::Serial { port, baud } => {
            use tokio_serial::SerialPortBuilderExt;
            let stream = tokio_serial::new(port, *baud)
                .open_native_async()
                .map_err(std::io::Error::other)?;
            ctx.opened(None);
            let (r, w) = tokio::io::split(stream);
            stream_loop(&mut ctx, r, w, &mut rx).await
        }
    }
}

/// The socket address of a link peer: an IP literal as it is, a name looked up now (each time
/// the link opens, so a changed name is followed).
async fn resolve(hp: &HostPort) -> std::io::Result<SocketAddr> {
    if let Some(a) = hp.literal() {
        return Ok(a);
    }
    tokio::net::lookup_host((hp.host.as_str(), hp.port))
        .await?
        .next()
        .ok_or_else(|| std::io::Error::other(format!("{hp}: the name resolves to no address")))
}

impl Ctx<'_> {
    /// Records the local address and tells the owner the link is open.
    fn opened(&self, addr: Option<SocketAddr>) {
        if let Ok(mut l) = self.handle.local.lock() {
            *l = addr;
        }
        let _ = self.events.send(LinkEvent::Opened { link: self.id });
    }
}

/// UDP: one socket; `fixed` is the single remote of `udpout`, otherwise peers are learned.
async fn udp_loop(
    ctx: &mut Ctx<'_>,
    socket: UdpSocket,
    fixed: Option<SocketAddr>,
    rx: &mut mpsc::UnboundedReceiver<Outbound>,
) -> std::io::Result<()> {
    let mut buf = vec![0u8; 65_536];
    // Each datagram is framed on its own so a truncated frame never swallows the next peer's.
    let mut by_system: PeerTable<SocketAddr> = PeerTable::new(ctx.options.relearn_after);
    let mut peers: Vec<SocketAddr> = fixed.into_iter().collect();
    let mut decoders: HashMap<SocketAddr, Decoder> = HashMap::new();
    loop {
        tokio::select! {
            r = socket.recv_from(&mut buf) => {
                let (n, from) = match r {
                    Ok(x) => x,
                    // ICMP port-unreachable from an earlier send: not a failure of this link.
                    Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused || e.kind() == std::io::ErrorKind::ConnectionReset => continue,
                    Err(e) => return Err(e),
                };
                if fixed.is_some_and(|f| f != from) {
                    continue;
                }
                if !peers.contains(&from) {
                    peers.push(from);
                }
                let d = decoders.entry(from).or_default();
                if ctx.deliver(d, &buf[..n], &mut by_system, from).is_err() {
                    return Ok(());
                }
            }
            out = rx.recv() => {
                let Some(out) = out else { return Ok(()) };
                let bytes = ctx.encode(&out.msg);
                let targets: Vec<SocketAddr> = match out.target_system {
                    Some(sys) => match by_system.peer_of(sys) {
                        Some(a) => vec![a],
                        // Not heard yet: only a fixed remote can carry it.
                        None => fixed.into_iter().collect(),
                    },
                    None => peers.clone(),
                };
                for t in targets {
                    match socket.send_to(&bytes, t).await {
                        Ok(_) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                        Err(e) => return Err(e),
                    }
                }
            }
        }
    }
}

/// A byte stream (TCP client, serial port): one peer, frames may span reads.
async fn stream_loop(
    ctx: &mut Ctx<'_>,
    mut r: impl AsyncRead + Unpin,
    mut w: impl AsyncWrite + Unpin,
    rx: &mut mpsc::UnboundedReceiver<Outbound>,
) -> std::io::Result<()> {
    let mut decoder = Decoder::new();
    // One peer: nothing can claim a system from elsewhere.
    let mut one_peer = PeerTable::new(ctx.options.relearn_after);
    let mut buf = vec![0u8; 4096];
    loop {
        tokio::select! {
            n = r.read(&mut buf) => {
                let n = n?;
                if n == 0 {
                    return Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "peer closed the connection"));
                }
                if ctx.deliver(&mut decoder, &buf[..n], &mut one_peer, ()).is_err() {
                    return Ok(());
                }
            }
            out = rx.recv() => {
                let Some(out) = out else { return Ok(()) };
                let bytes = ctx.encode(&out.msg);
                w.write_all(&bytes).await?;
            }
        }
    }
}

/// TCP server: every accepted client is a peer; replies go to the client a system spoke from.
async fn tcp_server_loop(
    ctx: &mut Ctx<'_>,
    listener: TcpListener,
    rx: &mut mpsc::UnboundedReceiver<Outbound>,
) -> std::io::Result<()> {
    let (in_tx, mut in_rx) = mpsc::unbounded_channel::<(usize, Vec<u8>)>();
    let mut writers: HashMap<usize, tokio::net::tcp::OwnedWriteHalf> = HashMap::new();
    let mut decoders: HashMap<usize, Decoder> = HashMap::new();
    let mut by_system: PeerTable<usize> = PeerTable::new(ctx.options.relearn_after);
    let mut next_client = 0usize;
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                let (stream, _) = accepted?;
                let (mut r, w) = stream.into_split();
                let client = next_client;
                next_client += 1;
                writers.insert(client, w);
                let tx = in_tx.clone();
                tokio::spawn(async move {
                    let mut buf = vec![0u8; 4096];
                    loop {
                        match r.read(&mut buf).await {
                            Ok(0) | Err(_) => {
                                let _ = tx.send((client, Vec::new()));
                                return;
                            }
                            Ok(n) => {
                                if tx.send((client, buf[..n].to_vec())).is_err() {
                                    return;
                                }
                            }
                        }
                    }
                });
            }
            Some((client, bytes)) = in_rx.recv() => {
                if bytes.is_empty() {
                    // A closed client: forget it and its systems.
                    writers.remove(&client);
                    decoders.remove(&client);
                    by_system.forget_peer(client);
                    continue;
                }
                let d = decoders.entry(client).or_default();
                if ctx.deliver(d, &bytes, &mut by_system, client).is_err() {
                    return Ok(());
                }
            }
            out = rx.recv() => {
                let Some(out) = out else { return Ok(()) };
                let bytes = ctx.encode(&out.msg);
                let targets: Vec<usize> = match out.target_system {
                    Some(sys) => by_system.peer_of(sys).into_iter().collect(),
                    None => writers.keys().copied().collect(),
                };
                for t in targets {
                    if let Some(w) = writers.get_mut(&t) {
                        if w.write_all(&bytes).await.is_err() {
                            writers.remove(&t);
                        }
                    }
                }
            }
        }
    }
}
