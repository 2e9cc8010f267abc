//! `mavfleet bridge` and its edges in the binary: the journal it opens (`--resume`,
//! `--fresh`), the telemetry log, the live map and the QGroundControl directory it writes.

use std::path::{Path, PathBuf};

use anyhow::Context;

use mavfleet::bridge::mission::MissionError;
use mavfleet::fleet::FleetConfig;
use mavfleet::io::qgc;
use mavfleet::io::scenario_file::{self, Source};
use mavfleet::plan;
use mavfleet::scenario::Scenario;

use crate::{write, InputError};

// The arguments of `mavfleet bridge` (a plain comment: a doc comment would replace the
// subcommand's help text).
#[derive(clap::Args)]
pub(crate) struct BridgeArgs {
    #[arg(long, value_name = "FLEET.toml")]
    config: PathBuf,
    /// Write every event as a JSON line.
    #[arg(long, value_name = "FILE")]
    events: Option<PathBuf>,
    /// Record every frame in and out as a .tlog (replaces `[bridge] tlog`).
    #[arg(long, value_name = "FILE.tlog")]
    tlog: Option<PathBuf>,
    /// Serve the live map here, e.g. 127.0.0.1:8080 (off by default).
    #[arg(long, value_name = "ADDR")]
    http: Option<std::net::SocketAddr>,
    /// Continue the run recorded in `[bridge] state` (after a crash): visited targets stay
    /// visited, vehicles flying their journalled missions are kept on them.
    #[arg(long, conflicts_with = "fresh")]
    resume: bool,
    /// Discard the journal in `[bridge] state` and start a new run.
    #[arg(long)]
    fresh: bool,
    /// Write each vehicle's mission as uploaded as a QGroundControl .plan, and fleet.json,
    /// into this directory; rewritten after every plan's uploads.
    #[arg(long, value_name = "DIR")]
    qgc: Option<PathBuf>,
}

/// `mavfleet bridge`: flies the fleet file until Ctrl-C, printing every event (and writing it
/// with `--events`), journalled when the file names a `[bridge] state`.
pub(crate) fn bridge_command(args: BridgeArgs) -> anyhow::Result<()> {
    let config = &args.config;
    let fleet: FleetConfig =
        scenario_file::place(Source::file(config)).map_err(|e| InputError(e.to_string()))?;
    let state = open_state(&fleet, config, args.resume, args.fresh)?;
    let mut log = match &args.events {
        Some(p) => {
            Some(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?)
        }
        None => None,
    };
    let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let (taps, sink) = bridge_taps(&rt, &fleet, &args)?;
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<Vec<std::net::SocketAddr>>();
    rt.spawn(async move {
        if let Ok(addrs) = ready_rx.await {
            let list: Vec<String> = addrs.iter().map(|a| a.to_string()).collect();
            println!(
                "bridge ready, links open on {}; Ctrl-C stops",
                list.join(", ")
            );
        }
    });
    let on_event = move |e: &mavfleet::bridge::events::Event| {
        if let Some(s) = &sink {
            s.push(e);
        }
        println!("{}", e);
        if let Some(f) = log.as_mut() {
            use std::io::Write;
            // A full disk must not stop the fleet: the event still went to stdout.
            let _ = writeln!(f, "{}", mavfleet::io::events::to_json_line(e));
        }
    };
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    let summary = match state {
        None => rt.block_on(mavfleet::bridge::run::run_with(
            fleet,
            on_event,
            ctrl_c,
            false,
            Some(ready_tx),
            taps,
        )),
        Some((mut journal, start)) => rt
            .block_on(mavfleet::bridge::run::run_journaled(
                fleet,
                start,
                &mut journal,
                on_event,
                ctrl_c,
                false,
                Some(ready_tx),
                taps,
            ))
            .map_err(|e| match e {
                mavfleet::bridge::run::RunError::Resume(_) => {
                    anyhow::Error::new(InputError(format!("{}: {e}", config.display())))
                }
                e => anyhow::Error::new(e),
            })?,
    };
    println!("stopped: {} targets visited", summary.visited.len());
    Ok(())
}

