//! The bridge's journal on disk: one SQLite file (`[bridge] state`) in WAL mode with
//! `synchronous = FULL`, so a committed step survives a SIGKILL and a power cut. Table `meta`
//! holds what the file is (`format` = `mavfleet-journal`), its `schema_version`, the
//! `fingerprint` of the fleet configuration it belongs to and when it was created; table
//! `records` holds one row per [`JournalRecord`] (seq, wall-clock milliseconds, kind, the record
//! as JSON), readable with the `sqlite3` CLI. A file that is not SQLite, not a mavfleet journal,
//! corrupt, of a newer schema or of another fleet is refused with the reason, never ignored.
//!
//! Owns the file's schema, its checks and the records' JSON; only this file names `rusqlite`
//! (tidy). May not touch the bridge's decisions: it stores the `JournalRecord`s the bridge
//! queues, in order, behind `JournalSink`, and gives them back for a resume; the bridge never
//! names this file (the binary hands its runner a [`SqliteJournal`]).

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{params, Connection, ErrorCode, OpenFlags, OptionalExtension};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::bridge::journal::{JournalRecord, JournalSink, PlanRecord};
use crate::fleet::Document;
use crate::geometry::{Point, Polygon};
use crate::mavlink::items::MissionItem;
use crate::scenario::{Waypoint, Zone};

/// The schema this build writes and reads.
pub const SCHEMA_VERSION: i64 = 1;
/// `meta.format` of every mavfleet journal.
pub const FORMAT: &str = "mavfleet-journal";

/// Why a journal file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{}: cannot open the journal: {source}", path.display())]
    Open {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error("{}: not a mavfleet journal: {reason}", path.display())]
    NotAJournal { path: PathBuf, reason: NotJournal },
    #[error("{}: the journal is corrupt: {report}", path.display())]
    Corrupt { path: PathBuf, report: String },
    #[error("{}: journal schema {found} is newer than this mavfleet's ({}); use a newer mavfleet", path.display(), SCHEMA_VERSION)]
    NewerSchema { path: PathBuf, found: i64 },
    #[error("{}: the journal belongs to another fleet configuration (its vehicles' ids and \
             system ids or its targets' ids and positions differ from the fleet file's)", path.display())]
    OtherFleet { path: PathBuf },
    #[error("{}: record {seq}: {reason}", path.display())]
    BadRecord {
        path: PathBuf,
        seq: i64,
        reason: BadRecord,
    },
    #[error("{}: writing the journal: {source}", path.display())]
    Write {
        path: PathBuf,
        source: rusqlite::Error,
    },
}

