//! `beeline run SESSION.yaml --out DIR`: the whole pipeline over a session, by
//! deterministic in-process replay of launch_yaml/pipeline.launch.yaml, and the result
//! files of DESIGN.md §2.6.
//!
//! Time: the calibration recording is stamped from 0 (its first packet), the
//! measurement from `measurement_offset_ns` (the calibration's length rounded up to a
//! whole second, plus one second), so one replay runs both in order and the
//! calibration chain (markers, registration) finishes before the measurement starts.
//! Result times `t_s` are seconds from the start of the measurement.

use crate::export::{self, RunMessages};
use crate::session::{Recording, Session};
use anyhow::{bail, Context};
use beeline_msgs::ros::EventPacket;
use beeline_runtime::bag::{BagReader, BagWriter, BagWriterOptions, TopicQos, TopicSpec};
use beeline_runtime::launch::LaunchPlan;
use beeline_runtime::node::NodeRegistry;
use beeline_runtime::replay::{RecordedMessage, RecordedTopic, ReplayGraph, ReplayReport};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The session file (DESIGN.md §2.6): recordings, camera_info, SfM model, flowers.
    pub session: PathBuf,
    /// The output directory (created; must not hold a previous run's bag/).
    #[arg(long)]
    pub out: PathBuf,
    /// The pipeline launch file (default: launch_yaml/pipeline.launch.yaml of this
    /// checkout, found beside the binary or in the current directory).
    #[arg(long)]
    pub launch: Option<PathBuf>,
}

/// Gap between the end of the calibration and the start of the measurement (ns).
const PHASE_GAP_NS: i64 = 1_000_000_000;

/// The launch file: `--launch`, else launch_yaml/pipeline.launch.yaml in the current
/// directory or above the binary (target/<profile>/beeline → the checkout).
fn pipeline_launch(explicit: Option<&Path>) -> anyhow::Result<PathBuf> {
    if let Some(path) = explicit {
        return Ok(path.to_path_buf());
    }
    let relative = Path::new("launch_yaml/pipeline.launch.yaml");
    let mut candidates = vec![PathBuf::from(relative)];
    if let Ok(exe) = std::env::current_exe() {
        for ancestor in exe.ancestors().skip(1).take(4) {
            candidates.push(ancestor.join(relative));
        }
    }
    candidates
        .iter()
        .find(|c| c.exists())
        .cloned()
        .context(
            "cannot find launch_yaml/pipeline.launch.yaml (looked in the current directory and above the binary); give it with --launch",
        )
}

/// The recording's span in ns (first, last) on its own clock.
fn recording_span_ns(recording: &Recording) -> anyhow::Result<(i64, i64)> {
    match recording {
        Recording::Raw { left, right } => {
            let mut span: Option<(i64, i64)> = None;
            for file in [left, right] {
                let (first, last) = event_driver::raw_file_time_span_us(file)
                    .with_context(|| format!("cannot read {}", file.display()))?
                    .with_context(|| format!("{}: the file holds no event time", file.display()))?;
                span = Some(match span {
                    None => (first, last),
                    Some((a, b)) => (a.min(first), b.max(last)),
                });
            }
            let (first, last) = span.unwrap_or_default();
            Ok((first * 1000, last * 1000))
        }
        Recording::Bag(bag) => {
            let reader =
                BagReader::open(bag).with_context(|| format!("cannot open {}", bag.display()))?;
            match (reader.start_time_ns(), reader.end_time_ns()) {
                (Some(a), Some(b)) => Ok((a as i64, b as i64)),
                _ => bail!("{}: the bag holds no messages", bag.display()),
            }
        }
    }
}

/// The recorded input of a phase given as a bag: its EventPacket topics renamed into the
/// phase's namespace and restamped onto the run's clock.
struct BagPhase {
    reader: BagReader,
    prefix: &'static str,
    origin_ns: i64,
    offset_ns: i64,
}

impl BagPhase {
    fn topics(&self) -> Vec<RecordedTopic> {
        beeline_runtime::replay::recorded_topics(&self.reader)
            .into_iter()
            .filter(|t| t.name == "/left/events" || t.name == "/right/events")
            .map(|t| RecordedTopic {
                name: format!("{}{}", self.prefix, t.name),
                ..t
            })
            .collect()
    }

