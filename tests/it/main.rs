//! One integration-test binary (ripgrep's layout): each module covers one part of the system.

mod bridge;
mod bridge_autopilots;
mod bridge_support;
mod cli;
mod configs;
mod detail;
mod edges;
mod exhaustive;
mod failsafe;
mod flavour_gcs;
mod flavour_raw;
mod flavour_signing;
mod flavour_steps;
mod flavours;
mod formats;
mod fuzz;
mod hostile;
mod interop;
mod links;
mod live;
mod mavlink_links;
mod resume;
mod scale;
mod support;
mod tidy;
mod trust;