/// What makes a file not a journal.
#[derive(Debug, thiserror::Error)]
pub enum NotJournal {
    #[error("not an SQLite database")]
    NotSqlite,
    #[error("it has no meta table")]
    NoMeta,
    #[error("meta.format is {0:?}, not \"mavfleet-journal\"")]
    WrongFormat(Option<String>),
    #[error("meta.{key} is missing or malformed")]
    BadMeta { key: &'static str },
}

/// What is wrong with one record.
#[derive(Debug, thiserror::Error)]
pub enum BadRecord {
    #[error("unknown kind {0:?}")]
    UnknownKind(String),
    #[error("its JSON does not decode: {0}")]
    Json(#[from] serde_json::Error),
    #[error("kind column {column:?} disagrees with its body")]
    KindMismatch { column: String },
    #[error("polygon of zone {zone} is invalid")]
    Polygon { zone: String },
}

/// What an existing journal holds.
#[derive(Debug)]
pub struct Loaded {
    pub records: Vec<JournalRecord>,
    /// When the journal's run began (its `meta.created_unix_ms`).
    pub created_unix_ms: i64,
}

/// An open journal file.
#[derive(Debug)]
pub struct SqliteJournal {
    conn: Connection,
    path: PathBuf,
}

/// The fleet configuration a journal belongs to: the vehicles' ids, system ids and the names
/// of their links (for those with one), the targets' ids and raw positions, and the
/// coordinate kind, as SHA-256 hex.
pub fn fingerprint(doc: &Document) -> String {
    let mut h = Sha256::new();
    h.update(format!("coordinates:{:?}\n", doc.coordinates));
    let links = doc.bridge.as_ref().map_or(&[][..], |b| &b.links[..]);
    for v in &doc.vehicles {
        match v.link.and_then(|l| links.get(l)?.name.as_deref()) {
            // A vehicle without a link hashes as it always did: old journals still match.
            None => h.update(format!("vehicle:{}:{:?}\n", v.id, v.system_id)),
            Some(link) => h.update(format!("vehicle:{}:{:?}:{link}\n", v.id, v.system_id)),
        }
    }
    for w in &doc.waypoints {
        h.update(format!("target:{}:{:.7}:{:.7}\n", w.id, w.pos.x, w.pos.y));
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A failed write, naming the file.
fn write_error(path: &Path) -> impl Fn(rusqlite::Error) -> JournalError + '_ {
    move |source| JournalError::Write {
        path: path.to_owned(),
        source,
    }
}

fn unix_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

impl SqliteJournal {
    /// Creates a new journal at `path` (which must not exist) for the fleet `fingerprint`.
    pub fn create(path: &Path, fingerprint: &str) -> Result<Self, JournalError> {
        let open = |source| JournalError::Open {
            path: path.to_owned(),
            source,
        };
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE;
        let conn = Connection::open_with_flags(path, flags).map_err(open)?;
        let mut j = Self {
            conn,
            path: path.to_owned(),
        };
        j.pragmas()?;
        let write = |source| JournalError::Write {
            path: path.to_owned(),
            source,
        };
        let tx = j.conn.transaction().map_err(write)?;
        tx.execute_batch(
            "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
             CREATE TABLE records (seq INTEGER PRIMARY KEY AUTOINCREMENT,
                                   unix_ms INTEGER NOT NULL, kind TEXT NOT NULL,
                                   body TEXT NOT NULL);",
        )
        .map_err(write)?;
        let created = unix_ms().to_string();
        let version = SCHEMA_VERSION.to_string();
        for (k, v) in [
            ("format", FORMAT),
            ("schema_version", version.as_str()),
            ("fingerprint", fingerprint),
            ("created_unix_ms", created.as_str()),
        ] {
            tx.execute(
                "INSERT INTO meta (key, value) VALUES (?1, ?2)",
                params![k, v],
            )
            .map_err(write)?;
        }
        tx.commit().map_err(write)?;
        Ok(j)
    }

    /// Opens the journal at `path`, checks it is a mavfleet journal of this schema (or older)
    /// and of the fleet `fingerprint`, and reads every record.
    pub fn open(path: &Path, fingerprint: &str) -> Result<(Self, Loaded), JournalError> {
        let p = path.to_owned();
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_WRITE).map_err(
            |source| JournalError::Open {
                path: p.clone(),
                source,
            },
        )?;
        let j = Self { conn, path: p };
        j.check_integrity()?;
        j.pragmas()?;
        let created_unix_ms = j.check_meta(fingerprint)?;
        let records = j.read_records()?;
        Ok((
            j,
            Loaded {
                records,
                created_unix_ms,
            },
        ))
    }

    /// Empties the journal for a new run (its fleet stays the same).
    pub fn restart(&mut self) -> Result<(), JournalError> {
        let created = unix_ms().to_string();
        let write = write_error(&self.path);
        let tx = self.conn.transaction().map_err(&write)?;
        tx.execute("DELETE FROM records", [])
            .and_then(|_| {
                tx.execute(
                    "UPDATE meta SET value = ?1 WHERE key = 'created_unix_ms'",
                    params![created],
                )
            })
            .map_err(&write)?;
        tx.commit().map_err(&write)
    }

    fn pragmas(&self) -> Result<(), JournalError> {
        self.conn
            .pragma_update(None, "journal_mode", "WAL")
            .and_then(|_| self.conn.pragma_update(None, "synchronous", "FULL"))
            .map_err(|e| self.classify(e))
    }

    /// A rusqlite error on reading: not SQLite, corrupt, or another failure to open.
    fn classify(&self, e: rusqlite::Error) -> JournalError {
        let path = self.path.clone();
        match e.sqlite_error_code() {
            Some(ErrorCode::NotADatabase) => JournalError::NotAJournal {
                path,
                reason: NotJournal::NotSqlite,
            },
            Some(ErrorCode::DatabaseCorrupt) => JournalError::Corrupt {
                path,
                report: e.to_string(),
            },
            _ => JournalError::Open { path, source: e },
        }
    }

    fn check_integrity(&self) -> Result<(), JournalError> {
        let report: String = self
            .conn
            .query_row("PRAGMA quick_check", [], |r| r.get(0))
            .map_err(|e| self.classify(e))?;
        if report != "ok" {
            return Err(JournalError::Corrupt {
                path: self.path.clone(),
                report,
            });
        }
        Ok(())
    }

    fn meta(&self, key: &str) -> Result<Option<String>, JournalError> {
        self.conn
            .query_row("SELECT value FROM meta WHERE key = ?1", params![key], |r| {
                r.get(0)
            })
            .optional()
            .map_err(|e| self.classify(e))
    }

    /// Checks what the file is; returns its creation time.
    fn check_meta(&self, fingerprint: &str) -> Result<i64, JournalError> {
        let not = |reason| JournalError::NotAJournal {
            path: self.path.clone(),
            reason,
        };
        let has_meta: bool = self
            .conn
            .query_row(
                "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'meta'",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map_err(|e| self.classify(e))?
            > 0;
        if !has_meta {
            return Err(not(NotJournal::NoMeta));
        }
        let format = self.meta("format")?;
        if format.as_deref() != Some(FORMAT) {
            return Err(not(NotJournal::WrongFormat(format)));
        }
        let number = |key: &'static str| -> Result<i64, JournalError> {
            self.meta(key)?
                .and_then(|v| v.parse().ok())
                .ok_or(not(NotJournal::BadMeta { key }))
        };
        let found = number("schema_version")?;
        if found > SCHEMA_VERSION {
            return Err(JournalError::NewerSchema {
                path: self.path.clone(),
                found,
            });
        }
        if self.meta("fingerprint")?.as_deref() != Some(fingerprint) {
            return Err(JournalError::OtherFleet {
                path: self.path.clone(),
            });
        }
        number("created_unix_ms")
    }

    fn read_records(&self) -> Result<Vec<JournalRecord>, JournalError> {
        let mut stmt = self
            .conn
            .prepare("SELECT seq, kind, body FROM records ORDER BY seq")
            .map_err(|e| self.classify(e))?;
        let rows = stmt
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                ))
            })
            .map_err(|e| self.classify(e))?;
        let mut out = Vec::new();
        for row in rows {
            let (seq, kind, body) = row.map_err(|e| self.classify(e))?;
            let bad = |reason| JournalError::BadRecord {
                path: self.path.clone(),
                seq,
                reason,
            };
            if crate::bridge::journal::RecordKind::from_name(&kind).is_none() {
                return Err(bad(BadRecord::UnknownKind(kind)));
            }
            let doc: RecordDoc = serde_json::from_str(&body).map_err(|e| bad(e.into()))?;
            let record = doc.into_record().map_err(bad)?;
            if record.kind().as_str() != kind {
                return Err(bad(BadRecord::KindMismatch { column: kind }));
            }
            out.push(record);
        }
        Ok(out)
    }
}

