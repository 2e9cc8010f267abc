//! A seeded slice of `mavfleet bench --fuzz`: every input-facing target gets a few thousand
//! generated inputs, none may panic or break an invariant, and each must reach a spread of
//! outcomes (a generator stuck in one corner would pass vacuously). Plus checks that the
//! generators and invariants themselves see what they claim to.

use mavfleet::bench::fuzz::gen::{self, Dialect};
use mavfleet::bench::fuzz::{replay, run, Target};
use mavfleet::mavlink::codec::{encode_v2, Decoder};
use mavfleet::mavlink::heartbeat::gcs_heartbeat;

/// Runs `inputs` inputs of `target` and asserts no failure and at least `outcomes` outcomes.
fn fuzz(target: Target, inputs: u64, outcomes: usize) -> mavfleet::bench::fuzz::Report {
    let r = run(target, inputs, 12);
    assert_eq!(r.inputs, inputs);
    assert!(
        r.panics == 0 && r.violations == 0,
        "{}: {} panics, {} violations, first: {:#?}",
        target.name(),
        r.panics,
        r.violations,
        r.failures
    );
    assert!(
        r.outcomes.len() >= outcomes,
        "{}: only {} distinct outcomes in {} episodes: {:?}",
        target.name(),
        r.outcomes.len(),
        r.episodes,
        r.outcomes
    );
    r
}

#[test]
fn decoder_survives_junk_truncation_corruption_and_random_valid_frames() {
    fuzz(Target::Decoder, 20_000, 3);
}

#[test]
fn uploads_end_in_typed_outcomes_within_their_retries() {
    fuzz(Target::Upload, 20_000, 6);
}

#[test]
fn downloads_end_in_typed_outcomes_within_their_retries() {
    fuzz(Target::Download, 20_000, 6);
}

#[test]
fn clears_end_in_typed_outcomes_within_their_retries() {
    fuzz(Target::Clear, 20_000, 5);
}

#[test]
fn mission_server_changes_plans_only_through_complete_uploads() {
    fuzz(Target::Server, 20_000, 8);
}

#[test]
fn command_calls_match_their_model() {
    fuzz(Target::Command, 20_000, 5);
}

#[test]
fn fleet_and_heartbeat_monitors_match_their_models() {
    fuzz(Target::Fleet, 20_000, 3);
}

#[test]
fn config_parser_answers_every_mutation_with_a_document_or_a_located_error() {
    fuzz(Target::Config, 20_000, 10);
}

#[test]
fn bridge_core_keeps_its_targets_and_truth_under_hostile_frames() {
    // Two outcomes at least: with holds and credits the bridge finishes nearly every episode
    // of this slice ("done"), some are still flying; that targets were reached is asserted below.
    let r = fuzz(Target::Bridge, 20_000, 2);
    // Not vacuous: missions were flown and targets reached while the frames kept coming.
    assert!(
        r.outcomes.keys().any(|k| k.contains("reached")),
        "{:?}",
        r.outcomes
    );
}

#[test]
fn runs_are_reproducible_from_their_seeds() {
    let a = run(Target::Upload, 3_000, 5);
    let b = run(Target::Upload, 3_000, 5);
    assert_eq!(a.outcomes, b.outcomes);
    assert_eq!(a.episodes, b.episodes);
    let c = run(Target::Upload, 3_000, 6);
    assert_ne!(a.outcomes, c.outcomes, "another seed, other episodes");
    assert!(replay(Target::Upload, 77).is_ok());
}

#[test]
fn the_learned_dialect_table_has_every_common_message_and_its_crc_extra() {
    let table = &Dialect::get().messages;
    // The common dialect has a few hundred messages; HEARTBEAT (0, CRC_EXTRA 50) and
    // MISSION_ITEM_INT (73, 38) are among them, and nothing above 2^16 is used.
    assert!(table.len() > 200, "{} messages", table.len());
    assert!(table.contains(&(0, 50)) && table.contains(&(73, 38)));
    // Our own checksum agrees with the codec's on a real frame.
    let f = encode_v2(1, 1, 7, &gcs_heartbeat());
    let n = f.len();
    assert_eq!(
        gen::crc(&f[1..n - 2], 50).to_le_bytes(),
        [f[n - 2], f[n - 1]]
    );
}

#[test]
fn pending_bytes_measures_what_the_decoder_holds() {
    let f = encode_v2(1, 1, 7, &gcs_heartbeat());
    let mut d = Decoder::new();
    assert_eq!(gen::pending_bytes(&d), 0);
    d.push(&f[..5]);
    assert!(d.next_frame().is_none());
    assert_eq!(gen::pending_bytes(&d), 5);
    d.push(&f[5..]);
    assert!(d.next_frame().is_some());
    assert_eq!(gen::pending_bytes(&d), 0);
}
