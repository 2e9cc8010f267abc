//! Seeded fuzzing of everything that takes input from outside: the frame decoder, the mission
//! transfer engines (both roles), the command engine, the heartbeat and fleet monitors, the
//! configuration parser and the whole bridge core. Stable Rust, no fuzzing engine: each target
//! runs episodes of generated inputs from a ChaCha seed and checks its invariants after every
//! input; a panic is caught (`catch_unwind`) and counted, and so is a broken invariant.
//!
//! One *input* is one generated thing handed to the target: a chunk of bytes for the decoder,
//! a message or a passage of time for an engine, a document for the parser, a frame or time
//! step for the bridge. Inputs are grouped into episodes (a fresh engine each); an episode ends
//! with the engine's typed outcome, and each episode's seed is reported with any failure, so
//! `replay(target, seed)` reproduces it. `mavfleet bench --fuzz` runs a million inputs per
//! target; `tests/it/fuzz.rs` a seeded slice of each.
//!
//! Owns the targets, their input generators (`gen`) and the invariants checked after every
//! input. May not touch files, sockets or stdout (configurations are fuzzed as text, reports
//! are returned), nor let the clock decide anything: `now` is read once per episode as the
//! origin of its simulated time and to time the run, so a seed alone replays an episode.

mod bridge;
mod codec;
mod command;
mod config;
mod fleet;
pub mod gen;
mod server;
mod transfer;

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// A defect the fuzzers find is fixed with a regression test, never steered around. Fixed so
// far, with regression tests in tests/it/hostile.rs: MissionServer's `item.seq + 1` overflow
// at seq 65535, unbounded [bridge] durations panicking in Bridge::new, unbounded STATUSTEXT
// reassembly, and an upload kept alive by a vehicle cycling through old requests.

/// A part of the system under fuzzing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Target {
    /// `mavlink::codec::Decoder`: junk, truncated, corrupted and valid frames of every type.
    Decoder,
    /// `mavlink::transfer::Upload` against random and adversarial vehicle replies.
    Upload,
    /// `mavlink::transfer::Download` against random and adversarial vehicle replies.
    Download,
    /// `mavlink::transfer::Clear` against random and adversarial vehicle replies.
    Clear,
    /// `mavlink::server::MissionServer` (vehicle side) fed by three ground stations.
    Server,
    /// `mavlink::command::CommandCall` against random COMMAND_ACKs.
    Command,
    /// `mavlink::fleet::FleetMonitor` and `mavlink::heartbeat` against random traffic.
    Fleet,
    /// `io::scenario_file` on mutated shipped configurations and fleet files, and on junk.
    Config,
    /// The whole sans-IO `bridge::core::Bridge` with two simulated vehicles and hostile frames.
    Bridge,
}

impl Target {
    pub const ALL: [Target; 9] = [
        Target::Decoder,
        Target::Upload,
        Target::Download,
        Target::Clear,
        Target::Server,
        Target::Command,
        Target::Fleet,
        Target::Config,
        Target::Bridge,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Target::Decoder => "decoder",
            Target::Upload => "upload",
            Target::Download => "download",
            Target::Clear => "clear",
            Target::Server => "mission server",
            Target::Command => "command",
            Target::Fleet => "fleet + heartbeat",
            Target::Config => "config parser",
            Target::Bridge => "bridge core",
        }
    }

    /// A new episode; `Err` says why the fixed set-up it starts from could not be built (a
    /// defect of the harness, reported as a failed episode).
    fn episode(self, rng: &mut ChaCha8Rng) -> Result<Box<dyn Episode>, String> {
        Ok(match self {
            Target::Decoder => Box::new(codec::DecoderEpisode::new(rng)),
            Target::Upload => Box::new(transfer::TransferEpisode::upload(rng)),
            Target::Download => Box::new(transfer::TransferEpisode::download(rng)),
            Target::Clear => Box::new(transfer::TransferEpisode::clear(rng)),
            Target::Server => Box::new(server::ServerEpisode::new(rng)),
            Target::Command => Box::new(command::CommandEpisode::new(rng)),
            Target::Fleet => Box::new(fleet::FleetEpisode::new(rng)),
            Target::Config => Box::new(config::ConfigEpisode::default()),
            Target::Bridge => Box::new(bridge::BridgeEpisode::new(rng)?),
        })
    }
}

/// What one input did to an episode.
#[derive(Debug)]
pub enum Step {
    Continue,
    /// The episode is over, with this outcome (a short label; distinct labels are counted).
    Ended(String),
}

