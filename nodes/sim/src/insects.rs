//! Insect flights: smooth 3D curves between flowers at a constant cruising speed, with
//! hovering above or landing on each flower for a while; sampled at the truth rate.

use crate::error::Result;
use crate::params::SceneParams;
use crate::rig::Rig;
use crate::rng::SimRng;
use crate::scene::{perpendicular, Plant};
use crate::world::World;
use nalgebra::{Point3, Vector3};
use std::f64::consts::TAU;

/// Points per Bézier flight used for the arc-length table.
const ARC_TABLE_POINTS: usize = 400;

/// What an insect does during a span of its trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Cruising between places at constant speed.
    Flight,
    /// Hovering above a flower (index into `World::flowers`).
    Hover(usize),
    /// Sitting on a flower (moves with its sway).
    Landed(usize),
}

/// One insect's whole presence in the measurement recording.
#[derive(Debug, Clone, PartialEq)]
pub struct InsectFlight {
    /// Trajectory id (also the source id in the event labels).
    pub id: u32,
    /// Body diameter, metres.
    pub size_m: f64,
    /// Time of `positions_m[0]`, seconds from the measurement start.
    pub start_s: f64,
    /// Sample interval, seconds.
    pub dt_s: f64,
    /// Positions, world frame, metres.
    pub positions_m: Vec<Point3<f64>>,
    /// Phase of each sample.
    pub phases: Vec<Phase>,
    /// Cruising speed of each flight, m/s (for the sanity checks).
    pub cruise_speeds_mps: Vec<f64>,
}

/// One stay of an insect at a flower: a maximal run of samples hovering above it or
/// sitting on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stay {
    /// Flower index (`World::flowers`).
    pub flower: usize,
    /// Sitting on the flower (moving with its sway) rather than hovering above it.
    pub landed: bool,
    /// Times of the first and the last sample of the run, seconds.
    pub start_s: f64,
    pub end_s: f64,
}

impl InsectFlight {
    /// Position at `t_s` (linear between samples), `None` outside the trajectory.
    pub fn position_at(&self, t_s: f64) -> Option<Point3<f64>> {
        let f = (t_s - self.start_s) / self.dt_s;
        if f < 0.0 || self.positions_m.is_empty() {
            return None;
        }
        let i = f.floor() as usize;
        if i + 1 >= self.positions_m.len() {
            return (i + 1 == self.positions_m.len()).then(|| self.positions_m[i]);
        }
        let w = f - i as f64;
        Some(self.positions_m[i] + (self.positions_m[i + 1] - self.positions_m[i]) * w)
    }

    /// Time of sample `i`, seconds.
    pub fn time_s(&self, i: usize) -> f64 {
        self.start_s + i as f64 * self.dt_s
    }

    /// The stays at flowers, in time order.
    pub fn stays(&self) -> Vec<Stay> {
        let mut stays: Vec<Stay> = Vec::new();
        let mut previous = Phase::Flight;
        for (i, &phase) in self.phases.iter().enumerate() {
            let t = self.time_s(i);
            let (flower, landed) = match phase {
                Phase::Flight => {
                    previous = phase;
                    continue;
                }
                Phase::Hover(f) => (f, false),
                Phase::Landed(f) => (f, true),
            };
            match stays.last_mut() {
                Some(stay) if phase == previous => stay.end_s = t,
                _ => stays.push(Stay {
                    flower,
                    landed,
                    start_s: t,
                    end_s: t,
                }),
            }
            previous = phase;
        }
        stays
    }
}

struct Builder {
    flight: InsectFlight,
    end_s: f64,
}

impl Builder {
    fn now_s(&self) -> f64 {
        self.flight.time_s(self.flight.positions_m.len())
    }
    fn full(&self) -> bool {
        self.now_s() > self.end_s
    }
    fn last(&self) -> Point3<f64> {
        self.flight.positions_m[self.flight.positions_m.len() - 1]
    }
    fn push(&mut self, p: Point3<f64>, phase: Phase) {
        self.flight.positions_m.push(p);
        self.flight.phases.push(phase);
    }