    fn messages(
        &self,
    ) -> impl Iterator<Item = Result<RecordedMessage, beeline_runtime::RuntimeError>> + '_ {
        let shift = self.offset_ns - self.origin_ns;
        self.reader.messages().filter_map(move |message| {
            let message = match message {
                Ok(m) => m,
                Err(e) => return Some(Err(e)),
            };
            if &*message.topic_name != "/left/events" && &*message.topic_name != "/right/events" {
                return None;
            }
            let restamp = |data: &[u8]| -> Result<Vec<u8>, beeline_runtime::RuntimeError> {
                let mut packet: EventPacket = beeline_msgs::from_cdr(data)?;
                let stamp = packet.header.stamp.to_nanos() + shift;
                packet.header.stamp = beeline_msgs::ros::Time::from_nanos(stamp.max(0));
                Ok(beeline_msgs::to_cdr(&packet)?)
            };
            Some(restamp(&message.data).map(|cdr| RecordedMessage {
                topic: format!("{}{}", self.prefix, message.topic_name),
                log_time_ns: (message.log_time_ns as i64 + shift).max(0) as u64,
                cdr,
            }))
        })
    }
}

/// The files of a run directory and what each holds (printed by `beeline demo`).
pub const RESULT_FILES: [(&str, &str); 11] = [
    ("bag/", "every topic of the run (Foxglove Studio, RViz2)"),
    (
        "markers.json",
        "marker centres: pixels, event frame, world frame",
    ),
    (
        "registration.json",
        "event frame -> SfM similarity and residuals",
    ),
    (
        "trajectories.csv",
        "trajectory_id,t_s,x_m,y_m,z_m (world frame)",
    ),
    (
        "visits.csv",
        "flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s",
    ),
    ("flowers.csv", "per flower: position and visit statistics"),
    (
        "scene.ply",
        "SfM points + trajectory polylines (CloudCompare)",
    ),
    ("scene_points.ply", "SfM points only (MeshLab)"),
    (
        "run.json",
        "time offset, messages per topic, dropped/rejected counts",
    ),
    (
        "figures/",
        "Figs. 13a/13b/14/16 top and oblique views, altitude, speed (PNG)",
    ),
    (
        "report.html",
        "one self-contained page: summary, tables, figures",
    ),
];

/// What a run found, for the caller to print.
#[derive(Debug)]
pub struct RunSummary {
    /// (what, value) in print order.
    pub headline: Vec<(String, String)>,
}

pub fn run(args: &RunArgs, registry: &NodeRegistry) -> anyhow::Result<()> {
    let summary = execute(args, registry)?;
    println!("beeline run: results in {}", args.out.display());
    for (what, value) in &summary.headline {
        println!("  {what}: {value}");
    }
    Ok(())
}

/// What a session becomes for the pipeline launch file: its launch arguments and
/// the run's clock (shared by `beeline run` and the live `beeline launch`).
#[derive(Debug, Clone)]
pub struct SessionLaunch {
    /// `name:=value` pairs for launch_yaml/pipeline.launch.yaml; a recording given as a
    /// bag sets `<phase>_from_raw` false (its events come from the bag).
    pub args: Vec<(String, String)>,
    /// Stamp of the measurement's first packet on the run's clock (ns).
    pub offset_ns: i64,
    /// First event time of the calibration recording, on its own clock (ns).
    pub calib_first_ns: i64,
    /// First event time of the measurement recording, on its own clock (ns).
    pub meas_first_ns: i64,
    /// Stamp of the measurement's last event on the run's clock (ns).
    pub end_ns: i64,
}

/// The launch arguments and clock of `session` (see the module docs for the clock).
pub fn session_launch(session: &Session) -> anyhow::Result<SessionLaunch> {
    let (calib_first_ns, calib_last_ns) = recording_span_ns(&session.calibration)?;
    let calibration_ns = calib_last_ns - calib_first_ns;
    let offset_ns =
        (calibration_ns + PHASE_GAP_NS).div_euclid(1_000_000_000) * 1_000_000_000 + PHASE_GAP_NS;
    let (meas_first_ns, meas_last_ns) = recording_span_ns(&session.measurement)?;

    let text = |p: &Path| p.display().to_string();
    let mut args: Vec<(String, String)> = vec![
        ("left_camera_info".into(), text(&session.left_camera_info)),
        ("right_camera_info".into(), text(&session.right_camera_info)),
        ("colmap".into(), text(&session.colmap)),
        ("images".into(), text(&session.images)),
        ("measurement_offset_ns".into(), offset_ns.to_string()),
        (
            "flowers".into(),
            session.flowers.as_deref().map(text).unwrap_or_default(),
        ),
    ];
    for (name, recording) in [
        ("calib", &session.calibration),
        ("meas", &session.measurement),
    ] {
        match recording {
            Recording::Raw { left, right } => {
                args.push((format!("{name}_left_raw"), text(left)));
                args.push((format!("{name}_right_raw"), text(right)));
                args.push((format!("{name}_from_raw"), "true".into()));
            }
            Recording::Bag(_) => args.push((format!("{name}_from_raw"), "false".into())),
        }
    }
    Ok(SessionLaunch {
        args,
        offset_ns,
        calib_first_ns,
        meas_first_ns,
        end_ns: offset_ns + (meas_last_ns - meas_first_ns),
    })
}

