//! Traffic: cars in road coordinates driven by IDM car-following and MOBIL lane changes
//! (highway-env's constants), half of them with their lights on. Either spawned once ahead of
//! the ego (the released code's), or kept in a window around it (`TrafficWindow`): cars that
//! leave the window re-spawn at its far ends, where the cameras cannot see them.

use super::collision::Obb;
use super::road::Road;
use super::vehicle::{BODIES, Body, PAINTS};
use rand::Rng;

/// IDM: desired-gap car following. Gaps are bumper to bumper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Idm {
    /// Comfortable acceleration (m/s^2).
    pub acceleration: f32,
    /// Comfortable deceleration (m/s^2).
    pub deceleration: f32,
    /// Hard limits of the resulting acceleration (m/s^2).
    pub max_acceleration: f32,
    /// Emergency braking limit (m/s^2).
    pub max_braking: f32,
    /// Jam gap s0 (m): highway-env's 10 m centre to centre with 5 m cars.
    pub jam_gap: f32,
    /// Time headway T (s).
    pub headway: f32,
    /// Velocity exponent delta.
    pub exponent: f32,
}

impl Default for Idm {
    fn default() -> Self {
        Self {
            acceleration: 3.0,
            deceleration: 5.0,
            max_acceleration: 6.0,
            max_braking: 9.0,
            jam_gap: 5.0,
            headway: 1.5,
            exponent: 4.0,
        }
    }
}

impl Idm {
    /// Acceleration at speed `v` with desired speed `v0`, behind a leader `gap` m ahead moving
    /// at `v_lead` (`None`: free road).
    pub fn accel(&self, v: f32, v0: f32, leader: Option<(f32, f32)>) -> f32 {
        let mut a = self.acceleration * (1.0 - (v / v0.max(0.1)).powf(self.exponent));
        if let Some((gap, v_lead)) = leader {
            let dv = v - v_lead;
            let wanted = self.jam_gap
                + (v * self.headway + v * dv / (2.0 * (self.acceleration * self.deceleration).sqrt())).max(0.0);
            a -= self.acceleration * (wanted / gap.max(0.1)).powi(2);
        }
        a.clamp(-self.max_braking, self.max_acceleration)
    }
}

/// MOBIL lane-change rule (politeness 0: selfish but safe).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mobil {
    /// Politeness factor p.
    pub politeness: f32,
    /// Minimum acceleration gain to change (m/s^2).
    pub threshold: f32,
    /// Braking the change may impose on the new follower (m/s^2).
    pub safe_braking: f32,
    /// Seconds between decisions per car.
    pub period: f32,
    /// Lateral speed during a change (m/s).
    pub lateral_speed: f32,
}

impl Default for Mobil {
    fn default() -> Self {
        Self { politeness: 0.0, threshold: 0.2, safe_braking: 2.0, period: 1.0, lateral_speed: 1.2 }
    }
}

/// One traffic car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Car {
    /// Identity: a car re-spawned elsewhere is a new car with a new id.
    pub id: u32,
    /// Arc length of its centre (m).
    pub s: f32,
    /// Lateral offset (m).
    pub d: f32,
    /// The lane it heads for (its own lane when not changing).
    pub lane: usize,
    /// Speed (m/s).
    pub speed: f32,
    /// Lateral speed (m/s), for its heading while changing lanes.
    pub lateral_speed: f32,
    /// Desired speed (m/s).
    pub desired_speed: f32,
    /// Its body.
    pub body: Body,
    /// Linear albedo of its paint.
    pub paint: [f32; 3],
    /// Head- and tail-lights on.
    pub lights_on: bool,
    /// Braking now (brake lights).
    pub braking: bool,
    /// Stopped for good after a collision.
    pub crashed: bool,
    /// Seconds until its next lane-change decision.
    pub decide_in: f32,
}

/// Something traffic must respect that it does not drive: the ego, in road coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    /// Arc length (m).
    pub s: f32,
    /// Lateral offset (m).
    pub d: f32,
    /// Speed along the road (m/s).
    pub speed: f32,
    /// Length (m).
    pub length: f32,
    /// Width (m).
    pub width: f32,
}