    /// A cubic Bézier from the last position to `to`, leaving along `dir_out` and arriving
    /// along `dir_in`, at constant `speed`.
    fn fly(&mut self, to: Point3<f64>, dir_out: Vector3<f64>, dir_in: Vector3<f64>, speed: f64) {
        let from = self.last();
        let chord = (to - from).norm();
        let c1 = from + dir_out * (chord / 3.0);
        let c2 = to - dir_in * (chord / 3.0);
        let bezier = |u: f64| {
            let v = 1.0 - u;
            Point3::from(
                from.coords * (v * v * v)
                    + c1.coords * (3.0 * v * v * u)
                    + c2.coords * (3.0 * v * u * u)
                    + to.coords * (u * u * u),
            )
        };
        let mut table = Vec::with_capacity(ARC_TABLE_POINTS + 1);
        let mut length = 0.0;
        let mut prev = from;
        table.push((0.0, 0.0));
        for k in 1..=ARC_TABLE_POINTS {
            let u = k as f64 / ARC_TABLE_POINTS as f64;
            let p = bezier(u);
            length += (p - prev).norm();
            prev = p;
            table.push((length, u));
        }
        self.flight.cruise_speeds_mps.push(speed);
        let dt = self.flight.dt_s;
        let mut s = speed * dt;
        let mut j = 0;
        while s < length && !self.full() {
            while j + 1 < table.len() && table[j + 1].0 < s {
                j += 1;
            }
            let (s0, u0) = table[j];
            let (s1, u1) = table[(j + 1).min(table.len() - 1)];
            let w = if s1 > s0 { (s - s0) / (s1 - s0) } else { 0.0 };
            self.push(bezier(u0 + (u1 - u0) * w), Phase::Flight);
            s += speed * dt;
        }
    }
}

fn random_unit(rng: &mut SimRng) -> Vector3<f64> {
    let z = rng.uniform(-1.0, 1.0);
    let a = rng.uniform(0.0, TAU);
    let r = (1.0 - z * z).sqrt();
    Vector3::new(r * a.cos(), r * a.sin(), z)
}

