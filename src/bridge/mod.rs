//! The bridge: plans for a live MAVLink fleet, uploads and starts the missions, tracks them
//! and replans when the fleet or the work changes. `mission` turns plans into items (pure);
//! `pipeline` takes one vehicle from a plan to a flying mission (sans-IO, like the protocol
//! engines); `core` is the whole bridge as a sans-IO state machine that asks for plans as
//! actions; `journal` is its durable record of decisions as plain data (and the state a
//! resumed bridge rebuilds from it); `run` connects it to links, the clock, a worker pool for plans and the event log.
//!
//! Owns everything between a plan and the fleet: missions, pipelines, the bridge core, its
//! journal records and its runner. May not touch sockets, files or the clock outside `run` (and
//! the journal's serde form, which `io::journal` writes); the planner is called only as the
//! core's requested action.

pub mod core;
pub mod events;
pub mod journal;
pub mod mission;
pub mod pipeline;
pub mod run;
