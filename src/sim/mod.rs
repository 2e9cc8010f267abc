//! Simulated vehicles that speak real MAVLink: a sans-IO vehicle model (`vehicle`) whose
//! autopilot behaviour comes from a flavour table (`flavour`: generic, ArduCopter, PX4) with
//! ArduCopter's GCS failsafe (`failsafe`, off unless configured), and the
//! UDP runner (`run`) that puts it on a socket with seeded message loss and a silence switch,
//! signing its frames as ArduPilot does once a key is set (`signing`).
//! Many run in one process for tests and the demo; `mavfleet sim` runs them standalone.
//!
//! Owns the simulated vehicles' state and behaviour and the runner that puts them on sockets.
//! May not touch the bridge, the planner or the file formats: it names `mavlink`, `geodesy`
//! and, for the signing clock, `link::signing_now`; only `run.rs` touches a socket or the
//! clock (tidy).

pub mod failsafe;
pub mod fence;
pub mod flavour;
pub mod run;
pub mod signing;
pub mod vehicle;

pub use failsafe::{GcsFailsafe, GcsFailsafeAction};
pub use flavour::Flavour;
pub use run::{spawn_udp, SimControl, SimLink, SimSnapshot};
pub use vehicle::{SimConfig, SimVehicle};
