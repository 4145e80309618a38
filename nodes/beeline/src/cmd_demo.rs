//! `beeline demo [--out DIR]`: a small synthetic session (`beeline sim --preset small
//! --seed 1`) through the whole pipeline (`beeline run`), then where the results are and
//! the headline figures. The README's first command.

use crate::cmd_run::{self, RunArgs, RunSummary};
use anyhow::{bail, Context};
use beeline_runtime::node::NodeRegistry;
use clap::Args;
use std::path::{Path, PathBuf};

/// The scene of the demo: the simulator's small preset with this seed.
const DEMO_PRESET: &str = "small";
const DEMO_SEED: u64 = 1;

/// Arguments of `beeline demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory: the synthetic session goes to DIR/session, the results to DIR/run.
    #[arg(long, default_value = "beeline-demo")]
    pub out: PathBuf,
    /// Replace DIR/session and DIR/run if a previous demo left them.
    #[arg(long)]
    pub force: bool,
    /// Length of the measurement recording, seconds (default: the small preset's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The pipeline launch file (default as for `beeline run`).
    #[arg(long)]
    pub launch: Option<PathBuf>,
}

/// Where a demo put its session and its results.
#[derive(Debug)]
pub struct DemoPaths {
    pub session_dir: PathBuf,
    pub run_dir: PathBuf,
}

impl DemoPaths {
    pub fn under(out: &Path) -> Self {
        DemoPaths {
            session_dir: out.join("session"),
            run_dir: out.join("run"),
        }
    }
}

fn clear_previous(paths: &DemoPaths, force: bool) -> anyhow::Result<()> {
    for dir in [&paths.session_dir, &paths.run_dir] {
        if !dir.exists() {
            continue;
        }
        if !force {
            bail!(
                "{} exists (a previous demo?): remove it, give another --out, or add --force",
                dir.display()
            );
        }
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot remove {}", dir.display()))?;
    }
    Ok(())
}

/// Runs `beeline demo`.
pub fn run(args: &DemoArgs, registry: &NodeRegistry) -> anyhow::Result<()> {
    let paths = DemoPaths::under(&args.out);
    clear_previous(&paths, args.force)?;
    eprintln!(
        "beeline demo: stage 1/2: simulating the '{DEMO_PRESET}' scene (seed {DEMO_SEED}) into {}",
        paths.session_dir.display()
    );
    let mut params = beeline_sim::SceneParams::preset(DEMO_PRESET)?;
    if let Some(duration_s) = args.duration {
        params.measurement_duration_s = duration_s;
    }
    params.validate()?;
    let sfm = beeline_sim::sfm::SfmParams::small();
    let sim = beeline_sim::write_session(&params, &sfm, DEMO_SEED, &paths.session_dir)
        .with_context(|| format!("writing the session to {}", paths.session_dir.display()))?;
    let events: u64 = sim
        .recordings
        .iter()
        .map(|r| r.events_per_class.iter().sum::<u64>())
        .sum();
    eprintln!(
        "beeline demo: {} recordings, {events} events written",
        sim.recordings.len()
    );
    eprintln!(
        "beeline demo: stage 2/2: beeline run {} --out {}",
        paths.session_dir.join("session.yaml").display(),
        paths.run_dir.display()
    );
    let run_args = RunArgs {
        session: paths.session_dir.join("session.yaml"),
        out: paths.run_dir.clone(),
        launch: args.launch.clone(),
    };
    let summary = cmd_run::execute(&run_args, registry)?;
    print_demo_summary(&paths, &summary);
    Ok(())
}

fn print_demo_summary(paths: &DemoPaths, summary: &RunSummary) {
    println!("beeline demo: done");
    println!(
        "  session (input, with ground truth in truth/): {}",
        paths.session_dir.display()
    );
    println!("  results: {}", paths.run_dir.display());
    for (file, what) in cmd_run::RESULT_FILES {
        println!("    {file:<18} {what}");
    }
    println!("  headline:");
    for (what, value) in &summary.headline {
        println!("    {what}: {value}");
    }
    println!(
        "  open {} in a browser, {} in Foxglove Studio (layout: launch_yaml/foxglove/beeline.layout.json) or RViz (fixed frame world), {} in CloudCompare",
        paths.run_dir.join("report.html").display(),
        paths.run_dir.join("bag").join("bag_0.mcap").display(),
        paths.run_dir.join("scene.ply").display()
    );
}
