//! The bridge command's edges in the binary: the journal it opens (`--resume`, `--fresh`),
//! the telemetry log, the live map and the QGroundControl directory it writes.

use std::path::Path;

use anyhow::Context;

use mavfleet::io::qgc;
use mavfleet::plan;
use mavfleet::scenario::Scenario;

use crate::{write, InputError};

/// VmHWM (peak resident set) from /proc/self/status, KiB; `None` where there is no procfs.
/// The journal of `[bridge] state`, opened for a new run or (with `--resume`) for the run it
/// records. Refused with exit code 2: `--resume`/`--fresh` without `[bridge] state`, `--resume`
/// without a journal, a journal that is corrupt, not a mavfleet journal, of a newer schema or of
/// another fleet, and (without `--resume` or `--fresh`) a journal whose run is unfinished. A
/// finished run's journal is emptied for the new run.
pub(crate) fn open_state(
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
                "{}: the journal holds an unfinished run ({} of {} targets visited):                  --resume continues it, --fresh discards it",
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
pub(crate) async fn write_bridge_plans(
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
    let exports = qgc::plan_exports(s, p, frame, settings);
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
