//! The command line's subcommands beyond `plan` (binary only): each turns its arguments into
//! the library's inputs, runs it, and prints or writes what it returns. Only this folder and
//! `main.rs` use `anyhow`, clap and the process's clock, files and signals for the commands.
//!
//! Owns the subcommands' arguments and what they print or write. May not touch the library's
//! insides: it is part of the binary and sees only what `mavfleet::` exports; nor does it pick
//! an exit code (it returns errors, and `main.rs` maps an `InputError` to 2).

pub(crate) mod bench;
pub(crate) mod bridge;
pub(crate) mod sim;
