//! Flowers: the manual list of `flowers.yaml`, and the merge with detected flower heads.
//!
//! `flowers.yaml` (DESIGN.md §2.6) is either a list `[{id, position: [x, y, z],
//! species}]` in the SfM model's units, or a mapping `{units: m | sfm, flowers: [...]}`.

use serde::Deserialize;

/// Where a flower comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowerSource {
    /// `flowers.yaml`.
    Manual,
    /// Detected in the SfM point cloud.
    Detected,
}

/// A flower head in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowerSite {
    pub id: u32,
    pub species: String,
    pub source: FlowerSource,
    /// World frame (m).
    pub position_m: [f64; 3],
    /// SfM points of a detected cluster (0 for manual flowers).
    pub support_points: u32,
}

/// The units of positions in a flowers file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowerUnits {
    /// The SfM model's units (divided by the registration's scale).
    Sfm,
    /// Metres in the world frame.
    Metres,
}

/// The parsed `flowers.yaml`.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowerList {
    pub units: FlowerUnits,
    /// `(id, position in `units`, species)`.
    pub flowers: Vec<(u32, [f64; 3], String)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    id: u32,
    position: [f64; 3],
    #[serde(default)]
    species: String,
}

/// The map form, `{units: m, flowers: [...]}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    #[serde(default)]
    units: Option<String>,
    flowers: Vec<Entry>,
}

/// What the file must hold, for error messages.
const EXPECTED: &str =
    "expected a list of {id, position: [x, y, z], species} or {units: m, flowers: [...]}";

/// Reads the text of a flowers file; `Err` says what is wrong (the caller adds the path).
pub fn parse_flowers(text: &str) -> Result<FlowerList, String> {
    // Read as YAML first and then as the form it has, so that a wrong entry is reported
    // as itself (an untagged enum would only say that no form matched).
    let value: serde_yaml::Value =
        serde_yaml::from_str(text).map_err(|e| format!("{e} ({EXPECTED})"))?;
    let (units, entries) = match value {
        serde_yaml::Value::Null => return Err(format!("the file is empty ({EXPECTED})")),
        serde_yaml::Value::Sequence(_) => {
            let entries: Vec<Entry> =
                serde_yaml::from_value(value).map_err(|e| format!("{e} ({EXPECTED})"))?;
            (FlowerUnits::Sfm, entries)
        }
        serde_yaml::Value::Mapping(_) => {
            let MapFile { units, flowers } =
                serde_yaml::from_value(value).map_err(|e| format!("{e} ({EXPECTED})"))?;
            let units = match units.as_deref() {
                None | Some("sfm") => FlowerUnits::Sfm,
                Some("m") => FlowerUnits::Metres,
                Some(other) => {
                    return Err(format!("units: {other:?} is not one of \"m\", \"sfm\""))
                }
            };
            (units, flowers)
        }
        other => {
            return Err(format!(
                "found {} ({EXPECTED})",
                serde_yaml::to_string(&other).unwrap_or_default().trim_end()
            ))
        }
    };
    let mut flowers = Vec::with_capacity(entries.len());
    for entry in entries {
        if !entry.position.iter().all(|c| c.is_finite()) {
            return Err(format!(
                "flower {}: position {:?} is not finite",
                entry.id, entry.position
            ));
        }
        if flowers.iter().any(|(id, _, _)| *id == entry.id) {
            return Err(format!("flower id {} appears twice", entry.id));
        }
        flowers.push((entry.id, entry.position, entry.species));
    }
    Ok(FlowerList { units, flowers })
}

impl FlowerList {
    /// The flowers in the world frame, positions divided by `sfm_units_per_m` when the
    /// file is in SfM units.
    pub fn to_world(&self, sfm_units_per_m: f64) -> Vec<FlowerSite> {
        let divisor = match self.units {
            FlowerUnits::Sfm => sfm_units_per_m,
            FlowerUnits::Metres => 1.0,
        };
        self.flowers
            .iter()
            .map(|(id, p, species)| FlowerSite {
                id: *id,
                species: species.clone(),
                source: FlowerSource::Manual,
                position_m: [p[0] / divisor, p[1] / divisor, p[2] / divisor],
                support_points: 0,
            })
            .collect()
    }
}

