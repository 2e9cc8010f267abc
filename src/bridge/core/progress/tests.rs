//! Attributing progress reports: each rule of `progress`, and what it must not credit.
#![cfg(test)]

use super::*;
use crate::mavlink::items::{MissionItem, CMD_NAV_WAYPOINT};

/// A mission of `n` items whose targets are (target index, seq).
fn mission(n: u16, targets: &[(usize, u16)]) -> BuiltMission {
    BuiltMission {
        items: (0..n)
            .map(|s| MissionItem::global(s, CMD_NAV_WAYPOINT, 1, 1, 20.0))
            .collect(),
        target_seqs: targets.to_vec(),
        first_seq: 1,
    }
}

/// Old mission (10 items): targets 0..=4 at seqs 2, 3, 4, 5, 6. Flying it at item 3.
fn flying_old() -> Progress {
    let mut p = Progress::default();
    let old = mission(10, &[(0, 2), (1, 3), (2, 4), (3, 5), (4, 6)]);
    p.hold(
        Held {
            no: 1,
            mission: old,
            started: true,
        },
        None,
    );
    assert_eq!(p.current(3, 10, Replacement::InPlace), vec![0]);
    p
}

/// New mission (8 items): targets 2, 3, 4 at seqs 2, 4, 5; target 9 (new) at seq 6.
fn new_mission() -> BuiltMission {
    mission(8, &[(2, 2), (3, 4), (4, 5), (9, 6)])
}

#[test]
fn a_started_mission_credits_its_reached_items_and_what_mission_current_says_was_passed() {
    let mut p = flying_old();
    assert_eq!(p.reached(3, Replacement::InPlace), Some(1));
    assert_eq!(p.reached(7, Replacement::InPlace), None, "not a target");
    assert_eq!(p.current(6, 10, Replacement::InPlace), vec![0, 1, 2, 3]);
    assert!(
        p.current(9, 8, Replacement::InPlace).is_empty(),
        "another mission's count"
    );
    // Accepted but never started: its reports are not its own.
    let mut q = Progress::default();
    q.hold(
        Held {
            no: 1,
            mission: new_mission(),
            started: false,
        },
        None,
    );
    assert_eq!(q.reached(2, Replacement::InPlace), None);
    assert!(q.current(6, 8, Replacement::InPlace).is_empty());
}

#[test]
fn during_an_in_place_upload_only_items_that_cannot_have_been_overwritten_count() {
    let mut p = flying_old();
    p.upload_began();
    for s in 0..5 {
        p.item_sent(s);
    }
    // Item 3 was being flown when the upload began (finished from memory); 4 may be new now;
    // 5 and 6 are not written yet.
    assert_eq!(p.reached(3, Replacement::InPlace), Some(1));
    assert_eq!(p.reached(4, Replacement::InPlace), None);
    assert_eq!(p.reached(5, Replacement::InPlace), Some(3));
    assert_eq!(p.current(7, 10, Replacement::InPlace), vec![0, 1, 3, 4]);
    // Where the mission is replaced at the final ACK, everything before it is the old one's.
    let mut q = flying_old();
    q.upload_began();
    (0..5).for_each(|s| q.item_sent(s));
    assert_eq!(q.reached(4, Replacement::AtFinalAck), Some(2));
}

#[test]
fn accepted_in_place_the_item_being_flown_is_the_old_ones_and_the_next_ones_the_new_ones() {
    let mut p = flying_old();
    p.upload_began();
    (0..8).for_each(|s| p.item_sent(s));
    p.accepted(2, new_mission(), Replacement::InPlace);
    // Item 3 is finished from memory: the old target 1, not the new mission's seq 3.
    assert_eq!(p.reached(3, Replacement::InPlace), Some(1));
    // Then item 4 of the new mission: target 3.
    assert_eq!(p.reached(4, Replacement::InPlace), Some(3));
    assert_eq!(p.current(6, 8, Replacement::InPlace), vec![1, 3, 4]);
    assert!(
        p.current(6, 10, Replacement::InPlace).is_empty(),
        "the old count"
    );
    // Pointed at its first item: the new mission from there, in order.
    p.pointed(1);
    assert_eq!(p.reached(2, Replacement::InPlace), Some(2));
    assert_eq!(p.current(7, 8, Replacement::InPlace), vec![2, 3, 4, 9]);
}

#[test]
fn a_vehicle_that_moved_on_during_an_in_place_upload_is_credited_nothing_until_started() {
    let mut p = flying_old();
    p.upload_began();
    (0..8).for_each(|s| p.item_sent(s));
    // It finished item 3 during the upload and loaded item 4, old or new: nobody knows.
    assert_eq!(p.reached(3, Replacement::InPlace), Some(1));
    p.accepted(2, new_mission(), Replacement::InPlace);
    assert_eq!(p.reached(4, Replacement::InPlace), None);
    assert!(p.current(5, 8, Replacement::InPlace).is_empty());
    p.pointed(1);
    assert_eq!(p.reached(4, Replacement::InPlace), Some(3));
}

#[test]
fn accepted_at_the_final_ack_the_new_mission_is_flown_from_its_first_item() {
    let mut p = flying_old();
    p.upload_began();
    (0..8).for_each(|s| p.item_sent(s));
    p.accepted(2, new_mission(), Replacement::AtFinalAck);
    assert_eq!(
        p.reached(3, Replacement::AtFinalAck),
        None,
        "not a target of the new one"
    );
    assert_eq!(p.current(5, 8, Replacement::AtFinalAck), vec![2, 3]);
    assert_eq!(p.held().map(|h| h.no), Some(2));
}