/// All traffic cars and their driver models.
#[derive(Clone, Debug)]
pub struct Traffic {
    /// The cars.
    pub cars: Vec<Car>,
    /// Car following.
    pub idm: Idm,
    /// Lane changes.
    pub mobil: Mobil,
    /// The id the next spawned car gets.
    pub next_id: u32,
}

/// The window that persistent traffic is kept in, relative to the ego's arc length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrafficWindow {
    /// Metres ahead of the ego.
    pub ahead: f32,
    /// Metres behind the ego.
    pub behind: f32,
    /// Cars re-spawned ahead appear no nearer than this (m): beyond what the cameras draw.
    pub hidden_beyond: f32,
    /// Desired speeds (m/s), drawn uniformly from `[low, high]`.
    pub desired_speed: [f32; 2],
}

/// Where a car is placed: lane, arc length (m), speed (m/s) and body.
#[derive(Clone, Copy, Debug)]
struct Slot {
    lane: usize,
    s: f32,
    speed: f32,
    body: Body,
}

/// Length (m) of the band at the window's rear where cars re-spawn behind the ego.
const REAR_BAND: f32 = 40.0;
/// Bumper-to-bumper gap (m) within which a car does not start a lane change into a lane that
/// another car is moving into.
const CHANGE_CONFLICT_GAP: f32 = 30.0;
/// Random placements a re-spawn tries in each of its three phases.
const TRIES_PER_PHASE: usize = 32;

impl Car {
    fn as_obstacle(&self) -> Obstacle {
        Obstacle { s: self.s, d: self.d, speed: self.speed, length: self.body.length, width: self.body.width }
    }

    /// World footprint and heading (lane-change yaw included).
    pub fn footprint(&self, road: &Road) -> Obb {
        let (x, y, h) = road.world(self.s, self.d);
        let yaw = h + (self.lateral_speed / self.speed.max(1.0)).atan();
        Obb { x, y, yaw, half_length: self.body.length * 0.5, half_width: self.body.width * 0.5 }
    }

    /// World velocity vector.
    pub fn velocity(&self, road: &Road) -> (f32, f32) {
        let h = road.centre(self.s).heading;
        let (s, c) = h.sin_cos();
        (self.speed * c - self.lateral_speed * s, self.speed * s + self.lateral_speed * c)
    }
}

fn occupies(road: &Road, o: &Obstacle, lane: usize) -> bool {
    (o.d - road.lane_centre(lane)).abs() < 0.5 * (road.lane_width + o.width) - 0.3
}

/// Per lane, the obstacles occupying it sorted by arc length (ties by index): the nearest
/// neighbours of a car come from a binary search instead of a scan over every obstacle.
struct LaneIndex {
    /// `lanes[k]`: `(s, index into all)` of every obstacle occupying lane k, by `(s, index)`.
    lanes: Vec<Vec<(f32, usize)>>,
}

impl LaneIndex {
    fn new(road: &Road, all: &[Obstacle]) -> Self {
        let lanes = (0..road.lanes)
            .map(|k| {
                let mut on: Vec<(f32, usize)> =
                    all.iter().enumerate().filter(|(_, o)| occupies(road, o, k)).map(|(j, o)| (o.s, j)).collect();
                on.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                on
            })
            .collect();
        Self { lanes }
    }

    /// The nearest obstacle ahead of (at or beyond) arc length `s` occupying `lane`, and the
    /// nearest behind it, skipping index `skip`. The same choice as a scan over every obstacle
    /// keeping the first strictly nearer one: among obstacles at the same distance
    /// `|o.s - s|` (as computed in f32), the lowest index.
    fn neighbours(&self, skip: usize, s: f32, lane: usize) -> (Option<usize>, Option<usize>) {
        let on = &self.lanes[lane];
        let split = on.partition_point(|&(os, _)| os < s);
        (nearest(on[split..].iter(), skip, s), nearest(on[..split].iter().rev(), skip, s))
    }
}