/// Merges detected flower heads into the manual list: manual flowers win, so a
/// detection within `merge_radius_m` of a manual flower is dropped; the other
/// detections get ids after the largest manual id, in their given order. Returns the
/// flowers sorted by id and the number of detections dropped.
pub fn merge_flowers(
    manual: Vec<FlowerSite>,
    detected: Vec<FlowerSite>,
    merge_radius_m: f64,
) -> (Vec<FlowerSite>, usize) {
    let mut next_id = manual.iter().map(|f| f.id + 1).max().unwrap_or(0);
    let mut merged = manual;
    let manual_count = merged.len();
    let mut dropped = 0;
    for mut flower in detected {
        let near_manual = merged[..manual_count]
            .iter()
            .any(|m| super::tracks::distance(&m.position_m, &flower.position_m) <= merge_radius_m);
        if near_manual {
            dropped += 1;
            continue;
        }
        flower.id = next_id;
        flower.source = FlowerSource::Detected;
        next_id += 1;
        merged.push(flower);
    }
    merged.sort_by_key(|f| f.id);
    (merged, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_layouts_parse_and_scale() {
        let list =
            parse_flowers("- {id: 3, position: [2.0, -4.0, 6.0], species: clover}\n").unwrap();
        assert_eq!(list.units, FlowerUnits::Sfm);
        let world = list.to_world(2.0);
        assert_eq!(world[0].position_m, [1.0, -2.0, 3.0]);
        let metric =
            parse_flowers("units: m\nflowers:\n  - {id: 1, position: [2.0, 0, 1]}\n").unwrap();
        assert_eq!(metric.to_world(2.0)[0].position_m, [2.0, 0.0, 1.0]);
    }

    #[test]
    fn bad_files_say_why() {
        assert!(parse_flowers("- {id: 1, position: [1, 2]}")
            .unwrap_err()
            .contains("expected a list"));
        assert!(parse_flowers("units: ft\nflowers: []")
            .unwrap_err()
            .contains("\"ft\""));
        let twice = "- {id: 1, position: [0, 0, 0]}\n- {id: 1, position: [1, 0, 0]}\n";
        assert!(parse_flowers(twice).unwrap_err().contains("appears twice"));
        assert!(parse_flowers("- {id: 1, position: [.nan, 0, 0]}")
            .unwrap_err()
            .contains("not finite"));
    }

    #[test]
    fn empty_files_wrong_entries_and_typos_are_named() {
        let empty = parse_flowers("").unwrap_err();
        assert!(empty.contains("the file is empty"), "{empty}");
        // The wrong entry itself, not "no variant of an untagged enum".
        let short = parse_flowers(
            "- {id: 1, position: [0, 0, 0]}
- {id: 2, position: [1, 2]}
",
        )
        .unwrap_err();
        assert!(short.contains("invalid length 2"), "{short}");
        assert!(!short.contains("untagged"), "{short}");
        // `unit: m` would otherwise be ignored and metres read as SfM units.
        let typo = parse_flowers(
            "unit: m
flowers: []
",
        )
        .unwrap_err();
        assert!(typo.contains("unknown field `unit`"), "{typo}");
        let scalar = parse_flowers("42").unwrap_err();
        assert!(scalar.contains("found 42"), "{scalar}");
    }

    #[test]
    fn manual_wins_and_detections_get_new_ids() {
        let site = |id, x| FlowerSite {
            id,
            species: "s".into(),
            source: FlowerSource::Manual,
            position_m: [x, 0.0, 0.0],
            support_points: 0,
        };
        let manual = vec![site(4, 0.0), site(9, 1.0)];
        let detected = vec![site(0, 0.02), site(0, 2.0), site(0, 3.0)];
        let (merged, dropped) = merge_flowers(manual, detected, 0.05);
        assert_eq!(dropped, 1);
        let ids: Vec<u32> = merged.iter().map(|f| f.id).collect();
        assert_eq!(ids, vec![4, 9, 10, 11]);
        assert_eq!(
            merged[0].position_m,
            [0.0, 0.0, 0.0],
            "the manual position is kept"
        );
        assert_eq!(merged[2].source, FlowerSource::Detected);
    }
}
