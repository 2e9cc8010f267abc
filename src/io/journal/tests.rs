//! The journal file: round trip, refusals (not SQLite, not a journal, corrupt, newer schema,
//! another fleet, a bad record), and a restart.

use super::*;
use crate::bridge::journal::replay;

fn records() -> Vec<JournalRecord> {
    let square = |x: f64| {
        Polygon::new(vec![
            Point::new(x, 0.0),
            Point::new(x + 10.0, 0.0),
            Point::new(x + 10.0, 10.0),
            Point::new(x, 10.0),
        ])
        .unwrap()
    };
    let mut item = MissionItem::global(2, 16, -353_632_610, 1_491_652_300, 20.0);
    item.param4 = f32::NAN;
    vec![
        JournalRecord::Origin {
            lat_deg: -35.3632,
            lon_deg: 149.1652,
            alt_m: 584.0,
        },
        JournalRecord::Plan(PlanRecord {
            vehicle: "uav1".into(),
            system: 1,
            home: Point::new(-50.0, 0.25),
            items: vec![MissionItem::global(1, 22, 1, 2, 20.0), item],
            target_seqs: vec![("t1".into(), 2)],
            first_seq: 1,
        }),
        JournalRecord::UploadDone {
            vehicle: "uav1".into(),
        },
        JournalRecord::MissionStarted {
            vehicle: "uav1".into(),
            at_s: 3.0,
        },
        JournalRecord::TargetReached {
            target: "t1".into(),
            vehicle: "uav1".into(),
            at_s: 12.5,
        },
        JournalRecord::VehicleLost {
            vehicle: "uav1".into(),
        },
        JournalRecord::VehicleReturned {
            vehicle: "uav1".into(),
        },
        JournalRecord::Fence {
            zones: vec![Zone {
                id: "op-zone-1".into(),
                polygon: square(30.0),
            }],
            area: Some(square(-100.0)),
            cleared_configured: true,
        },
        JournalRecord::TargetsAdded {
            targets: vec![Waypoint {
                id: "op1".into(),
                pos: Point::new(149.17, -35.36),
                kind: Some("recon".into()),
            }],
        },
    ]
}

/// Records equal field by field, NaN parameters included.
fn same(a: &[JournalRecord], b: &[JournalRecord]) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn every_record_kind_round_trips_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    let mut j = SqliteJournal::create(&path, "fp").unwrap();
    let recs = records();
    j.append(&recs[..3]).unwrap();
    j.append(&recs[3..]).unwrap();
    drop(j);
    let (_, loaded) = SqliteJournal::open(&path, "fp").unwrap();
    assert!(same(&loaded.records, &recs), "{:?}", loaded.records);
    assert_eq!(replay(&loaded.records).visited.len(), 1);
    assert!(loaded.created_unix_ms > 0);
    // WAL mode, as the sqlite3 CLI would see it.
    let conn = Connection::open(&path).unwrap();
    let mode: String = conn
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
}

#[test]
fn committed_records_survive_without_a_clean_close() {
    // A SIGKILL skips destructors: forget the connection instead of closing it.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    let mut j = SqliteJournal::create(&path, "fp").unwrap();
    j.append(&records()).unwrap();
    std::mem::forget(j);
    let (_, loaded) = SqliteJournal::open(&path, "fp").unwrap();
    assert_eq!(loaded.records.len(), records().len());
}

#[test]
fn a_file_that_is_not_sqlite_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    std::fs::write(
        &path,
        b"just some text, certainly not a database\n".repeat(200),
    )
    .unwrap();
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(
        matches!(
            err,
            JournalError::NotAJournal {
                reason: NotJournal::NotSqlite,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("state.db"), "{err}");
}

#[test]
fn an_sqlite_file_of_something_else_is_not_a_journal() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.db");
    let conn = Connection::open(&path).unwrap();
    conn.execute_batch("CREATE TABLE t (x INTEGER)").unwrap();
    drop(conn);
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(
        matches!(
            err,
            JournalError::NotAJournal {
                reason: NotJournal::NoMeta,
                ..
            }
        ),
        "{err:?}"
    );
    // A meta table of another program.
    let conn = Connection::open(&path).unwrap();
    conn.execute_batch(
        "CREATE TABLE meta (key TEXT, value TEXT); INSERT INTO meta VALUES ('format', 'x');",
    )
    .unwrap();
    drop(conn);
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(
        err.to_string().contains("meta.format is Some(\"x\")"),
        "{err}"
    );
}

#[test]
fn a_newer_schema_and_another_fleet_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    drop(SqliteJournal::create(&path, "fp").unwrap());
    let err = SqliteJournal::open(&path, "another").unwrap_err();
    assert!(matches!(err, JournalError::OtherFleet { .. }), "{err:?}");
    let conn = Connection::open(&path).unwrap();
    conn.execute(
        "UPDATE meta SET value = '2' WHERE key = 'schema_version'",
        [],
    )
    .unwrap();
    drop(conn);
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(
        matches!(err, JournalError::NewerSchema { found: 2, .. }),
        "{err:?}"
    );
}

#[test]
fn a_damaged_file_is_corrupt_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    let mut j = SqliteJournal::create(&path, "fp").unwrap();
    for _ in 0..50 {
        j.append(&records()).unwrap();
    }
    drop(j); // the last close checkpoints the WAL into the file
    let mut bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 4 * 4096, "{}", bytes.len());
    // Overwrite the b-tree pages after the first (page size 4096).
    for b in &mut bytes[4096 + 8..3 * 4096] {
        *b = 0xA5;
    }
    std::fs::write(&path, bytes).unwrap();
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(matches!(err, JournalError::Corrupt { .. }), "{err:?}");
    assert!(
        err.to_string().contains("state.db: the journal is corrupt"),
        "{err}"
    );
}

#[test]
fn a_record_that_does_not_decode_is_named_by_its_seq() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    let mut j = SqliteJournal::create(&path, "fp").unwrap();
    j.append(&records()[..2]).unwrap();
    drop(j);
    let conn = Connection::open(&path).unwrap();
    conn.execute(
        "UPDATE records SET body = '{\"kind\":\"plan\"}' WHERE seq = 2",
        [],
    )
    .unwrap();
    drop(conn);
    let err = SqliteJournal::open(&path, "fp").unwrap_err();
    assert!(
        matches!(
            err,
            JournalError::BadRecord {
                seq: 2,
                reason: BadRecord::Json(_),
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_restart_empties_the_records_and_keeps_the_fleet() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.db");
    let mut j = SqliteJournal::create(&path, "fp").unwrap();
    j.append(&records()).unwrap();
    j.restart().unwrap();
    drop(j);
    let (_, loaded) = SqliteJournal::open(&path, "fp").unwrap();
    assert!(loaded.records.is_empty());
}
