//! The node's parameters.

use crate::core::detect::{Clustering, SpeciesColour};
use crate::core::ground::GroundFit;
use crate::core::visits::DEFAULT_REJOIN_GAP_S;
use crate::error::VisitsError;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamTable;
use beeline_runtime::RuntimeError;

/// Parameters of the flower-visit node (see the README's table).
#[derive(Debug, Clone, PartialEq)]
pub struct VisitsConfig {
    /// `flowers.yaml` (empty: none).
    pub flowers_file: String,
    /// COLMAP sparse model directory (text or binary) for the ground plane and flower
    /// detection (empty: none).
    pub colmap_model: String,
    /// SfM units per metre; 0: the scale of the SimilarityTransform.
    pub sfm_units_per_m: f64,
    /// The world frame's name (tf parent; trajectories already in it are not moved).
    pub world_frame: String,
    /// Stamp (ns) of the start of the measurement recording: times `t_s` in visits and
    /// statistics count from it.
    pub time_zero_ns: i64,
    /// Visit radius (m).
    pub radius_m: f64,
    /// Excursions out of the radius up to this long belong to the visit (s).
    pub hysteresis_s: f64,
    /// A trajectory lost inside a flower's sphere and another found inside it at most
    /// this long after are one visit (s; 0: never).
    pub rejoin_gap_s: f64,
    /// tf_static and the similarity may differ by this much before it is counted (m).
    pub transform_agreement_m: f64,
    pub ground: GroundFit,
    /// Flower colours, one per species (empty: no detection).
    pub species: Vec<SpeciesColour>,
    pub clustering: Clustering,
    /// A detection this close to a manual flower is that flower (m).
    pub merge_radius_m: f64,
}

impl VisitsConfig {
    /// Reads and validates the parameters of `config`.
    pub fn from_node_config(config: &NodeConfig) -> Result<(Self, ParamTable), RuntimeError> {
        let node = config.full_name();
        let mut p = config.params.reader(&node);
        let flowers_file = p
            .doc("flowers.yaml: [{id, position: [x, y, z], species}] (SfM units unless units: m); empty for none.")
            .string_or("flowers_file", "")?;
        let colmap_model = p
            .doc("COLMAP sparse model directory for the ground plane and flower detection; empty for none.")
            .string_or("colmap_model", "")?;
        let sfm_units_per_m = p
            .doc("SfM units per metre; 0 takes the scale of the SimilarityTransform.")
            .f64_in("sfm_units_per_m", 0.0, 0.0..=1e9)?;
        let world_frame = p
            .doc("The world frame (tf parent); trajectories already in it are not transformed.")
            .string_or("world_frame", "world")?;
        let time_zero_ns = p
            .doc("Stamp of the start of the measurement recording; t_s counts from it (beeline run sets it).")
            .i64_in("time_zero_ns", 0, 0..=i64::MAX / 2)?;
        let radius_m = p
            .doc("Visit radius around a flower (the paper's 10 cm: wind and depth error).")
            .f64_in("radius_m", 0.10, 0.001..=10.0)?;
        let hysteresis_s = p
            .doc("A visit ends when the trajectory stays out of the radius for longer than this.")
            .f64_in("hysteresis_s", 0.1, 0.0..=60.0)?;
        let rejoin_gap_s = p
            .doc("A trajectory that ends inside a flower's radius and another that starts inside it at most this long after are one visit (an insect sitting still makes no events); 0 never joins.")
            .f64_in("rejoin_gap_s", DEFAULT_REJOIN_GAP_S, 0.0..=600.0)?;
        let transform_agreement_m = p
            .doc("tf_static and the SimilarityTransform may differ by this much (translation) before it is counted.")
            .f64_in("transform_agreement_m", 0.01, 0.0..=10.0)?;
        let ground = GroundFit {
            iterations: p.doc("RANSAC triples tried for the ground plane.").u32_in(
                "ground.ransac_iterations",
                500,
                1..=100_000,
            )?,
            inlier_distance_m: p
                .doc("A cloud point this close to a plane supports it.")
                .f64_in("ground.inlier_distance_m", 0.02, 1e-4..=1.0)?,
            seed: p
                .doc("Seed of the RANSAC sampler.")
                .i64_in("ground.seed", 1, 0..=i64::MAX)? as u64,
            max_scored_points: p
                .doc("At most this many cloud points (evenly strided) score each candidate plane.")
                .usize_in("ground.max_scored_points", 20_000, 100..=10_000_000)?,
        };
        let names = p
            .doc("Species detected in the SfM cloud by colour (one entry per species; empty: no detection).")
            .string_array_or("detection.species", &[])?;
        let hue_min = p
            .doc("Per species: lowest hue (degrees; wraps through 0 when above the highest).")
            .f64_array_or("detection.hue_min_deg", &[])?;
        let hue_max = p
            .doc("Per species: highest hue (degrees).")
            .f64_array_or("detection.hue_max_deg", &[])?;
        let saturation_min = p
            .doc("Per species: lowest HSV saturation (0..1).")
            .f64_array_or("detection.saturation_min", &[])?;
        let value_min = p
            .doc("Per species: lowest HSV value (0..1).")
            .f64_array_or("detection.value_min", &[])?;
        let clustering = Clustering {
            link_distance_m: p
                .doc("Cloud points of a species' colour closer than this join one cluster.")
                .f64_in("detection.link_distance_m", 0.01, 1e-4..=1.0)?,
            min_points: p.doc("Smaller clusters are noise.").usize_in(
                "detection.min_points",
                20,
                1..=1_000_000,
            )?,
            max_diameter_m: p.doc("Wider clusters are not one flower head.").f64_in(
                "detection.max_diameter_m",
                0.12,
                1e-3..=10.0,
            )?,
        };
        let merge_radius_m = p
            .doc("A detected head this close to a manual flower is that flower (manual wins).")
            .f64_in("detection.merge_radius_m", 0.05, 0.0..=10.0)?;
        let table = p.finish()?;
        let species = species_colours(&names, &hue_min, &hue_max, &saturation_min, &value_min)
            .map_err(|e| RuntimeError::NodeStart {
                node,
                source: Box::new(e),
            })?;
        Ok((
            VisitsConfig {
                flowers_file,
                colmap_model,
                sfm_units_per_m,
                world_frame,
                time_zero_ns,
                radius_m,
                hysteresis_s,
                rejoin_gap_s,
                transform_agreement_m,
                ground,
                species,
                clustering,
                merge_radius_m,
            },
            table,
        ))
    }
}