/// The run, without printing its headline.
pub fn execute(args: &RunArgs, registry: &NodeRegistry) -> anyhow::Result<RunSummary> {
    let session = Session::load(&args.session)?;
    let launch = pipeline_launch(args.launch.as_deref())?;
    let inputs = session_launch(&session)?;
    let mut phases = Vec::new();
    for (recording, prefix, origin, offset) in [
        (
            &session.calibration,
            "/calibration",
            inputs.calib_first_ns,
            0,
        ),
        (
            &session.measurement,
            "",
            inputs.meas_first_ns,
            inputs.offset_ns,
        ),
    ] {
        if let Recording::Bag(bag) = recording {
            phases.push(BagPhase {
                reader: BagReader::open(bag)
                    .with_context(|| format!("cannot open {}", bag.display()))?,
                prefix,
                origin_ns: origin,
                offset_ns: offset,
            });
        }
    }
    let env = |name: &str| std::env::var(name).ok();
    let plan = LaunchPlan::load(&launch, &inputs.args, &env)
        .with_context(|| format!("cannot load {}", launch.display()))?;
    let recorded: Vec<RecordedTopic> = phases.iter().flat_map(BagPhase::topics).collect();
    let graph = ReplayGraph::build(&plan, registry, &recorded)
        .with_context(|| format!("cannot build the graph of {}", launch.display()))?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let bag_dir = args.out.join("bag");
    let mut writer = BagWriter::create(&bag_dir, BagWriterOptions::default())
        .with_context(|| format!("cannot create {}", bag_dir.display()))?;
    let mut progress = crate::progress::Progress::new(
        "beeline run (event time)",
        (inputs.end_ns / 1_000_000).max(1) as u64,
        "ms",
    );
    let mut shown = 0u64;
    let mut on_progress = |p: beeline_runtime::replay::ReplayProgress| {
        let at = (p.stamp_ns.max(0) / 1_000_000) as u64;
        if at > shown {
            progress.advance(at - shown);
            shown = at;
        }
    };
    // Calibration messages all precede the measurement's (offset), so the phases chain.
    let input = phases.iter().flat_map(BagPhase::messages);
    let report = graph
        .run(input, &mut writer, &mut on_progress)
        .context("the pipeline failed")?;
    progress.finish();
    write_results(&args.out, &args.session, &session, writer, &inputs, &report)
}

/// The result files of DESIGN.md §2.6 in `out`, from the graph's messages in `writer`
/// (the bag at `out`/bag, not yet finished): the viewer topics go into the same bag,
/// which is then finished. `report` gives run.json its counts.
pub fn write_results(
    out: &Path,
    session_file: &Path,
    session: &Session,
    mut writer: BagWriter,
    inputs: &SessionLaunch,
    report: &ReplayReport,
) -> anyhow::Result<RunSummary> {
    let offset_ns = inputs.offset_ns;
    let bag_dir = writer.dir().to_path_buf();
    // The replay's messages are read back from the flushed (not yet finished) MCAP file,
    // so the viewer topics built from them go into the same bag.
    writer
        .flush()
        .with_context(|| format!("cannot flush {}", bag_dir.display()))?;
    let messages = RunMessages::read(writer.mcap_path())?;
    let (model, _) = beeline_colmap::read_model(&session.colmap)
        .with_context(|| format!("cannot read the COLMAP model {}", session.colmap.display()))?;
    let world_scale = messages
        .similarity
        .as_ref()
        .map(|s| 1.0 / s.scale)
        .unwrap_or(1.0);
    let cloud = export::world_cloud(&model, world_scale);
    let tracks = export::track_series(&messages, offset_ns);
    write_viewer_topics(&mut writer, &messages, &cloud, &tracks)?;
    writer
        .finish()
        .with_context(|| format!("cannot finish {}", bag_dir.display()))?;

    let write = |name: &str, contents: String| -> anyhow::Result<()> {
        let path = out.join(name);
        std::fs::write(&path, contents).with_context(|| format!("cannot write {}", path.display()))
    };
    let pretty = |v: &serde_json::Value| serde_json::to_string_pretty(v).unwrap_or_default() + "\n";
    write("markers.json", pretty(&export::markers_json(&messages)))?;
    match export::registration_json(&messages) {
        Some(r) => write("registration.json", pretty(&r))?,
        None => eprintln!("beeline: warning: no registration was published; registration.json not written and trajectories stay in the event frame"),
    }
    write(
        "trajectories.csv",
        export::trajectories_csv(&messages, offset_ns),
    )?;
    match &messages.visits {
        Some(summary) => {
            write("visits.csv", export::visits_csv(summary))?;
            write("flowers.csv", export::flowers_csv(summary))?;
        }
        None => eprintln!("beeline: warning: the flower-visit service published no summary; visits.csv not written"),
    }
    let run_json = serde_json::json!({
        // The file name only: a path (even relative to DIR) would differ with where DIR is.
        "session": session_file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        "measurement_offset_ns": offset_ns,
        "calibration_start_ns": inputs.calib_first_ns,
        "measurement_start_ns": inputs.meas_first_ns,
        "messages_per_topic": report.messages_per_topic,
        "rejected": report.rejected,
        "dropped": report.dropped,
    });
    write("run.json", pretty(&run_json))?;

    let mut headline: Vec<(String, String)> = export::headline(&messages)
        .into_iter()
        .map(|(what, value)| (what.to_string(), value))
        .collect();
    for (node, reasons) in &report.rejected {
        for (reason, count) in reasons {
            headline.push((
                format!("rejected by {node}"),
                format!("{count} messages ({reason})"),
            ));
        }
    }
    for (node, reasons) in &report.dropped {
        for (reason, count) in reasons {
            headline.push((format!("dropped by {node}"), format!("{count} ({reason})")));
        }
    }
    let insect_points = export::insect_points_world(&messages, offset_ns);
    write_scene_outputs(
        out,
        &messages,
        &cloud,
        &tracks,
        &insect_points,
        &headline,
        &run_json,
    )?;
    Ok(RunSummary { headline })
}