/// The first of `candidates` (ordered by growing distance from `s`) other than `skip`, the lowest
/// index among those at exactly its distance.
fn nearest<'a>(mut candidates: impl Iterator<Item = &'a (f32, usize)>, skip: usize, s: f32) -> Option<usize> {
    let &(first_s, mut best) = candidates.find(|&&(_, j)| j != skip)?;
    let gap = (first_s - s).abs();
    for &(os, j) in candidates {
        if (os - s).abs() != gap {
            break;
        }
        if j != skip {
            best = best.min(j);
        }
    }
    Some(best)
}

fn gap(a: &Obstacle, b: &Obstacle) -> f32 {
    (b.s - a.s).abs() - 0.5 * (a.length + b.length)
}

impl Traffic {
    /// No cars.
    pub fn empty() -> Self {
        Self { cars: Vec::new(), idm: Idm::default(), mobil: Mobil::default(), next_id: 0 }
    }

    /// A new car (id, paint, lights drawn) at `slot`, wanting `desired` m/s.
    fn new_car(&mut self, road: &Road, slot: Slot, desired: f32, rng: &mut impl Rng) -> Car {
        let id = self.next_id;
        self.next_id += 1;
        Car {
            id,
            s: slot.s,
            d: road.lane_centre(slot.lane),
            lane: slot.lane,
            speed: slot.speed,
            lateral_speed: 0.0,
            desired_speed: desired,
            body: slot.body,
            paint: PAINTS[rng.gen_range(0..PAINTS.len())],
            lights_on: id.is_multiple_of(2),
            braking: false,
            crashed: false,
            decide_in: rng.gen_range(0.0..1.0),
        }
    }

    /// Whether a car at `slot` keeps a safe gap to every car in its lane (`skip` excepted) and
    /// to `obstacles`: half lengths + 10 m, and when `strict` also 1 s at the rear car's speed
    /// and the distance to shed the closing speed at 3 m/s^2.
    fn clear(&self, road: &Road, slot: &Slot, skip: Option<usize>, obstacles: &[Obstacle], strict: bool) -> bool {
        let Slot { lane, s, speed, body } = *slot;
        let safe = |other_s: f32, other_speed: f32, other_len: f32| {
            let (rear, front) = if other_s < s { (other_speed, speed) } else { (speed, other_speed) };
            let margin = if strict {
                let closing = (rear - front).max(0.0);
                rear + closing * closing / 6.0
            } else {
                0.0
            };
            (other_s - s).abs() > 0.5 * (other_len + body.length) + 10.0 + margin
        };
        let cars_clear = self.cars.iter().enumerate().all(|(j, c)| {
            Some(j) == skip
                || !(c.lane == lane || occupies(road, &c.as_obstacle(), lane))
                || safe(c.s, c.speed, c.body.length)
        });
        cars_clear
            && obstacles
                .iter()
                .all(|o| !occupies(road, o, lane) || ((o.s - s).abs() > 40.0 && safe(o.s, o.speed, o.length)))
    }

    /// The released code's traffic: `count` cars at rest, spawned at s in `[from, to]` in random
    /// lanes with at least 10 m between cars in a lane; desired speeds `desired` x `speed_limit`
    /// (1.3-1.6 in the released code); half with lights on.
    pub fn spawn(
        road: &Road,
        count: usize,
        (from, to): (f32, f32),
        speed_limit: f32,
        desired: [f32; 2],
        rng: &mut impl Rng,
    ) -> Self {
        let mut traffic = Self::empty();
        let mut tries = 0;
        while traffic.cars.len() < count && tries < 10_000 {
            tries += 1;
            let lane = rng.gen_range(0..road.lanes);
            let s = rng.gen_range(from..=to);
            let body = BODIES[rng.gen_range(0..BODIES.len())];
            let clear = traffic
                .cars
                .iter()
                .all(|c| c.lane != lane || (c.s - s).abs() > 0.5 * (c.body.length + body.length) + 10.0);
            if !clear {
                continue;
            }
            let v0 = speed_limit * rng.gen_range(desired[0]..=desired[1]);
            let car = traffic.new_car(road, Slot { lane, s, speed: 0.0, body }, v0, rng);
            traffic.cars.push(car);
        }
        traffic
    }

