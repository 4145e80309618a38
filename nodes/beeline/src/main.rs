//! `beeline`: stereo event cameras to 3D insect flight paths. See `beeline --help`.
#![forbid(unsafe_code)]

mod cmd_bag;
mod cmd_demo;
mod cmd_events;
mod cmd_live;
mod cmd_replay;
mod cmd_run;
mod cmd_score;
mod cmd_sim;
mod cmd_visits;
mod export;
mod live_session;
mod progress;
mod registry;
mod session;

use clap::{Parser, Subcommand};

/// beeline turns recordings of a stereo pair of event cameras into 3D insect flight
/// paths inside a Structure-from-Motion model of the meadow.
///
/// Every stage is a ROS 2 node. `replay` runs a launch file's nodes in one process,
/// deterministically, over a recorded bag; `launch` runs them live, one process per
/// node over DDS.
#[derive(Debug, Parser)]
#[command(name = "beeline", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The built-in demo: simulate a small session (`sim --preset small --seed 1`), run
    /// the whole pipeline on it, and print where the results are with the headline figures.
    Demo(cmd_demo::DemoArgs),
    /// Inspect rosbag2 bags.
    #[command(subcommand)]
    Bag(cmd_bag::BagCommand),
    /// Inspect and export the events of a RAW file or bag.
    #[command(subcommand)]
    Events(cmd_events::EventsCommand),
    /// Run the nodes of a launch file live, one `beeline node` process per node over
    /// DDS; logs are prefixed with the node name, SIGINT/SIGTERM are forwarded, and the
    /// launch stops (non-zero) when a node fails.
    Launch(cmd_live::LaunchArgs),
    /// Run one node live over DDS (what `launch` starts for each node).
    Node(cmd_live::NodeArgs),
    /// The main job: a session's recordings through the whole pipeline (deterministic
    /// replay of launch_yaml/pipeline.launch.yaml), with markers.json, registration.json,
    /// trajectories.csv, visits.csv and the bag of every topic in --out.
    Run(cmd_run::RunArgs),
    /// Flower-visit queries on a run's results: who visited a flower (or a point) when,
    /// or which flowers one trajectory visited, in order.
    Visits(cmd_visits::VisitsArgs),
    /// Compare a run's results with the simulator's truth: markers, registration,
    /// segmentation, depth, trajectories, visits (a table, and JSON with --json).
    Score(cmd_score::ScoreArgs),
    /// Write a synthetic session (RAW event files, camera_info, COLMAP model and images,
    /// flowers) with ground truth, as `beeline run` reads it.
    Sim(cmd_sim::SimArgs),
    /// Replay a bag through the nodes of a launch file, deterministically, in one process,
    /// writing every topic to an output bag.
    Replay(cmd_replay::ReplayArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let registry = registry::registry();
    let result = match cli.command {
        Command::Bag(command) => cmd_bag::run(command, &registry),
        Command::Events(command) => cmd_events::run(command),
        Command::Launch(args) => live_session::run(&args, &registry),
        Command::Node(args) => cmd_live::run_node(&args, &registry),
        Command::Replay(args) => cmd_replay::run(&args, &registry),
        Command::Sim(args) => cmd_sim::run_sim(&args),
        Command::Run(args) => cmd_run::run(&args, &registry),
        Command::Demo(args) => cmd_demo::run(&args, &registry),
        Command::Visits(args) => cmd_visits::run(&args),
        Command::Score(args) => cmd_score::run_score(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("beeline: error: {}", error_text(&error));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", like anyhow's `{:#}`, but leaving out a
/// cause whose text the message already ends with: many error types print their source
/// in their own message *and* return it from `source()`, which `{:#}` would repeat.
fn error_text(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let part = cause.to_string();
        if text.is_empty() {
            text = part;
        } else if !text.ends_with(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::error_text;

    /// An error that prints its source and also returns it (as thiserror's
    /// `#[error("{path}: {source}")]` with a `source` field does).
    #[derive(Debug)]
    struct Repeats {
        source: std::io::Error,
    }

    impl std::fmt::Display for Repeats {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "left.raw: {}", self.source)
        }
    }

    impl std::error::Error for Repeats {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    #[test]
    fn causes_already_in_the_message_are_not_repeated() {
        let io = std::io::Error::other("disk on fire");
        let error = anyhow::Error::new(Repeats { source: io }).context("cannot read calib");
        assert_eq!(
            error_text(&error),
            "cannot read calib: left.raw: disk on fire"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_text(&plain), "outer: inner");
    }
}
