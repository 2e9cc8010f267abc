//! One integration-test binary (ripgrep's layout): each module covers one part of the system.

mod bridge;
mod cli;
mod configs;
mod detail;
mod exhaustive;
mod interop;
mod mavlink_links;
mod scale;
mod support;
mod tidy;