/// Plans every insect of the measurement recording.
pub fn plan_insects(
    params: &SceneParams,
    world: &World,
    rig: &Rig,
    plants: &[Plant],
    seed: u64,
) -> Result<Vec<InsectFlight>> {
    let ip = &params.insects;
    let duration = params.measurement_duration_s;
    let dt_s = 1.0 / params.trajectory_rate_hz;
    let mut rng = SimRng::for_stream(seed, "insects");
    // Where at a flower each stay is (landing spot, hover centre): a stream of its own, so
    // the paths, times and flowers drawn from `rng` do not depend on it.
    let mut spot_rng = SimRng::for_stream(seed, "insect_spots");
    let plant_of = |flower: usize| {
        world.flowers[flower]
            .stem_id
            .and_then(|id| plants.iter().find(|p| p.stem_id == id))
    };
    let f = rig.rectified_focal_px;
    let half_width = 0.5 * f64::from(params.rig.width_px) / f;
    let half_height = 0.5 * f64::from(params.rig.height_px) / f;
    // A point just outside the left image at flower depth, world frame.
    let outside = |rng: &mut SimRng| {
        let z = rng.uniform(params.plants.depth_min_m, params.plants.depth_max_m);
        let side = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
        let x = side * (half_width * z + 0.1) + if side > 0.0 { rig.baseline_m } else { 0.0 };
        let y = rng.uniform(-half_height, 0.3 * half_height) * z;
        world.event_to_world(&Point3::new(x, y, z))
    };
    let mut flights = Vec::new();
    for id in 0..ip.count {
        let start_s = rng.uniform(0.0, ip.start_fraction_max * duration);
        let size_m = rng.uniform(ip.size_m[0], ip.size_m[1]);
        let mut b = Builder {
            flight: InsectFlight {
                id,
                size_m,
                start_s,
                dt_s,
                positions_m: Vec::new(),
                phases: Vec::new(),
                cruise_speeds_mps: Vec::new(),
            },
            end_s: duration,
        };
        let entry = outside(&mut rng);
        b.push(entry, Phase::Flight);
        let visits = ip.visits[0] + rng.below(u64::from(ip.visits[1] - ip.visits[0] + 1)) as u32;
        let mut previous: Option<usize> = None;
        let mut heading = random_unit(&mut rng);
        for _ in 0..visits {
            if b.full() {
                break;
            }
            let n = world.flowers.len();
            let mut flower = rng.below(n as u64) as usize;
            if n > 1 && Some(flower) == previous {
                flower = (flower + 1 + rng.below(n as u64 - 1) as usize) % n;
            }
            previous = Some(flower);
            let head = &world.flowers[flower];
            let lands = rng.unit() < ip.landing_probability;
            let dwell_s = rng.uniform(ip.dwell_s[0], ip.dwell_s[1]);
            let speed = rng.uniform(ip.speed_mps[0], ip.speed_mps[1]);
            let t_arrive_guess = b.now_s();
            let sway_at =
                |t: f64| plant_of(flower).map_or(Vector3::zeros(), |p| p.sway.displacement_m(t));
            // Landing spot: on the petals at a random angle around the head's axis, a
            // little above the disc; a hover is centred above the head, off to one side.
            let (spot_fraction, spot_angle) = (
                spot_rng.uniform(ip.landing_spot_fraction[0], ip.landing_spot_fraction[1]),
                spot_rng.uniform(0.0, TAU),
            );
            let across = perpendicular(&head.normal);
            let offset_dir =
                across * spot_angle.cos() + head.normal.cross(&across) * spot_angle.sin();
            let landing_offset =
                offset_dir * (spot_fraction * head.radius_m) + head.normal * (0.5 * size_m);
            let (spread_r, spread_angle) = (
                ip.hover_spread_m * spot_rng.unit().sqrt(),
                spot_rng.uniform(0.0, TAU),
            );
            let hover_point = head.centre_m
                + Vector3::new(
                    spread_r * spread_angle.cos(),
                    spread_r * spread_angle.sin(),
                    0.0,
                )
                + Vector3::z() * ip.hover_height_m;
            let target = if lands {
                head.centre_m + landing_offset + sway_at(t_arrive_guess)
            } else {
                hover_point
            };
            let arrive_dir = (Vector3::new(0.0, 0.0, -0.6)
                + random_unit(&mut rng) * 0.5
                + (target - b.last()).normalize())
            .normalize();
            let leave_dir = (heading + random_unit(&mut rng) * 0.6).normalize();
            b.fly(target, leave_dir, arrive_dir, speed);
            heading = arrive_dir;
            // Dwell.
            let dwell_samples = (dwell_s / dt_s).round() as usize;
            let wander_hz = rng.uniform(2.0, 4.0);
            let wander_phase = [
                rng.uniform(0.0, TAU),
                rng.uniform(0.0, TAU),
                rng.uniform(0.0, TAU),
            ];
            let arrived = b.last();
            let t0 = b.now_s();
            for k in 0..dwell_samples {
                if b.full() {
                    break;
                }
                let t = b.now_s();
                if lands {
                    b.push(
                        head.centre_m + landing_offset + sway_at(t),
                        Phase::Landed(flower),
                    );
                } else {
                    let w = TAU * wander_hz * (t - t0);
                    let ramp = (k as f64 / 50.0).min(1.0);
                    let wander = Vector3::new(
                        (w + wander_phase[0]).sin(),
                        (0.8 * w + wander_phase[1]).sin(),
                        0.5 * (1.3 * w + wander_phase[2]).sin(),
                    ) * ip.hover_wander_m;
                    b.push(
                        arrived + (hover_point - arrived) * ramp + wander * ramp,
                        Phase::Hover(flower),
                    );
                }
            }
        }
        if !b.full() {
            let exit = outside(&mut rng);
            let speed = rng.uniform(ip.speed_mps[0], ip.speed_mps[1]);
            let leave_dir = (Vector3::z() + random_unit(&mut rng) * 0.5).normalize();
            let arrive_dir = (exit - b.last()).normalize();
            b.fly(exit, leave_dir, arrive_dir, speed);
        }
        flights.push(b.flight);
    }
    Ok(flights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Scene, SceneParams};

    #[test]
    fn stays_at_one_flower_each_have_their_own_spot() {
        // Two flowers, no wind: a landed insect sits still at its spot, so each stay is
        // one point; 8 insects × 3 stays, all landing.
        let mut params = SceneParams::small();
        params.plants.flower_count = 2;
        params.plants.sway_amplitude_m = 0.0;
        params.insects.count = 8;
        params.insects.visits = [3, 3];
        params.insects.landing_probability = 1.0;
        params.insects.start_fraction_max = 0.0;
        params.measurement_duration_s = 60.0;
        let scene = Scene::build(&params, 4).unwrap();
        let mut spots: Vec<(usize, Point3<f64>)> = Vec::new();
        for flight in &scene.insects {
            let mut previous = None;
            for (phase, p) in flight.phases.iter().zip(&flight.positions_m) {
                if let Phase::Landed(flower) = phase {
                    if previous != Some(*phase) {
                        spots.push((*flower, *p));
                    }
                }
                previous = Some(*phase);
            }
        }
        assert!(spots.len() >= 10, "{} stays", spots.len());
        for (i, (fa, a)) in spots.iter().enumerate() {
            let head = &scene.world.flowers[*fa];
            // On the head: within its radius of the centre (plus half a body above it).
            let off = a - head.centre_m;
            let across = off - head.normal * off.dot(&head.normal);
            assert!(
                across.norm() <= head.radius_m + 1e-9,
                "stay {i} off the head"
            );
            for (fb, b) in &spots[i + 1..] {
                if fa == fb {
                    // Where on the disc (the height above it follows the body size): 0.1 mm
                    // apart at least, far below the spread of the spots (mm to cm).
                    let d = b - a;
                    let d_across = d - head.normal * d.dot(&head.normal);
                    assert!(
                        d_across.norm() > 1e-4,
                        "two stays at flower {fa} share a spot"
                    );
                }
            }
        }
    }

    #[test]
    fn stays_are_the_runs_of_hover_and_landed_samples() {
        for (landing_probability, landed) in [(1.0, true), (0.0, false)] {
            let mut params = SceneParams::small();
            params.insects.visits = [3, 3];
            params.insects.landing_probability = landing_probability;
            params.insects.start_fraction_max = 0.0;
            params.measurement_duration_s = 60.0;
            let scene = Scene::build(&params, 2).unwrap();
            for flight in &scene.insects {
                let stays = flight.stays();
                assert_eq!(stays.len(), 3, "insect {}: {stays:?}", flight.id);
                for (k, stay) in stays.iter().enumerate() {
                    assert_eq!(stay.landed, landed);
                    let sample = |t: f64| ((t - flight.start_s) / flight.dt_s).round() as usize;
                    let (first, last) = (sample(stay.start_s), sample(stay.end_s));
                    let phase = flight.phases[first];
                    assert!(
                        flight.phases[first..=last].iter().all(|p| *p == phase),
                        "insect {} stay {k} mixes phases",
                        flight.id
                    );
                    // Flight on either side: a stay is a maximal run.
                    assert_eq!(flight.phases[first - 1], Phase::Flight);
                    assert_eq!(flight.phases.get(last + 1), Some(&Phase::Flight));
                    // The dwell is 0.5-1 s in the small preset.
                    let length_s = stay.end_s - stay.start_s;
                    assert!((0.49..=1.01).contains(&length_s), "{length_s} s");
                }
            }
        }
    }
}
