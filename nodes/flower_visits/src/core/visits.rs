//! Visits: the stretches of a trajectory inside a sphere around a flower, with
//! hysteresis.
//!
//! A trajectory is inside while its distance to the centre is at most the radius. A
//! visit starts where the curve crosses into the sphere and ends where it crosses out
//! again for longer than the hysteresis; a shorter excursion (an insect hovering on
//! the boundary) belongs to the visit. Crossing times are interpolated on the segment
//! between the last sample outside and the first inside (linear motion between the
//! resampled points), so they do not depend on the sample spacing; a trajectory that
//! starts (ends) inside enters (leaves) at its first (last) sample.
//!
//! Across trajectories: an insect that sits still on a flower makes no events, so the
//! tracker ends its trajectory there and starts a new one when it flies off. A visit whose
//! trajectory ends inside the sphere and a later visit whose trajectory starts inside it,
//! at most `rejoin_gap_s` after, are one visit ([`join_unseen_stays`]).

use super::tracks::Track;

/// One visit of a trajectory to a sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Visit {
    pub flower_id: u32,
    pub trajectory_id: u32,
    pub t_enter_s: f64,
    pub t_exit_s: f64,
}

impl Visit {
    /// `t_exit_s - t_enter_s`.
    pub fn duration_s(&self) -> f64 {
        self.t_exit_s - self.t_enter_s
    }

    /// Whether the visit overlaps `[from_s, to_s]`.
    pub fn overlaps(&self, from_s: f64, to_s: f64) -> bool {
        self.t_exit_s >= from_s && self.t_enter_s <= to_s
    }
}

/// The sphere a visit is counted in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    pub centre_m: [f64; 3],
    pub radius_m: f64,
}

/// The parameter along segment `a → b` (0 at `a`, 1 at `b`) where it crosses the
/// sphere's surface, for `a` and `b` on different sides; `None` if it does not (then
/// the caller keeps the sample time).
fn crossing(a: &[f64; 3], b: &[f64; 3], sphere: &Sphere) -> Option<f64> {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let f = [
        a[0] - sphere.centre_m[0],
        a[1] - sphere.centre_m[1],
        a[2] - sphere.centre_m[2],
    ];
    let qa = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let qb = 2.0 * (f[0] * d[0] + f[1] * d[1] + f[2] * d[2]);
    let qc = f[0] * f[0] + f[1] * f[1] + f[2] * f[2] - sphere.radius_m * sphere.radius_m;
    let disc = qb * qb - 4.0 * qa * qc;
    if qa <= 0.0 || disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    [(-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)]
        .into_iter()
        .find(|s| (0.0..=1.0).contains(s))
}

fn time_at(track: &Track, i: usize, j: usize, sphere: &Sphere) -> Option<f64> {
    let s = crossing(&track.position_m[i], &track.position_m[j], sphere)?;
    Some(track.t_s[i] + s * (track.t_s[j] - track.t_s[i]))
}

/// The visits of `track` to `sphere` (labelled `flower_id`), in time order, from the
/// ascending indices of its points inside the sphere (`inside`, as the index finds
/// them), with excursions up to `hysteresis_s` merged into the visit.
pub fn segment_visits(
    track: &Track,
    inside: &[usize],
    sphere: &Sphere,
    hysteresis_s: f64,
    flower_id: u32,
) -> Vec<Visit> {
    let n = track.len();
    let mut visits: Vec<Visit> = Vec::new();
    let mut k = 0;
    while k < inside.len() {
        // One run of consecutive samples inside: first..=last.
        let first = inside[k];
        let mut last = first;
        while k + 1 < inside.len() && inside[k + 1] == last + 1 {
            k += 1;
            last = inside[k];
        }
        k += 1;
        let enter = if first > 0 {
            time_at(track, first - 1, first, sphere).unwrap_or(track.t_s[first])
        } else {
            track.t_s[first]
        };
        let exit = if last + 1 < n {
            time_at(track, last, last + 1, sphere).unwrap_or(track.t_s[last])
        } else {
            track.t_s[last]
        };
        match visits.last_mut() {
            Some(previous) if enter - previous.t_exit_s <= hysteresis_s => {
                previous.t_exit_s = exit;
            }
            _ => visits.push(Visit {
                flower_id,
                trajectory_id: track.id,
                t_enter_s: enter,
                t_exit_s: exit,
            }),
        }
    }
    visits
}

/// Default of `rejoin_gap_s` (s): a feeding insect sits on a flower for seconds (the
/// simulator's small preset loses hovering insects for 0.5–0.9 s at a flower), while
/// another insect landing on the same flower within 5 s of the first one's last event is
/// rare at the paper's visit rates.
pub const DEFAULT_REJOIN_GAP_S: f64 = 5.0;

/// A visit, and whether its trajectory begins (ends) inside the sphere: where the
/// cameras found (lost) the insect at the flower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenVisit {
    pub visit: Visit,
    pub from_track_start: bool,
    pub to_track_end: bool,
}