    /// Persistent traffic: `count` cars spread over `window` around the ego at arc length
    /// `ego.s`, each at its desired speed, with safe gaps and none close to the ego in its lane
    /// (which starts at rest).
    pub fn spawn_window(road: &Road, count: usize, ego: &Obstacle, window: &TrafficWindow, rng: &mut impl Rng) -> Self {
        let mut traffic = Self::empty();
        let mut tries = 0;
        while traffic.cars.len() < count && tries < 100_000 {
            tries += 1;
            let lane = rng.gen_range(0..road.lanes);
            let s = ego.s + rng.gen_range(-window.behind..=window.ahead);
            let body = BODIES[rng.gen_range(0..BODIES.len())];
            let v0 = rng.gen_range(window.desired_speed[0]..=window.desired_speed[1]);
            // In the ego's lane, nothing within 30 m ahead or closer than its stopping room behind.
            let near_ego = occupies(road, ego, lane) && (-(60.0 + 2.0 * v0)..30.0).contains(&(s - ego.s));
            let slot = Slot { lane, s, speed: v0, body };
            if near_ego || !traffic.clear(road, &slot, None, &[*ego], true) {
                continue;
            }
            let car = traffic.new_car(road, slot, v0, rng);
            traffic.cars.push(car);
        }
        traffic
    }

    /// Re-spawn every car that has left `window` around the ego: one that fell behind re-spawns
    /// ahead, between `window.hidden_beyond` and the window's front; one that got ahead
    /// re-spawns behind the ego, out of the cameras' view. A re-spawned car is a new car (new
    /// id, body, paint, desired speed). Placement tries, in three phases of
    /// `TRIES_PER_PHASE` random slots: the far band at its desired speed with a strict gap;
    /// the whole hidden side, likewise; the whole hidden side at the speed of the nearest car in
    /// its lane, 10 m clear of it. Returns how many re-spawned; a car that finds no place stays
    /// where it is and tries again next tick.
    pub fn keep_around(&mut self, road: &Road, ego: &Obstacle, window: &TrafficWindow, rng: &mut impl Rng) -> usize {
        let mut respawned = 0;
        for i in 0..self.cars.len() {
            let ds = self.cars[i].s - ego.s;
            // (far band, whole hidden side) ahead of the window or behind the ego.
            let (band, hidden) = if ds < -window.behind {
                let ahead = (window.hidden_beyond.min(window.ahead), window.ahead);
                (ahead, ahead)
            } else if ds > window.ahead {
                ((-window.behind, -window.behind + REAR_BAND), (-window.behind, -REAR_BAND))
            } else {
                continue;
            };
            for attempt in 0..3 * TRIES_PER_PHASE {
                let phase = attempt / TRIES_PER_PHASE;
                let (lo, hi) = if phase == 0 { band } else { hidden };
                let lane = rng.gen_range(0..road.lanes);
                let s = ego.s + rng.gen_range(lo..=hi);
                let body = BODIES[rng.gen_range(0..BODIES.len())];
                let v0 = rng.gen_range(window.desired_speed[0]..=window.desired_speed[1]);
                let speed = if phase < 2 {
                    v0
                } else {
                    self.cars
                        .iter()
                        .enumerate()
                        .filter(|&(j, c)| j != i && c.lane == lane)
                        .min_by(|a, b| (a.1.s - s).abs().total_cmp(&(b.1.s - s).abs()))
                        .map_or(v0, |(_, c)| c.speed)
                };
                let slot = Slot { lane, s, speed, body };
                if self.clear(road, &slot, Some(i), &[*ego], phase < 2) {
                    self.cars[i] = self.new_car(road, slot, v0, rng);
                    respawned += 1;
                    break;
                }
            }
        }
        respawned
    }

