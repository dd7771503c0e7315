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

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use commands::{Cli, Command};

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The chain of causes, one line: what failed and where, without a backtrace.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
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