impl JournalSink for SqliteJournal {
    type Error = JournalError;

    fn append(&mut self, records: &[JournalRecord]) -> Result<(), JournalError> {
        let now = unix_ms();
        let write = write_error(&self.path);
        let tx = self.conn.transaction().map_err(&write)?;
        for r in records {
            // Encoding plain data cannot fail (no maps with non-string keys, no NaN: see ItemDoc).
            let body = serde_json::to_string(&RecordDoc::from(r)).unwrap_or_default();
            tx.execute(
                "INSERT INTO records (unix_ms, kind, body) VALUES (?1, ?2, ?3)",
                params![now, r.kind().as_str(), body],
            )
            .map_err(&write)?;
        }
        tx.commit().map_err(&write)
    }
}

/// A mission item in the journal: (seq, frame, command, current, autocontinue, params, x, y,
/// z); a parameter that is not a number (NaN: "unchanged" in MAVLink) is `null`.
#[derive(Serialize, Deserialize)]
struct ItemDoc(u16, u8, u16, u8, u8, [Option<f32>; 4], i32, i32, f32);

impl From<&MissionItem> for ItemDoc {
    fn from(it: &MissionItem) -> Self {
        let p = |v: f32| (!v.is_nan()).then_some(v);
        ItemDoc(
            it.seq,
            it.frame,
            it.command,
            it.current,
            it.autocontinue,
            [p(it.param1), p(it.param2), p(it.param3), p(it.param4)],
            it.x,
            it.y,
            it.z,
        )
    }
}