    /// Advance `dt` seconds; `others` (the ego) are respected as leaders and in lane changes.
    pub fn step(&mut self, road: &Road, dt: f32, others: &[Obstacle]) {
        let n = self.cars.len();
        let all: Vec<Obstacle> = self.cars.iter().map(Car::as_obstacle).chain(others.iter().copied()).collect();
        let index = LaneIndex::new(road, &all);
        let leader_of = |i: usize, lane: usize| -> Option<(f32, f32)> {
            let me = &all[i];
            index.neighbours(i, me.s, lane).0.map(|j| (gap(me, &all[j]), all[j].speed))
        };
        let mut accel = vec![0.0f32; n];
        let mut new_lane: Vec<usize> = self.cars.iter().map(|c| c.lane).collect();
        for (i, car) in self.cars.iter().enumerate() {
            if car.crashed {
                continue;
            }
            // Follow the nearest leader in any lane the car occupies.
            let nearest = (0..road.lanes)
                .filter(|&k| k == car.lane || occupies(road, &all[i], k))
                .filter_map(|k| leader_of(i, k))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            accel[i] = self.idm.accel(car.speed, car.desired_speed, nearest);
            let settled = (car.d - road.lane_centre(car.lane)).abs() < 0.05;
            if settled
                && car.decide_in <= 0.0
                && let Some(k) = self.lane_change(road, &all, &index, &new_lane, i, accel[i])
            {
                new_lane[i] = k;
            }
        }
        for (i, car) in self.cars.iter_mut().enumerate() {
            if car.crashed {
                car.speed = 0.0;
                car.lateral_speed = 0.0;
                continue;
            }
            car.decide_in = if car.decide_in <= 0.0 { self.mobil.period } else { car.decide_in - dt };
            car.lane = new_lane[i];
            car.braking = accel[i] < -0.5;
            car.speed = (car.speed + accel[i] * dt).max(0.0);
            car.s += car.speed * dt;
            let target = road.lane_centre(car.lane);
            let step = (target - car.d).clamp(-self.mobil.lateral_speed * dt, self.mobil.lateral_speed * dt);
            car.lateral_speed = if car.speed > 0.5 { step / dt } else { 0.0 };
            if car.speed > 0.5 {
                car.d += step;
            }
        }
    }

