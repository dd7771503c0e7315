//! `copycat`: a camera sees a hand, the tracker estimates its 22 joint angles, the robot hand
//! copies them over CAN. This binary only wires the library crates together.

mod commands;
mod config;
mod db;
mod demo;
mod estimate;
mod link;
mod record;
mod run;
mod table;

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use commands::{Cli, Command};

/// `println!` that returns an error instead of panicking when standard output fails (a full
/// disk, a closed pipe): `outln!(...)?`.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
            .map_err(|e| anyhow::Error::new(e).context("writing to standard output"))
    }};
}

fn main() -> ExitCode {
    // Ctrl-C ends a command that does not watch for it without leaving temporary files.
    if let Err(e) = link::install_interrupt_handler() {
        let _ = writeln!(std::io::stderr(), "warning: {e:#}");
    }
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped reading (`| head`): end quietly, as Unix tools do.
        Err(e) if closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            // The chain of causes, one line: what failed and where, without a backtrace.
            // stderr may be full or closed too: nothing more can be said then.
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// True when the error comes from writing into a pipe whose reader has gone (EPIPE).
fn closed_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    // A misspelt limit would otherwise only warn, and leave a timing on the wrong kernels.
    copycat_base::SimdLimit::from_env()?;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(if cli.verbose { "debug" } else { "warn" })
    });
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Eval(args) => commands::eval(&args),
        Command::Estimate(args) => estimate::run(&args),
        Command::SignDigits(args) => estimate::sign_digits(&args),
        Command::Run(args) => run::run(&args),
        Command::Cameras => run::cameras(),
        Command::Db(cmd) => db::run(&cmd),
    }
}
