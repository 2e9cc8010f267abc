//! The bridge's I/O edge: opens the configured links, feeds every frame and deadline to the
//! sans-IO [`Bridge`], sends each outbound message on the link the core addressed it to, and
//! hands every event to the caller (the CLI writes them as JSON lines). With a journal
//! ([`run_journaled`]) every decision the core queues in a step is appended and committed
//! before any frame of that step is sent: what the fleet is told is always in the journal.

use std::future::Future;
use std::net::SocketAddr;

use tokio::sync::{mpsc, oneshot, watch};

use super::core::{Action, Bridge, FleetView, ResumeError};
use super::events::{Event, EventKind};
use super::journal::{JournalRecord, JournalSink, MemoryJournal, Recovered};
use crate::fleet::FleetConfig;
use crate::link::{self, Identity, LinkEvent, LinkHandle, LinkOptions, RawTap};
use crate::mavlink::heartbeat::GCS_HEARTBEAT_PERIOD;

/// What a finished run leaves behind.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// (target, vehicle, seconds after start).
    pub visited: Vec<(String, String, f64)>,
    pub all_visited: bool,
}

/// Optional outputs of a run that never slow it down: a copy of every byte on the links (the
/// telemetry log) and the bridge's picture (the live map), published at most every
/// `view_every` on a watch channel that keeps only the newest.
#[derive(Debug, Default)]
pub struct Taps {
    pub raw: Option<RawTap>,
    pub view: Option<watch::Sender<FleetView>>,
    /// Default 0: after every step.
    pub view_every: std::time::Duration,
}

/// How a journalled run begins.
#[derive(Debug)]
pub enum Start {
    /// A new run: the journal is empty.
    Fresh,
    /// Continue the run the journal describes, `elapsed` after it began.
    Resume {
        /// Boxed: far larger than `Fresh`.
        recovered: Box<Recovered>,
        elapsed: std::time::Duration,
    },
}