impl From<ItemDoc> for MissionItem {
    fn from(d: ItemDoc) -> Self {
        let p = |v: Option<f32>| v.unwrap_or(f32::NAN);
        MissionItem {
            seq: d.0,
            frame: d.1,
            command: d.2,
            current: d.3,
            autocontinue: d.4,
            param1: p(d.5[0]),
            param2: p(d.5[1]),
            param3: p(d.5[2]),
            param4: p(d.5[3]),
            x: d.6,
            y: d.7,
            z: d.8,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct ZoneDoc {
    id: String,
    vertices: Vec<[f64; 2]>,
}

#[derive(Serialize, Deserialize)]
struct WaypointDoc {
    id: String,
    pos: [f64; 2],
    kind: Option<String>,
}

#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RecordDoc {
    Origin {
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
    },
    Plan {
        vehicle: String,
        system: u8,
        home: [f64; 2],
        items: Vec<ItemDoc>,
        target_seqs: Vec<(String, u16)>,
        first_seq: u16,
    },
    UploadDone {
        vehicle: String,
    },
    MissionStarted {
        vehicle: String,
        /// Absent in journals written before it was recorded: the run's start then.
        #[serde(default)]
        at_s: f64,
    },
    TargetReached {
        target: String,
        vehicle: String,
        at_s: f64,
    },
    VehicleLost {
        vehicle: String,
    },
    VehicleReturned {
        vehicle: String,
    },
    Fence {
        zones: Vec<ZoneDoc>,
        area: Option<Vec<[f64; 2]>>,
        cleared_configured: bool,
    },
    TargetsAdded {
        targets: Vec<WaypointDoc>,
    },
}

fn points(p: &Polygon) -> Vec<[f64; 2]> {
    p.vertices().iter().map(|v| [v.x, v.y]).collect()
}

fn polygon(zone: &str, vs: Vec<[f64; 2]>) -> Result<Polygon, BadRecord> {
    Polygon::new(vs.into_iter().map(|[x, y]| Point::new(x, y)).collect())
        .map_err(|_| BadRecord::Polygon { zone: zone.into() })
}

impl From<&JournalRecord> for RecordDoc {
    fn from(r: &JournalRecord) -> Self {
        match r.clone() {
            JournalRecord::Origin {
                lat_deg,
                lon_deg,
                alt_m,
            } => RecordDoc::Origin {
                lat_deg,
                lon_deg,
                alt_m,
            },
            JournalRecord::Plan(p) => RecordDoc::Plan {
                vehicle: p.vehicle,
                system: p.system,
                home: [p.home.x, p.home.y],
                items: p.items.iter().map(ItemDoc::from).collect(),
                target_seqs: p.target_seqs,
                first_seq: p.first_seq,
            },
            JournalRecord::UploadDone { vehicle } => RecordDoc::UploadDone { vehicle },
            JournalRecord::MissionStarted { vehicle, at_s } => {
                RecordDoc::MissionStarted { vehicle, at_s }
            }
            JournalRecord::TargetReached {
                target,
                vehicle,
                at_s,
            } => RecordDoc::TargetReached {
                target,
                vehicle,
                at_s,
            },
            JournalRecord::VehicleLost { vehicle } => RecordDoc::VehicleLost { vehicle },
            JournalRecord::VehicleReturned { vehicle } => RecordDoc::VehicleReturned { vehicle },
            JournalRecord::Fence {
                zones,
                area,
                cleared_configured,
            } => RecordDoc::Fence {
                zones: zones
                    .iter()
                    .map(|z| ZoneDoc {
                        id: z.id.clone(),
                        vertices: points(&z.polygon),
                    })
                    .collect(),
                area: area.as_ref().map(points),
                cleared_configured,
            },
            JournalRecord::TargetsAdded { targets } => RecordDoc::TargetsAdded {
                targets: targets
                    .into_iter()
                    .map(|w| WaypointDoc {
                        id: w.id,
                        pos: [w.pos.x, w.pos.y],
                        kind: w.kind,
                    })
                    .collect(),
            },
        }
    }
}

impl RecordDoc {
    fn into_record(self) -> Result<JournalRecord, BadRecord> {
        Ok(match self {
            RecordDoc::Origin {
                lat_deg,
                lon_deg,
                alt_m,
            } => JournalRecord::Origin {
                lat_deg,
                lon_deg,
                alt_m,
            },
            RecordDoc::Plan {
                vehicle,
                system,
                home,
                items,
                target_seqs,
                first_seq,
            } => JournalRecord::Plan(PlanRecord {
                vehicle,
                system,
                home: Point::new(home[0], home[1]),
                items: items.into_iter().map(MissionItem::from).collect(),
                target_seqs,
                first_seq,
            }),
            RecordDoc::UploadDone { vehicle } => JournalRecord::UploadDone { vehicle },
            RecordDoc::MissionStarted { vehicle, at_s } => {
                JournalRecord::MissionStarted { vehicle, at_s }
            }
            RecordDoc::TargetReached {
                target,
                vehicle,
                at_s,
            } => JournalRecord::TargetReached {
                target,
                vehicle,
                at_s,
            },
            RecordDoc::VehicleLost { vehicle } => JournalRecord::VehicleLost { vehicle },
            RecordDoc::VehicleReturned { vehicle } => JournalRecord::VehicleReturned { vehicle },
            RecordDoc::Fence {
                zones,
                area,
                cleared_configured,
            } => JournalRecord::Fence {
                zones: zones
                    .into_iter()
                    .map(|z| {
                        Ok(Zone {
                            polygon: polygon(&z.id, z.vertices)?,
                            id: z.id,
                        })
                    })
                    .collect::<Result<_, BadRecord>>()?,
                area: area.map(|a| polygon("area", a)).transpose()?,
                cleared_configured,
            },
            RecordDoc::TargetsAdded { targets } => JournalRecord::TargetsAdded {
                targets: targets
                    .into_iter()
                    .map(|w| Waypoint {
                        id: w.id,
                        pos: Point::new(w.pos[0], w.pos[1]),
                        kind: w.kind,
                    })
                    .collect(),
            },
        })
    }
}

#[cfg(test)]
mod tests;