/// The viewer topics (world-frame cloud, trajectories, flowers, marker boxes, camera
/// frames) into the run's bag, after the replay's messages.
fn write_viewer_topics(
    writer: &mut BagWriter,
    messages: &RunMessages,
    cloud: &[export::ply::ColouredPoint],
    tracks: &[export::figures::TrackSeries],
) -> anyhow::Result<()> {
    let viewer = export::viewer::viewer_messages(messages, cloud, tracks)
        .context("cannot encode the viewer topics")?;
    for m in viewer {
        let spec = TopicSpec::new(
            m.topic,
            m.type_name,
            m.schema_text,
            TopicQos::ReliableTransientLocal,
        );
        let handle = writer
            .add_topic(&spec)
            .with_context(|| format!("cannot add the viewer topic {}", m.topic))?;
        writer
            .write(handle, m.stamp_ns.max(0) as u64, &m.cdr)
            .with_context(|| format!("cannot write the viewer topic {}", m.topic))?;
    }
    Ok(())
}

/// scene.ply, scene_points.ply, figures/*.png and report.html.
fn write_scene_outputs(
    out: &Path,
    messages: &RunMessages,
    cloud: &[export::ply::ColouredPoint],
    tracks: &[export::figures::TrackSeries],
    insect_points: &[(f64, [f64; 3])],
    headline: &[(String, String)],
    run_json: &serde_json::Value,
) -> anyhow::Result<()> {
    let write_bytes = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
        let path = out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("cannot write {}", path.display()))
    };
    let stage = |what: &str| eprintln!("beeline run: writing {what}");
    stage("scene.ply and scene_points.ply");
    let polylines = export::track_polylines(tracks);
    write_bytes(
        "scene.ply",
        &export::ply::scene_ply(cloud, &polylines, true),
    )?;
    write_bytes(
        "scene_points.ply",
        &export::ply::scene_ply(cloud, &polylines, false),
    )?;

    stage("figures/");
    let ground_plane = messages
        .visits
        .as_ref()
        .filter(|v| v.has_ground_plane)
        .map(|v| v.ground_plane);
    let altitude_label = if ground_plane.is_some() {
        "ALTITUDE ABOVE GROUND (M)"
    } else {
        "Z (M)"
    };
    let altitude = export::altitude_series(tracks, ground_plane);
    let speed = export::speed_series(tracks);
    let figures = export::scenes::figures(&export::scenes::FigureInput {
        cloud,
        tracks,
        points: insect_points,
        visits: messages.visits.as_ref(),
        altitude: (&altitude, altitude_label),
        speed: &speed,
    });
    let figures_dir = out.join("figures");
    std::fs::create_dir_all(&figures_dir)
        .with_context(|| format!("cannot create {}", figures_dir.display()))?;
    for (name, _, png) in &figures {
        write_bytes(name, png)?;
    }

    stage("report.html");
    let markers = export::markers_json(messages);
    let registration = export::registration_json(messages);
    let html = export::report::report_html(&export::report::ReportInput {
        headline,
        markers: &markers,
        registration: registration.as_ref(),
        visits: messages.visits.as_ref(),
        run: run_json,
        figures: &figures,
    });
    write_bytes("report.html", html.as_bytes())
}