/// Zips the per-species arrays, checking their lengths and ranges.
pub fn species_colours(
    names: &[String],
    hue_min_deg: &[f64],
    hue_max_deg: &[f64],
    saturation_min: &[f64],
    value_min: &[f64],
) -> Result<Vec<SpeciesColour>, VisitsError> {
    let n = names.len();
    for (name, len) in [
        ("detection.hue_min_deg", hue_min_deg.len()),
        ("detection.hue_max_deg", hue_max_deg.len()),
        ("detection.saturation_min", saturation_min.len()),
        ("detection.value_min", value_min.len()),
    ] {
        if len != n {
            return Err(VisitsError::Detection {
                problem: format!("{name} has {len} entries, detection.species has {n}"),
            });
        }
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let colour = SpeciesColour {
            species: names[i].clone(),
            hue_min_deg: hue_min_deg[i],
            hue_max_deg: hue_max_deg[i],
            saturation_min: saturation_min[i],
            value_min: value_min[i],
        };
        let hue_ok = |h: f64| (0.0..=360.0).contains(&h);
        let unit_ok = |v: f64| (0.0..=1.0).contains(&v);
        if !(hue_ok(colour.hue_min_deg)
            && hue_ok(colour.hue_max_deg)
            && unit_ok(colour.saturation_min)
            && unit_ok(colour.value_min))
        {
            return Err(VisitsError::Detection {
                problem: format!(
                    "species {:?}: hue [{}, {}] must lie in [0, 360] degrees, saturation_min {} and value_min {} in [0, 1]",
                    colour.species, colour.hue_min_deg, colour.hue_max_deg, colour.saturation_min, colour.value_min
                ),
            });
        }
        out.push(colour);
    }
    Ok(out)
}