/// Why a journalled run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot resume: {0}")]
    Resume(#[from] ResumeError),
    /// The journal refused a write: the bridge stops rather than act on what it cannot record.
    #[error("writing the journal: {source}")]
    Journal {
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Runs the bridge until `shutdown` resolves or, with `until_done`, every target is visited.
/// `ready` receives the links' local addresses once they are open (for tests binding port 0).
pub async fn run(
    config: FleetConfig,
    on_event: impl FnMut(&Event),
    shutdown: impl Future<Output = ()>,
    until_done: bool,
    ready: Option<oneshot::Sender<Vec<SocketAddr>>>,
) -> RunSummary {
    run_with(
        config,
        on_event,
        shutdown,
        until_done,
        ready,
        Taps::default(),
    )
    .await
}

/// [`run`] with taps.
pub async fn run_with(
    config: FleetConfig,
    on_event: impl FnMut(&Event),
    shutdown: impl Future<Output = ()>,
    until_done: bool,
    ready: Option<oneshot::Sender<Vec<SocketAddr>>>,
    taps: Taps,
) -> RunSummary {
    let io = RunIo {
        shutdown,
        until_done,
        ready,
        taps,
    };
    match run_inner(
        config,
        Start::Fresh,
        None::<&mut MemoryJournal>,
        on_event,
        io,
    )
    .await
    {
        Ok(summary) => summary,
        // Without a journal nothing is resumed and nothing is written.
        Err(_) => RunSummary {
            visited: Vec::new(),
            all_visited: false,
        },
    }
}

/// [`run_with`] with a journal: every step's records are committed through `journal` before
/// that step's frames go out; `start` says whether the journal's run is continued.
#[allow(clippy::too_many_arguments)]
pub async fn run_journaled<J: JournalSink>(
    config: FleetConfig,
    start: Start,
    journal: &mut J,
    on_event: impl FnMut(&Event),
    shutdown: impl Future<Output = ()>,
    until_done: bool,
    ready: Option<oneshot::Sender<Vec<SocketAddr>>>,
    taps: Taps,
) -> Result<RunSummary, RunError> {
    let io = RunIo {
        shutdown,
        until_done,
        ready,
        taps,
    };
    run_inner(config, start, Some(journal), on_event, io).await
}

/// The runner's edges other than the journal and the event sink.
struct RunIo<S> {
    shutdown: S,
    until_done: bool,
    ready: Option<oneshot::Sender<Vec<SocketAddr>>>,
    taps: Taps,
}

async fn run_inner<J: JournalSink>(
    config: FleetConfig,
    start: Start,
    mut journal: Option<&mut J>,
    mut on_event: impl FnMut(&Event),
    io: RunIo<impl Future<Output = ()>>,
) -> Result<RunSummary, RunError> {
    let RunIo {
        shutdown,
        until_done,
        ready,
        taps,
    } = io;
    let links_to_open = config.bridge.links.clone();
    // A vehicle heard from a new address is taken there only once its old one has been silent
    // as long as it takes to call it lost.
    let relearn_after_s = config.bridge.heartbeat_timeout_s;
    let mut stats_tick = tokio::time::interval(std::time::Duration::from_secs_f64(
        config.bridge.link_stats_s,
    ));
    stats_tick.tick().await;
    let now = tokio::time::Instant::now().into_std();
    let mut bridge = match start {
        Start::Fresh => Bridge::new(config, now),
        Start::Resume { recovered, elapsed } => Bridge::resume(config, *recovered, elapsed, now)?,
    };
    if journal.is_some() {
        bridge.enable_journal();
    }
    let mut failure = None;
    let me = bridge.identity();
    let (tx, mut events) = mpsc::unbounded_channel();
    let identity = Identity {
        system: me.system,
        component: me.component,
        heartbeat: Some(GCS_HEARTBEAT_PERIOD),
    };
    let links: Vec<LinkHandle> = links_to_open
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let options = LinkOptions {
                relearn_after: std::time::Duration::from_secs_f64(relearn_after_s),
                signing: l.signing.clone(),
                tap: taps.raw.clone(),
            };
            link::spawn_with(i, l.address.clone(), identity, options, tx.clone())
        })
        .collect();
    drop(tx);
    let mut ready = ready;
    // Plans are solved on the blocking pool, so frames and deadlines keep being handled.
    let (plans_tx, mut plans) = mpsc::unbounded_channel();
    let started = tokio::time::Instant::now();
    let mut opened = vec![false; links.len()];
    let mut last_view: Option<tokio::time::Instant> = None;
    tokio::pin!(shutdown);
    loop {
        let deadline = bridge.poll_timeout().map(tokio::time::Instant::from_std);
        tokio::select! {
            // Frames first: after a long synchronous step (a replan) the queue holds the
            // heartbeats that arrived meanwhile, and they must count before any timeout does.
            biased;
            _ = &mut shutdown => break,
            ev = events.recv() => match ev {
                Some(LinkEvent::Frame { link, frame }) => {
                    bridge.handle_frame(frame.system, frame.component, link, &frame.msg, tokio::time::Instant::now().into_std());
                }
                Some(LinkEvent::Suspect { link, frame, from, known }) => {
                    let now = tokio::time::Instant::now().into_std();
                    bridge.handle_suspect_frame(frame.system, frame.component, link, &frame.msg, (&from, &known), now);
                }
                Some(LinkEvent::Opened { link }) => {
                    opened[link] = true;
                    if opened.iter().all(|o| *o) {
                        if let Some(r) = ready.take() {
                            let _ = r.send(links.iter().filter_map(|l| l.local_addr()).collect());
                        }
                    }
                }
                Some(LinkEvent::Error { link, error }) => {
                    // The link task reopens itself; the fleet goes on on the other links.
                    let t = started.elapsed().as_secs_f64();
                    on_event(&Event { t, kind: EventKind::LinkError { link, error } });
                }
                None => break,
            },
            Some(outcome) = plans.recv() => {
                bridge.on_plan_result(outcome, tokio::time::Instant::now().into_std());
            }
            _ = stats_tick.tick() => {
                emit_link_stats(&links, started, &mut on_event);
            }
            _ = sleep_until(deadline) => {
                bridge.handle_timeout(tokio::time::Instant::now().into_std());
            }
        }
        // Records before frames: the decisions of this step are durable before anyone hears
        // of them. A journal that cannot write stops the bridge before it acts.
        if let Some(j) = journal.as_deref_mut() {
            if let Err(e) = commit(&mut bridge, j) {
                failure = Some(e);
                break;
            }
        }
        while let Some(Action::Plan(job)) = bridge.poll_action() {
            let tx = plans_tx.clone();
            tokio::task::spawn_blocking(move || {
                // The bridge may have stopped meanwhile; then nobody needs the plan.
                let _ = tx.send(job.solve());
            });
        }
        // The core addresses every frame to a link (a copy per link for a vehicle not heard
        // yet); the link routes it to its system's peer.
        while let Some((to, msg)) = bridge.poll_transmit() {
            if let Some(l) = links.get(to.link) {
                l.send(Some(to.system), msg);
            }
        }
        while let Some(e) = bridge.poll_event() {
            on_event(&e);
        }
        if let Some(view) = &taps.view {
            let now = tokio::time::Instant::now();
            if last_view.is_none_or(|l| now - l >= taps.view_every) {
                last_view = Some(now);
                // Nobody watching is fine: the picture is only for whoever looks.
                let _ = view.send(bridge.view(started.elapsed().as_secs_f64()));
            }
        }
        // Queued messages still go out: a link drains its queue before it sees the close.
        if until_done && bridge.is_done() {
            break;
        }
    }
    emit_link_stats(&links, started, &mut on_event);
    if let Some(source) = failure {
        return Err(RunError::Journal { source });
    }
    // The final picture, whatever the throttle skipped.
    if let Some(view) = &taps.view {
        let _ = view.send(bridge.view(started.elapsed().as_secs_f64()));
    }
    Ok(RunSummary {
        visited: bridge.visited(),
        all_visited: bridge.is_done(),
    })
}

/// Appends every pending record of the bridge in one commit.
fn commit<J: JournalSink>(
    bridge: &mut Bridge,
    journal: &mut J,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let records: Vec<JournalRecord> = std::iter::from_fn(|| bridge.poll_record()).collect();
    if records.is_empty() {
        return Ok(());
    }
    journal.append(&records).map_err(Into::into)
}

fn emit_link_stats(
    links: &[LinkHandle],
    started: tokio::time::Instant,
    on_event: &mut impl FnMut(&Event),
) {
    let t = started.elapsed().as_secs_f64();
    for (link, l) in links.iter().enumerate() {
        let (d, s) = (l.stats(), l.signing_stats());
        let kind = EventKind::LinkStats {
            link,
            frames: d.frames,
            bad_crc: d.bad_crc,
            signed_ok: s.signed_ok,
            unsigned_accepted: s.unsigned_accepted,
            unsigned_dropped: s.unsigned_dropped,
            bad_signature: s.bad_signature,
            replayed: s.replayed,
        };
        on_event(&Event { t, kind });
    }
}

async fn sleep_until(t: Option<tokio::time::Instant>) {
    match t {
        Some(t) => tokio::time::sleep_until(t).await,
        None => std::future::pending().await,
    }
}
