//! The registration's parameters.

use crate::core::extract::{CentreMethod, ExtractionParams};
use crate::core::mask::ColourRule;
use crate::core::triangulate::TriangulationLimits;
use crate::error::RegistrationError;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamTable;
use beeline_runtime::RuntimeError;
use std::path::PathBuf;

/// Which reader the SfM model needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SfmFormat {
    /// A COLMAP sparse model directory (text or binary, detected).
    Colmap,
    /// A Metashape cameras XML file (points from `sfm_point_cloud`, a PLY).
    Metashape,
}

/// Parameters of the registration node (see the README's table).
#[derive(Debug, Clone, PartialEq)]
pub struct RegistrationConfig {
    /// The SfM model: a COLMAP sparse directory or a Metashape cameras XML.
    pub sfm_model: PathBuf,
    pub sfm_format: SfmFormat,
    /// The directory of the SfM photos.
    pub sfm_images: PathBuf,
    /// A PLY point cloud (Metashape); empty: the COLMAP model's points, or none.
    pub sfm_point_cloud: Option<PathBuf>,
    /// The world frame's name (tf parent).
    pub world_frame: String,
    /// The marker colours, in output order.
    pub colours: Vec<ColourRule>,
    pub extraction: ExtractionParams,
    pub limits: TriangulationLimits,
    /// A marker whose residual exceeds this is a leave-one-out suspect (m).
    pub outlier_residual_m: f64,
    /// Publish the world-frame SfM point cloud.
    pub publish_point_cloud: bool,
}

fn start_error(node: &str, source: RegistrationError) -> RuntimeError {
    RuntimeError::NodeStart {
        node: node.to_owned(),
        source: Box::new(source),
    }
}

