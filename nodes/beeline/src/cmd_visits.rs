//! `beeline visits OUT_DIR --flower ID | --at X,Y,Z | --trajectory ID [--radius-m R]
//! [--from S] [--to S] [--json]`: flower-visit queries over a run's output directory
//! (the live graph answers the same queries through the `query_visits` service).

use anyhow::Context as _;
use clap::Args;
use flower_visits::core::query::{Query, Target};
use flower_visits::output_dir::{answer_json, answer_table, load_engine, FlowerSource};
use std::path::PathBuf;

/// Arguments of `beeline visits`.
#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("target").required(true).args(["flower", "at", "trajectory"]))]
pub struct VisitsArgs {
    /// A run's output directory (trajectories.csv, flowers.csv or flowers.yaml).
    pub out_dir: PathBuf,
    /// Visitors of this flower id.
    #[arg(long)]
    pub flower: Option<u32>,
    /// Visitors of a sphere around this world-frame position (m), e.g. `--at=-0.2,0.1,1.0`.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = parse_xyz)]
    pub at: Option<[f64; 3]>,
    /// The ordered flower visits of this trajectory id.
    #[arg(long)]
    pub trajectory: Option<u32>,
    /// Visit radius (m).
    #[arg(long, default_value_t = 0.10, allow_hyphen_values = true)]
    pub radius_m: f64,
    /// A visit ends after this long out of the radius (s).
    #[arg(long, default_value_t = 0.1)]
    pub hysteresis_s: f64,
    /// Only visits overlapping [FROM, TO] (seconds from the recording start).
    #[arg(long, allow_hyphen_values = true)]
    pub from: Option<f64>,
    /// See `--from`.
    #[arg(long, allow_hyphen_values = true)]
    pub to: Option<f64>,
    /// Flowers from this flowers.yaml instead of OUT_DIR/flowers.csv.
    #[arg(long)]
    pub flowers: Option<PathBuf>,
    /// SfM units per metre for a flowers.yaml in SfM units (default: OUT_DIR/registration.json).
    #[arg(long)]
    pub sfm_units_per_m: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_xyz(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, z] = parts.as_slice() else {
        return Err(format!(
            "{text:?} is not X,Y,Z (three numbers separated by commas)"
        ));
    };
    let number = |s: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{s:?} in {text:?} is not a finite number"))
    };
    Ok([number(x)?, number(y)?, number(z)?])
}

/// Runs the query and returns what to print (an unknown id or a bad radius or window is
/// an error: non-zero exit status).
pub fn answer(args: &VisitsArgs) -> anyhow::Result<String> {
    let target = match (args.flower, args.at, args.trajectory) {
        (Some(id), _, _) => Target::Flower(id),
        (_, Some(xyz), _) => Target::Position(xyz),
        (_, _, Some(id)) => Target::Trajectory(id),
        (None, None, None) => anyhow::bail!("give --flower ID, --at X,Y,Z or --trajectory ID"),
    };
    let window_s = match (args.from, args.to) {
        (None, None) => None,
        (from, to) => Some((
            from.unwrap_or(f64::NEG_INFINITY),
            to.unwrap_or(f64::INFINITY),
        )),
    };
    let source = FlowerSource {
        flowers_yaml: args.flowers.clone(),
        sfm_units_per_m: args.sfm_units_per_m,
    };
    let mut engine = load_engine(&args.out_dir, &source, args.radius_m, args.hysteresis_s)
        .with_context(|| format!("loading the run in {}", args.out_dir.display()))?;
    let query = Query {
        target,
        radius_m: Some(args.radius_m),
        window_s,
    };
    let result = engine.query(&query)?;
    Ok(if args.json {
        answer_json(&query, args.radius_m, &result)
    } else {
        answer_table(&query, args.radius_m, &result)
    })
}

/// `beeline visits`.
pub fn run(args: &VisitsArgs) -> anyhow::Result<()> {
    print!("{}", answer(args)?);
    Ok(())
}
