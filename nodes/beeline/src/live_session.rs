//! `beeline launch FILE session:=SESSION.yaml out:=DIR`: a session through a live
//! launch (launch_yaml/live.launch.yaml), with the result files of `beeline run`.
//!
//! `session:=` is expanded here, not in the launch file: the session is loaded as
//! `beeline run` loads it ([`crate::cmd_run::session_launch`]) and its launch
//! arguments (RAW recordings, camera_info, SfM model and images, flowers,
//! `measurement_offset_ns`) are added to the command line's. Once the graph has ended
//! by itself (not on SIGINT/SIGTERM), the recorder's bag is copied into DIR/bag and
//! [`crate::cmd_run::write_results`] writes the rest, as after a replay (on a host
//! whose `--only`/`--skip` leave out the recorder, nothing is written). Without
//! `session:=` this is the plain launcher of [`crate::cmd_live`].

use crate::cmd_live::{self, LaunchArgs};
use crate::cmd_run::{RunSummary, SessionLaunch};
use crate::session::{Recording, Session};
use anyhow::{bail, Context};
use beeline_runtime::bag::{BagReader, BagWriter, BagWriterOptions, TopicQos, TopicSpec};
use beeline_runtime::node::NodeRegistry;
use beeline_runtime::params::ParamValue;
use beeline_runtime::replay::ReplayReport;
use std::path::{Path, PathBuf};

/// `beeline launch` (see the module docs).
pub fn run(args: &LaunchArgs, registry: &NodeRegistry) -> anyhow::Result<()> {
    let mut launch_args = cmd_live::parse_launch_args(args)?;
    let arg = |args: &[(String, String)], name: &str| {
        args.iter()
            .rev()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.clone())
            .filter(|v| !v.is_empty())
    };
    let Some(file) = arg(&launch_args, "session").map(PathBuf::from) else {
        return cmd_live::launch(args, &launch_args, registry).map(|_| ());
    };
    let session = Session::load(&file)?;
    for (phase, recording) in [
        ("calibration", &session.calibration),
        ("measurement", &session.measurement),
    ] {
        if let Recording::Bag(bag) = recording {
            bail!(
                "{}: the {phase} is a bag ({}); the live graph reads RAW recordings only \
                 (run a session of bags with `beeline run`)",
                file.display(),
                bag.display()
            );
        }
    }
    let inputs = crate::cmd_run::session_launch(&session)?;
    launch_args.extend(inputs.args.iter().cloned());
    let out = arg(&launch_args, "out").map(PathBuf::from);
    let run = cmd_live::launch(args, &launch_args, registry)?;
    let Some(out) = out.filter(|_| !run.requested) else {
        return Ok(());
    };
    let recording = run
        .specs
        .iter()
        .filter(|s| cmd_live::is_recorder(s))
        .find_map(|s| match s.params.get("bag_dir") {
            Some(ParamValue::String(dir)) => Some(PathBuf::from(dir)),
            _ => None,
        });
    let recording = match recording {
        Some(recording) => recording,
        // One host's part of a graph split with --only/--skip: the results are
        // written where the recorder runs.
        None if !(args.only.is_empty() && args.skip.is_empty()) => {
            println!("beeline launch: no recorder among this host's nodes; no result files here");
            return Ok(());
        }
        None => bail!("session:= with out:= needs a recorder node (with bag_dir) in the launch"),
    };
    let summary = write_live_results(&out, &file, &session, &inputs, &recording, &run.report)?;
    println!("beeline launch: results in {}", out.display());
    for (what, value) in &summary.headline {
        println!("  {what}: {value}");
    }
    Ok(())
}

/// The result files of `beeline run` in `out` after a live run: the recorder's bag
/// (`recording`) is copied, in stamp order, into `out`/bag, and the rest is what
/// `beeline run` writes from its replay's bag.
fn write_live_results(
    out: &Path,
    session_file: &Path,
    session: &Session,
    inputs: &SessionLaunch,
    recording: &Path,
    report: &ReplayReport,
) -> anyhow::Result<RunSummary> {
    let reader = BagReader::open(recording)
        .with_context(|| format!("cannot open the recording {}", recording.display()))?;
    for warning in reader.warnings() {
        eprintln!("beeline launch: warning: {warning}");
    }
    let bag_dir = out.join("bag");
    let mut writer = BagWriter::create(&bag_dir, BagWriterOptions::default())
        .with_context(|| format!("cannot create {}", bag_dir.display()))?;
    let mut handles = Vec::new();
    for topic in reader.topics() {
        let spec = TopicSpec::new(
            topic.name.clone(),
            topic.type_name.clone(),
            topic.schema_text.clone(),
            topic.qos.unwrap_or(TopicQos::ReliableVolatile),
        );
        handles.push(writer.add_topic(&spec)?);
    }
    let mut report = report.clone();
    for message in reader.messages() {
        let message = message
            .with_context(|| format!("cannot read the recording {}", recording.display()))?;
        let handle = handles
            .get(message.topic)
            .copied()
            .with_context(|| format!("{}: message on an unknown topic", recording.display()))?;
        writer.write(handle, message.log_time_ns, &message.data)?;
        *report
            .messages_per_topic
            .entry(message.topic_name.to_string())
            .or_insert(0) += 1;
        report.last_stamp_ns = i64::try_from(message.log_time_ns).unwrap_or(i64::MAX);
    }
    crate::cmd_run::write_results(out, session_file, session, writer, inputs, &report)
}