/// One engine (or decoder, or parser) and the inputs generated for it.
trait Episode {
    /// Generates one input, applies it and checks the invariants; `Err` names the one broken.
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String>;
    /// What the last input was, where that helps a report (the document of the parser).
    fn context(&self) -> String {
        String::new()
    }
}

/// A panic or a broken invariant, with what reproduces it.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The episode's seed: `replay(target, seed)` runs that episode again.
    pub episode_seed: u64,
    /// Which input of the episode (from 0).
    pub input: u64,
    pub panicked: bool,
    pub what: String,
}

/// The result of fuzzing one target.
#[derive(Debug, Clone)]
pub struct Report {
    pub target: Target,
    pub inputs: u64,
    pub episodes: u64,
    pub panics: u64,
    /// Broken invariants (not panics).
    pub violations: u64,
    /// How often each outcome label ended an episode.
    pub outcomes: BTreeMap<String, u64>,
    /// The first few failures.
    pub failures: Vec<Failure>,
    pub elapsed: Duration,
}

/// Failures kept per report (the counts include all of them).
const KEPT_FAILURES: usize = 5;

/// Fuzzes `target` with `inputs` inputs from `seed`.
pub fn run(target: Target, inputs: u64, seed: u64) -> Report {
    let started = Instant::now();
    let mut master = ChaCha8Rng::seed_from_u64(seed ^ (target as u64).wrapping_mul(0x9E37_79B9));
    let mut report = Report {
        target,
        inputs: 0,
        episodes: 0,
        panics: 0,
        violations: 0,
        outcomes: BTreeMap::new(),
        failures: Vec::new(),
        elapsed: Duration::ZERO,
    };
    while report.inputs < inputs {
        let episode_seed: u64 = master.gen();
        let budget = inputs - report.inputs;
        let (used, result) = run_episode(target, episode_seed, budget);
        report.inputs += used;
        report.episodes += 1;
        match result {
            EpisodeResult::Ended(label) => *report.outcomes.entry(label).or_default() += 1,
            EpisodeResult::OutOfInputs => {}
            EpisodeResult::Failed(f) => {
                if f.panicked {
                    report.panics += 1;
                } else {
                    report.violations += 1;
                }
                if report.failures.len() < KEPT_FAILURES {
                    report.failures.push(f);
                }
            }
        }
    }
    report.elapsed = started.elapsed();
    report
}

/// Runs the one episode of `target` that `seed` generates, to its end.
pub fn replay(target: Target, seed: u64) -> Result<String, Failure> {
    match run_episode(target, seed, u64::MAX).1 {
        EpisodeResult::Ended(label) => Ok(label),
        EpisodeResult::Failed(f) => Err(f),
        EpisodeResult::OutOfInputs => Ok(String::new()),
    }
}

enum EpisodeResult {
    Ended(String),
    OutOfInputs,
    Failed(Failure),
}

/// One episode, at most `budget` inputs: (inputs used, how it ended).
fn run_episode(target: Target, seed: u64, budget: u64) -> (u64, EpisodeResult) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let fail = |input: u64, panicked: bool, what: String| Failure {
        episode_seed: seed,
        input,
        panicked,
        what,
    };
    let mut episode = match catch_unwind(AssertUnwindSafe(|| target.episode(&mut rng))) {
        Ok(Ok(e)) => e,
        Ok(Err(what)) => return (1, EpisodeResult::Failed(fail(0, false, what))),
        Err(p) => return (1, EpisodeResult::Failed(fail(0, true, panic_text(&*p)))),
    };
    let mut input = 0;
    while input < budget {
        let step = catch_unwind(AssertUnwindSafe(|| episode.step(&mut rng)));
        input += 1;
        match step {
            Ok(Ok(Step::Continue)) => {}
            Ok(Ok(Step::Ended(label))) => return (input, EpisodeResult::Ended(label)),
            Ok(Err(what)) => return (input, EpisodeResult::Failed(fail(input - 1, false, what))),
            Err(p) => {
                let what = format!("{}{}", panic_text(&*p), episode.context());
                return (input, EpisodeResult::Failed(fail(input - 1, true, what)));
            }
        }
    }
    (input, EpisodeResult::OutOfInputs)
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("panic: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("panic: {s}")
    } else {
        "panic (no message)".into()
    }
}

/// Fails with `what` unless `ok`.
fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(what())
    }
}
