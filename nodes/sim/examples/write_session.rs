//! Writes a session without the CLI: `cargo run --release -p beeline_sim --example
//! write_session -- SEED PRESET OUT_DIR [MEASUREMENT_S]` (PRESET: small, default or a scene
//! .yaml file; for timing the generator alone;
//! the same bytes as `beeline sim --seed SEED --preset PRESET [--duration MEASUREMENT_S]`).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (seed, preset, out, duration) = match args.as_slice() {
        [_, seed, preset, out] => (seed, preset, out, None),
        [_, seed, preset, out, duration] => (seed, preset, out, Some(duration.parse::<f64>()?)),
        _ => return Err("usage: write_session SEED small|default OUT_DIR [MEASUREMENT_S]".into()),
    };
    // PRESET may also be a scene file (as `beeline sim --scene FILE`).
    let mut params = if preset.ends_with(".yaml") {
        beeline_sim::SceneParams::from_yaml(&std::fs::read_to_string(preset)?, preset)?
    } else {
        beeline_sim::SceneParams::preset(preset)?
    };
    if let Some(duration) = duration {
        params.measurement_duration_s = duration;
        params.validate()?;
    }
    let sfm = if preset == "small" {
        beeline_sim::sfm::SfmParams::small()
    } else {
        beeline_sim::sfm::SfmParams::default()
    };
    let started = std::time::Instant::now();
    let summary =
        beeline_sim::write_session(&params, &sfm, seed.parse()?, std::path::Path::new(out))?;
    for r in &summary.recordings {
        println!("{} {:?} {} bytes", r.name, r.events_per_class, r.raw_bytes);
    }
    println!("{:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
