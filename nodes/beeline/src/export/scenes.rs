//! The figures of a run (figures/*.png), after the paper's Figs. 13-16: every 3D insect
//! point over the scene (13a), the fitted curves (13b), one insect's flower sequence
//! (14/15) and all visitors of one flower (16), each seen from above and obliquely, then
//! altitude and speed over time. Which insect and which flower are chosen is a rule on
//! the data (most visits, ties to the lowest id), so the figures are reproducible.

use super::figures::{
    scene_png, series_colour, time_series_png, Colouring, Curve, FlowerMark, Scene, TrackSeries,
    View,
};
use super::ply::ColouredPoint;
use beeline_msgs::visits::VisitSummary;
use std::collections::BTreeMap;

/// A figure: file name under the run directory, caption, PNG bytes.
pub type Figure = (String, String, Vec<u8>);

/// A quantity over time per trajectory: (trajectory id, (t_s, value) samples).
pub type Series = [(u32, Vec<(f64, f64)>)];

/// What the figures are drawn from, all in the world frame (m), times in s from the start
/// of the measurement.
pub struct FigureInput<'a> {
    pub cloud: &'a [ColouredPoint],
    pub tracks: &'a [TrackSeries],
    /// Every 3D insect point of stereo_depth.
    pub points: &'a [(f64, [f64; 3])],
    pub visits: Option<&'a VisitSummary>,
    /// Altitude over time per trajectory, and its axis label.
    pub altitude: (&'a Series, &'a str),
    pub speed: &'a Series,
}

fn time_range(samples: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    samples
        .filter(|t| t.is_finite())
        .fold(None, |r, t| match r {
            None => Some((t, t)),
            Some((a, b)) => Some((f64::min(a, t), f64::max(b, t))),
        })
}

/// The trajectory with the most visits (ties: the most distinct flowers, then the lowest
/// id), with its visits in time order as (flower id, t_enter_s).
pub fn busiest_visitor(summary: &VisitSummary) -> Option<(u32, Vec<(u32, f64)>)> {
    let mut by_track: BTreeMap<u32, Vec<(u32, f64)>> = BTreeMap::new();
    for v in &summary.visits {
        by_track
            .entry(v.trajectory_id)
            .or_default()
            .push((v.flower_id, v.t_enter_s));
    }
    let distinct = |visits: &[(u32, f64)]| {
        let mut ids: Vec<u32> = visits.iter().map(|v| v.0).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    };
    let (&id, visits) = by_track.iter().max_by(|(a_id, a), (b_id, b)| {
        (a.len(), distinct(a))
            .cmp(&(b.len(), distinct(b)))
            .then(b_id.cmp(a_id))
    })?;
    let mut visits = visits.clone();
    visits.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    Some((id, visits))
}

/// The flower with the most visits (ties: the lowest id), and its visitors' ids in order
/// of their first visit.
pub fn busiest_flower(summary: &VisitSummary) -> Option<(u32, Vec<u32>)> {
    let mut by_flower: BTreeMap<u32, Vec<(f64, u32)>> = BTreeMap::new();
    for v in &summary.visits {
        by_flower
            .entry(v.flower_id)
            .or_default()
            .push((v.t_enter_s, v.trajectory_id));
    }
    let (&id, visits) = by_flower
        .iter()
        .max_by(|(a_id, a), (b_id, b)| a.len().cmp(&b.len()).then(b_id.cmp(a_id)))?;
    let mut visits = visits.clone();
    visits.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut visitors: Vec<u32> = Vec::new();
    for (_, track) in visits {
        if !visitors.contains(&track) {
            visitors.push(track);
        }
    }
    Some((id, visitors))
}