impl RegistrationConfig {
    /// Reads and validates the parameters of `config`.
    pub fn from_node_config(config: &NodeConfig) -> Result<(Self, ParamTable), RuntimeError> {
        let node = config.full_name();
        let mut p = config.params.reader(&node);
        let sfm_model = PathBuf::from(
            p.doc("The SfM model: a COLMAP sparse directory (text or binary) or a Metashape cameras XML.")
                .string_required("sfm_model")?,
        );
        let format = p
            .doc("`auto` (an .xml file is Metashape, else COLMAP), `colmap` or `metashape`.")
            .string_one_of("sfm_format", "auto", &["auto", "colmap", "metashape"])?;
        let sfm_format = match format.as_str() {
            "colmap" => SfmFormat::Colmap,
            "metashape" => SfmFormat::Metashape,
            _ if sfm_model
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("xml")) =>
            {
                SfmFormat::Metashape
            }
            _ => SfmFormat::Colmap,
        };
        let sfm_images = PathBuf::from(
            p.doc("The directory of the SfM photos (COLMAP image names, or Metashape camera labels with any image extension).")
                .string_required("sfm_images")?,
        );
        let cloud = p
            .doc("PLY point cloud in the model's frame (Metashape export); empty: the COLMAP points.")
            .string_or("sfm_point_cloud", "")?;
        let world_frame = p
            .doc("The world frame's name (tf parent of the event frame).")
            .string_or("world_frame", "world")?;
        let names = p
            .doc("Marker colours, the order of every output.")
            .string_array_or("colours.names", &[])?;
        let hue_min = p
            .doc("Lowest hue per colour (deg); above hue_max_deg the range wraps through 0.")
            .f64_array_or("colours.hue_min_deg", &[])?;
        let hue_max = p
            .doc("Highest hue per colour (deg).")
            .f64_array_or("colours.hue_max_deg", &[])?;
        let sat_min = p
            .doc("Lowest HSV saturation per colour (0-1).")
            .f64_array_or("colours.saturation_min", &[])?;
        let sat_max = p
            .doc("Highest HSV saturation per colour (0-1).")
            .f64_array_or("colours.saturation_max", &[])?;
        let val_min = p
            .doc("Lowest HSV value per colour (0-1).")
            .f64_array_or("colours.value_min", &[])?;
        let val_max = p
            .doc("Highest HSV value per colour (0-1).")
            .f64_array_or("colours.value_max", &[])?;
        let opening_radius_px = p
            .doc("Opening radius: specks thinner than 2r+1 px are removed.")
            .usize_in("opening_radius_px", 1, 0..=20)?;
        let closing_radius_px = p
            .doc("Closing radius: holes narrower than 2r+1 px (LEDs) are filled.")
            .usize_in("closing_radius_px", 3, 0..=50)?;
        let min_area_px =
            p.doc("Smallest marker blob (px²).")
                .usize_in("min_area_px", 60, 4..=10_000_000)?;
        let max_area_fraction = p
            .doc("Largest marker blob as a fraction of the photo.")
            .f64_in("max_area_fraction", 0.1, 0.0001..=1.0)?;
        let min_fill = p.doc("Smallest blob area over bounding-box area.").f64_in(
            "min_fill",
            0.45,
            0.0..=1.0,
        )?;
        let max_aspect = p
            .doc("Largest bounding-box aspect ratio of a blob.")
            .f64_in("max_aspect", 3.0, 1.0..=100.0)?;
        let min_symmetry = p
            .doc("Smallest normalised rotational-symmetry score of a centre (-1..1).")
            .f64_in("min_symmetry", 0.2, -1.0..=1.0)?;
        let symmetry_radius_fraction = p
            .doc("Symmetry transform radius as a fraction of the blob's smaller side.")
            .f64_in("symmetry_radius_fraction", 0.45, 0.05..=2.0)?;
        let search_fraction = p
            .doc("The centre is searched within this fraction of the blob's larger side around its centroid.")
            .f64_in("search_fraction", 0.3, 0.01..=1.0)?;
        let max_candidates = p
            .doc("Candidates kept per colour and photo (largest blobs first).")
            .usize_in("max_candidates", 3, 1..=50)?;
        let centre_method = p
            .doc("Marker centre: `rings` (concentric ellipses fitted to the LED dots), `led_centroid` (mean of the LED pixels) or `symmetry` (gradient product transform maximum).")
            .string_one_of("centre_method", "rings", &["rings", "led_centroid", "symmetry"])?;
        let max_reprojection_px = p
            .doc("A view agrees with a marker position within this reprojection error.")
            .f64_in("max_reprojection_px", 3.0, 0.01..=1000.0)?;
        let min_views =
            p.doc("Fewest agreeing photos for a marker.")
                .usize_in("min_views", 3, 2..=100_000)?;
        let size_ratio_max = p
            .doc("A view agrees only if its blob's physical size is within this factor of the marker's.")
            .f64_in("size_ratio_max", 1.6, 1.0..=100.0)?;
        let min_view_fraction = p
            .doc("Marker hypotheses seen in fewer than this fraction of the best one's photos are not considered.")
            .f64_in("min_view_fraction", 0.5, 0.0..=1.0)?;
        let outlier_residual_m = p
            .doc("A marker residual above this starts the leave-one-out check (m).")
            .f64_in("outlier_residual_m", 0.03, 0.0001..=10.0)?;
        let publish_point_cloud = p
            .doc("Publish the SfM point cloud in the world frame (PointCloud2).")
            .bool_or("publish_point_cloud", true)?;
        let table = p.finish()?;
        let n = names.len();
        if n == 0 {
            return Err(start_error(
                &node,
                RegistrationError::Parameter {
                    name: "colours.names".into(),
                    problem: "no marker colours given (see launch_yaml/params/registration.yaml)"
                        .into(),
                },
            ));
        }
        for (name, values) in [
            ("colours.hue_min_deg", &hue_min),
            ("colours.hue_max_deg", &hue_max),
            ("colours.saturation_min", &sat_min),
            ("colours.saturation_max", &sat_max),
            ("colours.value_min", &val_min),
            ("colours.value_max", &val_max),
        ] {
            if values.len() != n {
                return Err(start_error(
                    &node,
                    RegistrationError::Parameter {
                        name: name.into(),
                        problem: format!("{} value(s), but colours.names has {n}", values.len()),
                    },
                ));
            }
        }
        let mut colours = Vec::with_capacity(n);
        for i in 0..n {
            let rule = ColourRule {
                name: names[i].clone(),
                hue_min_deg: hue_min[i],
                hue_max_deg: hue_max[i],
                saturation_min: sat_min[i],
                saturation_max: sat_max[i],
                value_min: val_min[i],
                value_max: val_max[i],
            };
            let ok = (0.0..=360.0).contains(&rule.hue_min_deg)
                && (0.0..=360.0).contains(&rule.hue_max_deg)
                && (0.0..=1.0).contains(&rule.saturation_min)
                && (0.0..=1.0).contains(&rule.saturation_max)
                && (0.0..=1.0).contains(&rule.value_min)
                && (0.0..=1.0).contains(&rule.value_max)
                && rule.saturation_min <= rule.saturation_max
                && rule.value_min <= rule.value_max;
            if !ok {
                return Err(start_error(
                    &node,
                    RegistrationError::Parameter {
                        name: format!("colours[{i}] ({})", rule.name),
                        problem: format!(
                            "hue [{}, {}] deg, saturation [{}, {}], value [{}, {}]: hues must be in [0, 360], saturation and value in [0, 1] with min <= max",
                            rule.hue_min_deg, rule.hue_max_deg, rule.saturation_min, rule.saturation_max, rule.value_min, rule.value_max
                        ),
                    },
                ));
            }
            colours.push(rule);
        }
        Ok((
            RegistrationConfig {
                sfm_model,
                sfm_format,
                sfm_images,
                sfm_point_cloud: (!cloud.is_empty()).then(|| PathBuf::from(cloud)),
                world_frame,
                colours,
                extraction: ExtractionParams {
                    opening_radius_px,
                    closing_radius_px,
                    min_area_px,
                    max_area_fraction,
                    min_fill,
                    max_aspect,
                    min_symmetry,
                    symmetry_radius_fraction,
                    search_fraction,
                    max_candidates,
                    centre: match centre_method.as_str() {
                        "symmetry" => CentreMethod::Symmetry,
                        "led_centroid" => CentreMethod::LedCentroid,
                        _ => CentreMethod::Rings,
                    },
                },
                limits: TriangulationLimits {
                    max_reprojection_px,
                    min_views,
                    size_ratio_max,
                    min_view_fraction,
                },
                outlier_residual_m,
                publish_point_cloud,
            },
            table,
        ))
    }
}
