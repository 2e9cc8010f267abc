//! The command line's subcommands beyond `plan` (binary only): each turns its arguments into
//! the library's inputs, runs it, and prints or writes what it returns. Only this folder and
//! `main.rs` use `anyhow`, clap and the process's clock, files and signals for the commands.

pub(crate) mod bench;
pub(crate) mod bridge;
pub(crate) mod sim;