fn plain_flowers(summary: Option<&VisitSummary>) -> Vec<FlowerMark> {
    summary
        .map(|s| {
            s.flowers
                .iter()
                .map(|f| FlowerMark {
                    position: [f.position.x, f.position.y, f.position.z],
                    label: format!("{}", f.id),
                    highlighted: false,
                    ring_radius_m: None,
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Light grey for context curves.
const CONTEXT_GREY: [u8; 3] = [170, 170, 170];

fn curve(track: &TrackSeries, label: String, colouring: Colouring) -> Curve {
    Curve {
        label,
        samples: track.samples.clone(),
        colouring,
    }
}

/// Fig. 14/15: the busiest visitor's path coloured by its own time, its flowers numbered
/// in visit order; the other trajectories in grey.
fn sequence_scene<'a>(input: &FigureInput<'a>) -> Scene<'a> {
    let chosen = input.visits.and_then(busiest_visitor);
    let mut scene = Scene {
        cloud: input.cloud,
        flowers: plain_flowers(input.visits),
        ..Scene::default()
    };
    let Some((id, visits)) = chosen else {
        scene.title = "FLOWER SEQUENCE".into();
        scene.note = Some("NO FLOWER VISITS IN THIS RUN".into());
        scene.curves = input
            .tracks
            .iter()
            .map(|t| curve(t, t.id.to_string(), Colouring::Fixed(CONTEXT_GREY)))
            .collect();
        return scene;
    };
    let track = input.tracks.iter().find(|t| t.id == id);
    scene.title = format!("FLOWER SEQUENCE OF TRACK {id}: {} VISITS", visits.len());
    for t in input.tracks.iter().filter(|t| t.id != id) {
        scene
            .curves
            .push(curve(t, String::new(), Colouring::Fixed(CONTEXT_GREY)));
    }
    if let Some(track) = track {
        scene.time_range_s = time_range(track.samples.iter().map(|s| s.0));
        scene
            .curves
            .push(curve(track, format!("TRACK {id}"), Colouring::Time));
    }
    if let Some(summary) = input.visits {
        for (flower_id, mark) in summary.flowers.iter().zip(scene.flowers.iter_mut()) {
            let order: Vec<String> = visits
                .iter()
                .enumerate()
                .filter(|(_, v)| v.0 == flower_id.id)
                .map(|(k, _)| (k + 1).to_string())
                .collect();
            if !order.is_empty() {
                mark.highlighted = true;
                mark.label = order.join(",");
            }
        }
    }
    scene
}

/// Fig. 16: every visitor of the busiest flower, one colour each, the visit radius drawn.
fn visitors_scene<'a>(input: &FigureInput<'a>) -> Scene<'a> {
    let chosen = input.visits.and_then(busiest_flower);
    let mut scene = Scene {
        cloud: input.cloud,
        flowers: plain_flowers(input.visits),
        ..Scene::default()
    };
    let (Some((flower_id, visitors)), Some(summary)) = (chosen, input.visits) else {
        scene.title = "VISITORS OF A FLOWER".into();
        scene.note = Some("NO FLOWER VISITS IN THIS RUN".into());
        scene.curves = input
            .tracks
            .iter()
            .map(|t| curve(t, t.id.to_string(), Colouring::Fixed(CONTEXT_GREY)))
            .collect();
        return scene;
    };
    let visit_count = summary
        .visits
        .iter()
        .filter(|v| v.flower_id == flower_id)
        .count();
    let species = summary
        .flowers
        .iter()
        .find(|f| f.id == flower_id)
        .map(|f| f.species.clone())
        .unwrap_or_default();
    scene.title = format!("VISITORS OF FLOWER {flower_id} ({species}): {visit_count} VISITS");
    for (index, id) in visitors.iter().enumerate() {
        if let Some(track) = input.tracks.iter().find(|t| t.id == *id) {
            let colour = series_colour(index);
            scene
                .curves
                .push(curve(track, id.to_string(), Colouring::Fixed(colour)));
            scene.legend.push((format!("TRACK {id}"), colour));
        }
    }
    for (flower, mark) in summary.flowers.iter().zip(scene.flowers.iter_mut()) {
        if flower.id == flower_id {
            mark.highlighted = true;
            mark.label = format!("FLOWER {flower_id}");
            mark.ring_radius_m = (summary.radius_m.is_finite() && summary.radius_m > 0.0)
                .then_some(summary.radius_m);
        }
    }
    scene
}

/// Every figure, in report order.
pub fn figures(input: &FigureInput<'_>) -> Vec<Figure> {
    let all_times = time_range(
        input.points.iter().map(|p| p.0).chain(
            input
                .tracks
                .iter()
                .flat_map(|t| t.samples.iter().map(|s| s.0)),
        ),
    );
    let points = Scene {
        title: "ALL 3D INSECT POINTS OVER THE SCENE".into(),
        cloud: input.cloud,
        points: input.points,
        flowers: plain_flowers(input.visits),
        time_range_s: all_times,
        ..Scene::default()
    };
    let curves = Scene {
        title: "FITTED TRAJECTORY CURVES".into(),
        cloud: input.cloud,
        curves: input
            .tracks
            .iter()
            .map(|t| curve(t, t.id.to_string(), Colouring::Time))
            .collect(),
        flowers: plain_flowers(input.visits),
        time_range_s: all_times,
        ..Scene::default()
    };
    let sequence = sequence_scene(input);
    let visitors = visitors_scene(input);
    let mut out = Vec::new();
    for (stem, scene, caption) in [
        (
            "fig13a_points",
            &points,
            "Every 3D insect point of stereo depth over the faded SfM cloud, coloured by time (cf. the paper's Fig. 13a); flowers as pink dots",
        ),
        (
            "fig13b_curves",
            &curves,
            "The fitted trajectory curves, coloured by time, labelled with their id (cf. Fig. 13b)",
        ),
        (
            "fig14_sequence",
            &sequence,
            "The trajectory with the most flower visits, coloured by its own time; its flowers numbered in visit order, other trajectories grey (cf. Figs. 14/15)",
        ),
        (
            "fig16_visitors",
            &visitors,
            "All visitors of the most visited flower, one colour per trajectory; the circle is the visit radius (cf. Fig. 16)",
        ),
    ] {
        for (view, suffix, how) in [
            (View::Top, "top", "seen from above"),
            (View::Oblique, "oblique", "oblique orthographic view"),
        ] {
            out.push((
                format!("figures/{stem}_{suffix}.png"),
                format!("{caption}; {how}."),
                scene_png(scene, view),
            ));
        }
    }
    let (altitude, altitude_label) = input.altitude;
    out.push((
        "figures/altitude.png".into(),
        "Altitude of each trajectory over time (label: trajectory id).".into(),
        time_series_png(altitude, "ALTITUDE OVER TIME", altitude_label),
    ));
    out.push((
        "figures/speed.png".into(),
        "Speed of each trajectory over time, from consecutive resampled points.".into(),
        time_series_png(input.speed, "SPEED OVER TIME", "SPEED (M/S)"),
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use beeline_msgs::visits::FlowerVisit;

    fn visit(flower_id: u32, trajectory_id: u32, t_enter_s: f64) -> FlowerVisit {
        FlowerVisit {
            flower_id,
            trajectory_id,
            t_enter_s,
            t_exit_s: t_enter_s + 0.5,
            duration_s: 0.5,
        }
    }

    #[test]
    fn the_busiest_visitor_and_flower_follow_the_counts_then_the_lowest_id() {
        let summary = VisitSummary {
            visits: vec![
                visit(2, 5, 0.5),
                visit(1, 7, 1.0),
                visit(2, 7, 2.0),
                visit(1, 5, 3.0),
                visit(1, 9, 4.0),
            ],
            ..VisitSummary::default()
        };
        // Tracks 5 and 7 both visit two distinct flowers twice: the lower id wins.
        let (id, visits) = busiest_visitor(&summary).unwrap();
        assert_eq!(id, 5);
        assert_eq!(visits.iter().map(|v| v.0).collect::<Vec<_>>(), vec![2, 1]);
        // Flower 1 has three visits, its visitors in order of their first visit.
        assert_eq!(busiest_flower(&summary), Some((1, vec![7, 5, 9])));
        assert_eq!(busiest_flower(&VisitSummary::default()), None);
    }

    #[test]
    fn every_figure_is_written_even_without_visits() {
        let tracks = vec![TrackSeries {
            id: 1,
            samples: (0..20)
                .map(|i| (i as f64 * 0.1, [i as f64 * 0.02, 0.1, 0.3]))
                .collect(),
        }];
        let points: Vec<(f64, [f64; 3])> = tracks[0].samples.clone();
        let figures = figures(&FigureInput {
            cloud: &[],
            tracks: &tracks,
            points: &points,
            visits: None,
            altitude: (&[], "Z (M)"),
            speed: &[],
        });
        assert_eq!(figures.len(), 10);
        for (name, _, png) in &figures {
            assert!(name.starts_with("figures/") && name.ends_with(".png"));
            assert!(image::load_from_memory(png).is_ok(), "{name}");
        }
    }
}