/// What the bridge feeds besides stdout: the telemetry log (`--tlog`, else `[bridge] tlog`),
/// the live map (`--http`, whose event sink is returned) and the `--qgc` directory's writer.
fn bridge_taps(
    rt: &tokio::runtime::Runtime,
    fleet: &mavfleet::fleet::FleetConfig,
    args: &BridgeArgs,
) -> anyhow::Result<(
    mavfleet::bridge::run::Taps,
    Option<mavfleet::live::EventSink>,
)> {
    let raw = {
        let _inside = rt.enter();
        start_tlog(
            args.tlog
                .as_ref()
                .or(fleet.bridge.tlog.as_ref())
                .map(PathBuf::as_path),
        )?
    };
    let (view, sink) = match args.http {
        Some(addr) => Some(rt.block_on(start_live(addr))?),
        None => None,
    }
    .unzip();
    // `--qgc` reads the bridge's picture too (the live map's, or one of its own).
    let view = match (&args.qgc, view) {
        (Some(_), None) => {
            Some(tokio::sync::watch::channel(mavfleet::bridge::core::FleetView::waiting()).0)
        }
        (_, view) => view,
    };
    if let (Some(dir), Some(view)) = (&args.qgc, &view) {
        let out = qgc::QgcDir::create(dir).map_err(|e| InputError(e.to_string()))?;
        rt.spawn(write_bridge_plans(out, view.subscribe()));
    }
    let taps = mavfleet::bridge::run::Taps {
        raw,
        view,
        view_every: mavfleet::bench::demo::LIVE_VIEW_EVERY,
    };
    Ok((taps, sink))
}

/// The journal of `[bridge] state`, opened for a new run or (with `--resume`) for the run it
/// records. Refused with exit code 2: `--resume`/`--fresh` without `[bridge] state`, `--resume`
/// without a journal, a journal that is corrupt, not a mavfleet journal, of a newer schema or of
/// another fleet, and (without `--resume` or `--fresh`) a journal whose run is unfinished. A
/// finished run's journal is emptied for the new run.
fn open_state(
    fleet: &mavfleet::fleet::FleetConfig,
    config: &Path,
    resume: bool,
    fresh: bool,
) -> anyhow::Result<
    Option<(
        mavfleet::io::journal::SqliteJournal,
        mavfleet::bridge::run::Start,
    )>,
> {
    use mavfleet::bridge::journal::replay;
    use mavfleet::bridge::run::Start;
    use mavfleet::io::journal::{fingerprint, SqliteJournal};
    let input = |e: mavfleet::io::journal::JournalError| InputError(e.to_string());
    let Some(path) = fleet.bridge.state.as_deref() else {
        if resume || fresh {
            let flag = if resume { "--resume" } else { "--fresh" };
            return Err(InputError(format!(
                "{flag}: {} has no [bridge] state (the journal file to resume from)",
                config.display()
            ))
            .into());
        }
        return Ok(None);
    };
    let fp = fingerprint(&fleet.doc);
    let exists = path.exists();
    if resume {
        if !exists {
            return Err(InputError(format!(
                "--resume: {}: no journal to resume from",
                path.display()
            ))
            .into());
        }
        let (journal, loaded) = SqliteJournal::open(path, &fp).map_err(input)?;
        let now_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as i64);
        let elapsed =
            std::time::Duration::from_millis((now_ms - loaded.created_unix_ms).max(0) as u64);
        let recovered = replay(&loaded.records);
        let recovered = Box::new(recovered);
        return Ok(Some((journal, Start::Resume { recovered, elapsed })));
    }
    if exists && fresh {
        for suffix in ["", "-wal", "-shm"] {
            let mut p = path.as_os_str().to_owned();
            p.push(suffix);
            match std::fs::remove_file(&p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(e).with_context(|| format!("removing {}", path.display()));
                }
                _ => {}
            }
        }
    } else if exists {
        let (mut journal, loaded) = SqliteJournal::open(path, &fp).map_err(input)?;
        let recovered = replay(&loaded.records);
        let configured: Vec<String> = fleet.doc.waypoints.iter().map(|w| w.id.clone()).collect();
        if recovered.records > 0 && recovered.unfinished(&configured) {
            return Err(InputError(format!(
                "{}: the journal holds an unfinished run ({} of {} targets visited): --resume continues it, --fresh discards it",
                path.display(),
                recovered.visited.len(),
                configured.len() + recovered.added_targets.len()
            ))
            .into());
        }
        journal.restart().map_err(input)?;
        return Ok(Some((journal, Start::Fresh)));
    }
    let journal = SqliteJournal::create(path, &fp).map_err(input)?;
    Ok(Some((journal, Start::Fresh)))
}