/// The visits of [`segment_visits`] with their [`SeenVisit`] flags (`inside` as given to
/// it).
pub fn seen_visits(track: &Track, inside: &[usize], visits: Vec<Visit>) -> Vec<SeenVisit> {
    let count = visits.len();
    let starts_inside = inside.first() == Some(&0);
    let ends_inside = inside.last().is_some_and(|&i| i + 1 == track.len());
    visits
        .into_iter()
        .enumerate()
        .map(|(k, visit)| SeenVisit {
            visit,
            from_track_start: k == 0 && starts_inside,
            to_track_end: k + 1 == count && ends_inside,
        })
        .collect()
}

/// Visits to one sphere, with each visit that ends with its trajectory joined to the
/// next visit (of another trajectory) that begins with its trajectory inside the same
/// sphere, at most `rejoin_gap_s` later and not before; the joined visit keeps the first
/// trajectory's id. When several wait, the one lost last is taken (ties: the earlier
/// visit). `rejoin_gap_s` 0 joins nothing. Returned in order of entry.
pub fn join_unseen_stays(mut visits: Vec<SeenVisit>, rejoin_gap_s: f64) -> Vec<Visit> {
    visits.sort_by(|a, b| {
        a.visit
            .t_enter_s
            .total_cmp(&b.visit.t_enter_s)
            .then(a.visit.trajectory_id.cmp(&b.visit.trajectory_id))
    });
    let mut out: Vec<Visit> = Vec::with_capacity(visits.len());
    // Visits (index into `out`) whose insect was lost inside: (index, lost at, trajectory).
    let mut waiting: Vec<(usize, f64, u32)> = Vec::new();
    for v in visits {
        let joined = if rejoin_gap_s > 0.0 && v.from_track_start {
            let enter = v.visit.t_enter_s;
            waiting
                .iter()
                .enumerate()
                .filter(|(_, &(_, lost, id))| {
                    id != v.visit.trajectory_id && lost <= enter && enter - lost <= rejoin_gap_s
                })
                .max_by(|(_, a), (_, b)| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
                .map(|(w, _)| w)
        } else {
            None
        };
        let at = match joined {
            Some(w) => {
                let (at, _, _) = waiting.swap_remove(w);
                out[at].t_exit_s = out[at].t_exit_s.max(v.visit.t_exit_s);
                at
            }
            None => {
                out.push(v.visit);
                out.len() - 1
            }
        };
        if v.to_track_end {
            waiting.push((at, v.visit.t_exit_s, v.visit.trajectory_id));
        }
    }
    out
}

/// The indices of the points of `track` inside `sphere`, by brute force (what the
/// index answers, for tests and for single trajectories).
pub fn inside_indices(track: &Track, sphere: &Sphere) -> Vec<usize> {
    let r2 = sphere.radius_m * sphere.radius_m;
    track
        .position_m
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            let d2: f64 = (0..3).map(|k| (p[k] - sphere.centre_m[k]).powi(2)).sum();
            d2 <= r2
        })
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(
        trajectory_id: u32,
        enter: f64,
        exit: f64,
        from_start: bool,
        to_end: bool,
    ) -> SeenVisit {
        SeenVisit {
            visit: Visit {
                flower_id: 7,
                trajectory_id,
                t_enter_s: enter,
                t_exit_s: exit,
            },
            from_track_start: from_start,
            to_track_end: to_end,
        }
    }

    fn spans(visits: &[Visit]) -> Vec<(u32, f64, f64)> {
        visits
            .iter()
            .map(|v| (v.trajectory_id, v.t_enter_s, v.t_exit_s))
            .collect()
    }

    #[test]
    fn an_insect_lost_and_found_inside_the_sphere_makes_one_visit() {
        // 1 is lost inside at 1.0 s, 2 found inside at 1.8 s and lost at 2.5 s, 3 found
        // at 4.0 s: one visit from 0.5 s to 4.6 s, under 1's id. Times are sums of
        // exactly representable values, so they compare exactly.
        let visits = vec![
            seen(3, 4.0, 4.6, true, false),
            seen(1, 0.5, 1.0, false, true),
            seen(2, 1.8, 2.5, true, true),
        ];
        assert_eq!(
            spans(&join_unseen_stays(visits.clone(), 2.0)),
            vec![(1, 0.5, 4.6)]
        );
        // Gaps longer than rejoin_gap_s, or joining switched off, leave them apart.
        assert_eq!(
            spans(&join_unseen_stays(visits.clone(), 1.0)),
            vec![(1, 0.5, 2.5), (3, 4.0, 4.6)]
        );
        assert_eq!(join_unseen_stays(visits, 0.0).len(), 3);
    }

    #[test]
    fn visits_that_leave_or_arrive_in_flight_or_overlap_are_not_joined() {
        let cases = [
            // The first flies out (not lost inside).
            vec![
                seen(1, 0.5, 1.0, false, false),
                seen(2, 1.5, 2.0, true, false),
            ],
            // The second flies in (its trajectory began outside).
            vec![
                seen(1, 0.5, 1.0, false, true),
                seen(2, 1.5, 2.0, false, false),
            ],
            // The second was already seen before the first was lost: two insects.
            vec![
                seen(1, 0.5, 1.0, false, true),
                seen(2, 0.9, 2.0, true, false),
            ],
        ];
        for visits in cases {
            assert_eq!(
                join_unseen_stays(visits.clone(), 5.0).len(),
                2,
                "{visits:?}"
            );
        }
        // Two lost inside, one found: it continues the one lost last.
        let joined = join_unseen_stays(
            vec![
                seen(1, 0.0, 1.0, false, true),
                seen(2, 0.5, 1.5, false, true),
                seen(3, 2.0, 3.0, true, false),
            ],
            5.0,
        );
        assert_eq!(spans(&joined), vec![(1, 0.0, 1.0), (2, 0.5, 3.0)]);
    }

    #[test]
    fn the_flags_mark_trajectories_that_begin_or_end_inside() {
        let track = Track {
            id: 4,
            t_s: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            position_m: vec![[0.0; 3]; 5],
            speed_m_s: vec![0.0; 5],
            first_point: 0,
        };
        let visits = |n: usize| {
            (0..n)
                .map(|k| Visit {
                    flower_id: 1,
                    trajectory_id: 4,
                    t_enter_s: k as f64,
                    t_exit_s: k as f64 + 0.5,
                })
                .collect::<Vec<_>>()
        };
        let flags = |inside: &[usize], n: usize| {
            seen_visits(&track, inside, visits(n))
                .iter()
                .map(|v| (v.from_track_start, v.to_track_end))
                .collect::<Vec<_>>()
        };
        assert_eq!(flags(&[0, 1, 3, 4], 2), vec![(true, false), (false, true)]);
        assert_eq!(flags(&[1, 2], 1), vec![(false, false)]);
        assert_eq!(flags(&[0, 1, 2, 3, 4], 1), vec![(true, true)]);
    }

    /// Interpolated crossings on straight segments are exact up to rounding.
    const CROSSING_TOLERANCE_S: f64 = 1e-9;

    fn track_along_x(xs: &[f64], dt_s: f64) -> Track {
        Track {
            id: 7,
            t_s: (0..xs.len()).map(|i| i as f64 * dt_s).collect(),
            position_m: xs.iter().map(|&x| [x, 0.0, 0.0]).collect(),
            speed_m_s: vec![0.0; xs.len()],
            first_point: 0,
        }
    }

    const UNIT: Sphere = Sphere {
        centre_m: [0.0, 0.0, 0.0],
        radius_m: 1.0,
    };

    #[test]
    fn a_straight_pass_enters_and_leaves_at_the_surface() {
        // x = -3, -1.5, 0, 1.5, 3 at 1 s steps: crosses x = -1 at t = 4/3, x = 1 at 8/3.
        let track = track_along_x(&[-3.0, -1.5, 0.0, 1.5, 3.0], 1.0);
        let visits = segment_visits(&track, &inside_indices(&track, &UNIT), &UNIT, 0.0, 3);
        assert_eq!(visits.len(), 1);
        assert!((visits[0].t_enter_s - 4.0 / 3.0).abs() < CROSSING_TOLERANCE_S);
        assert!((visits[0].t_exit_s - 8.0 / 3.0).abs() < CROSSING_TOLERANCE_S);
        assert_eq!((visits[0].flower_id, visits[0].trajectory_id), (3, 7));
    }

    #[test]
    fn hysteresis_merges_a_short_excursion_only() {
        // Inside, out for one sample (at 1.1 m: outside for ~0.18 s), inside again.
        let xs = [0.0, 1.1, 0.0, 0.0, 5.0, 5.0, 5.0, 0.0];
        let track = track_along_x(&xs, 1.0);
        let inside = inside_indices(&track, &UNIT);
        let merged = segment_visits(&track, &inside, &UNIT, 1.0, 0);
        // The second excursion (x = 5 for 3 samples) is out for ~3.6 s > 1 s.
        assert_eq!(merged.len(), 2);
        let split = segment_visits(&track, &inside, &UNIT, 0.1, 0);
        assert_eq!(split.len(), 3);
        // Starting and ending inside: the first and last samples.
        assert_eq!(merged[0].t_enter_s, 0.0);
        assert_eq!(merged[1].t_exit_s, 7.0);
    }

    #[test]
    fn no_points_inside_means_no_visit() {
        let track = track_along_x(&[3.0, 4.0], 1.0);
        assert!(segment_visits(&track, &[], &UNIT, 1.0, 0).is_empty());
    }

    #[test]
    fn overlap_is_inclusive() {
        let v = Visit {
            flower_id: 0,
            trajectory_id: 0,
            t_enter_s: 1.0,
            t_exit_s: 2.0,
        };
        assert!(v.overlaps(2.0, 3.0) && v.overlaps(0.0, 1.0) && v.overlaps(1.2, 1.8));
        assert!(!v.overlaps(2.1, 3.0) && !v.overlaps(0.0, 0.9));
    }
}
