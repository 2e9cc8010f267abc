//! The bridge: plans for a live MAVLink fleet, uploads and starts the missions, tracks them
//! and replans when a vehicle is lost. `mission` turns plans into items (pure); `command`
//! runs COMMAND_LONG with retries (sans-IO); `core` is the whole bridge as a sans-IO state
//! machine; `run` connects it to links, the clock and the event log.

pub mod core;
pub mod events;
pub mod mission;
pub mod run;