    /// MOBIL: the adjacent lane to move to, if it is safe and gains enough, and no car near it
    /// is already moving into that lane (`heading[j]`: the lane car j heads for, this tick's
    /// decisions included), as highway-env aborts a change that another car is making too.
    fn lane_change(
        &self,
        road: &Road,
        all: &[Obstacle],
        index: &LaneIndex,
        heading: &[usize],
        i: usize,
        a_now: f32,
    ) -> Option<usize> {
        let me = all[i];
        let car = &self.cars[i];
        let mut best: Option<(usize, f32)> = None;
        for k in [car.lane.wrapping_sub(1), car.lane + 1] {
            if k >= road.lanes {
                continue;
            }
            let contested = self.cars.iter().enumerate().any(|(j, other)| {
                j != i
                    && heading[j] == k
                    && (other.d - road.lane_centre(k)).abs() >= 0.05
                    && gap(&me, &all[j]) < CHANGE_CONFLICT_GAP
            });
            if contested {
                continue;
            }
            let (ahead, behind) = index.neighbours(i, me.s, k);
            // Room: no overlap with either neighbour, and a jam gap to spare.
            if ahead.is_some_and(|j| gap(&me, &all[j]) < self.idm.jam_gap)
                || behind.is_some_and(|j| gap(&me, &all[j]) < self.idm.jam_gap)
            {
                continue;
            }
            let leader = ahead.map(|j| (gap(&me, &all[j]), all[j].speed));
            let a_new = self.idm.accel(car.speed, car.desired_speed, leader);
            if a_new < -self.mobil.safe_braking {
                continue;
            }
            let mut follower_cost = 0.0;
            if let Some(j) = behind {
                let f = all[j];
                let desired = if j < self.cars.len() { self.cars[j].desired_speed } else { f.speed.max(1.0) };
                let after = self.idm.accel(f.speed, desired, Some((gap(&f, &me), me.speed)));
                if after < -self.mobil.safe_braking {
                    continue;
                }
                let before = self.idm.accel(f.speed, desired, ahead.map(|a| (gap(&f, &all[a]), all[a].speed)));
                follower_cost = before - after;
            }
            let gain = a_new - a_now - self.mobil.politeness * follower_cost;
            if gain > self.mobil.threshold && best.is_none_or(|(_, g)| gain > g) {
                best = Some((k, gain));
            }
        }
        best.map(|(k, _)| k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::RoadConfig;
    use rand::SeedableRng;

    /// The nearest obstacle ahead / behind by a scan over every obstacle: the lane index's oracle.
    fn scan_neighbours(
        road: &Road,
        all: &[Obstacle],
        skip: usize,
        s: f32,
        lane: usize,
    ) -> (Option<usize>, Option<usize>) {
        let (mut ahead, mut behind) = (None, None);
        let (mut da, mut db) = (f32::INFINITY, f32::INFINITY);
        for (j, o) in all.iter().enumerate() {
            if j == skip || !occupies(road, o, lane) {
                continue;
            }
            let ds = o.s - s;
            if ds >= 0.0 && ds < da {
                (da, ahead) = (ds, Some(j));
            } else if ds < 0.0 && -ds < db {
                (db, behind) = (-ds, Some(j));
            }
        }
        (ahead, behind)
    }

    proptest::proptest! {
        #[test]
        fn the_lane_index_finds_the_neighbours_a_scan_over_every_obstacle_finds(
            cars in proptest::collection::vec((0u32..40, 0.0f32..14.0, 0usize..4), 0..60),
            skip in 0usize..60,
        ) {
            let road = Road::new(&RoadConfig::default());
            // Arc lengths on a 2.5 m grid, so that ties (cars side by side, the same distance
            // ahead and behind) occur.
            let all: Vec<Obstacle> = cars
                .iter()
                .map(|&(slot, d, kind)| Obstacle {
                    s: 100.0 + 2.5 * slot as f32,
                    d,
                    speed: 20.0,
                    length: [4.5, 5.0, 3.8, 12.0][kind],
                    width: [1.8, 2.0, 1.6, 2.5][kind],
                })
                .collect();
            let index = LaneIndex::new(&road, &all);
            for i in 0..all.len().max(1) {
                let skip = if all.is_empty() { skip } else { i };
                for s in [all.get(i).map_or(150.0, |o| o.s), 101.25, 199.0] {
                    for lane in 0..road.lanes {
                        proptest::prop_assert_eq!(
                            index.neighbours(skip, s, lane),
                            scan_neighbours(&road, &all, skip, s, lane),
                            "skip {} s {} lane {}", skip, s, lane
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn idm_brakes_behind_a_stopped_leader_and_cruises_on_a_free_road() {
        let idm = Idm::default();
        assert!(idm.accel(30.0, 30.0, None).abs() < 1e-4);
        assert!(idm.accel(20.0, 30.0, None) > 0.0);
        assert!(idm.accel(25.0, 30.0, Some((20.0, 0.0))) <= -idm.deceleration);
    }

    #[test]
    fn spawned_cars_respect_the_spawn_range_and_lane_gaps() {
        let road = Road::new(&RoadConfig::default());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let t = Traffic::spawn(&road, 20, (114.0, 300.0), 25.0, [1.3, 1.6], &mut rng);
        assert_eq!(t.cars.len(), 20);
        assert_eq!(t.cars.iter().filter(|c| c.lights_on).count(), 10);
        for c in &t.cars {
            assert!((114.0..=300.0).contains(&c.s));
            assert!((32.5..=40.0).contains(&c.desired_speed));
        }
    }
}