/// `bridge --qgc DIR`: rewrites the directory from each new picture of the bridge that holds
/// other uploaded missions (a few small files, written on the runtime: the bridge's event loop
/// runs on another worker). A failed write is reported and the bridge flies on.
async fn write_bridge_plans(
    mut out: qgc::QgcDir,
    mut view: tokio::sync::watch::Receiver<mavfleet::bridge::core::FleetView>,
) {
    while view.changed().await.is_ok() {
        let picture = view.borrow_and_update().clone();
        match out.update(&picture) {
            Ok(Some(n)) => println!(
                "qgc: {n} plans and fleet.json written to {}",
                out.dir().display()
            ),
            Ok(None) => {}
            Err(e) => eprintln!("qgc: {e}"),
        }
    }
}

/// `plan --qgc DIR`: each vehicle's `.plan` as the bridge would upload it, and `fleet.json`.
pub(crate) fn write_qgc_dir(
    dir: &Path,
    doc: &mavfleet::fleet::Document,
    s: &Scenario,
    p: &plan::Plan,
    frame: &mavfleet::geodesy::LocalFrame,
) -> anyhow::Result<()> {
    let settings = qgc::ExportSettings {
        altitude_m: doc.bridge.as_ref().map_or(30.0, |b| b.altitude_m),
        on_finish: doc
            .bridge
            .as_ref()
            .map_or(mavfleet::fleet::OnFinish::Rtl, |b| b.on_finish),
        firmware: 0,
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let exports = qgc::plan_exports(s, p, frame, settings).map_err(|(vehicle, e)| {
        let what = match e {
            MissionError::TargetOffPath { target } => {
                format!("waypoint '{}'", s.waypoints[target].id)
            }
            MissionError::EmptyPath => "its path".to_string(),
        };
        anyhow::anyhow!("vehicle '{vehicle}': no mission ({what}): {e}")
    })?;
    for (export, entry) in &exports {
        write(&dir.join(&entry.file), &qgc::vehicle_plan(export))?;
    }
    let entries: Vec<qgc::FleetEntry> = exports.into_iter().map(|(_, e)| e).collect();
    write(
        &dir.join("fleet.json"),
        &qgc::fleet_json(&entries, p.mission_time),
    )?;
    println!(
        "wrote {} plans and fleet.json to {}",
        entries.len(),
        dir.display()
    );
    Ok(())
}

/// Starts a telemetry log (exit 2 when the file cannot be created).
pub(crate) fn start_tlog(path: Option<&Path>) -> anyhow::Result<Option<mavfleet::link::RawTap>> {
    path.map(|p| mavfleet::io::tlog::start(p).map_err(|e| InputError(e.to_string()).into()))
        .transpose()
}

/// Starts the live map at `addr` and says where it is.
pub(crate) async fn start_live(
    addr: std::net::SocketAddr,
) -> anyhow::Result<(
    tokio::sync::watch::Sender<mavfleet::bridge::core::FleetView>,
    mavfleet::live::EventSink,
)> {
    let (live, view) = mavfleet::live::Live::new();
    let sink = live.sink();
    let bound = live
        .serve(addr)
        .await
        .map_err(|e| InputError(format!("--http {addr}: {e}")))?;
    println!("live map on http://{bound}/");
    Ok((view, sink))
}
