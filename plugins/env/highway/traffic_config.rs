//! `[env.traffic]`: how traffic is placed and kept around the ego.
//!
//! Two presets:
//! - `persistent` (the default): a density of cars (cars per lane per km) is kept in a window
//!   around the ego for the whole episode. Cars that fall behind the window are re-spawned at
//!   its far end ahead, beyond the cameras' car draw distance; cars that get ahead of it are
//!   re-spawned at its rear end, behind the ego (the cameras look forward). Desired speeds are
//!   drawn from `desired_speed` x the speed limit (0.1-1.3), many slower than the ego can go,
//!   some crawling, so the ego has to follow, change lanes or overtake all episode long.
//! - `released`: the authors' environment: `cars` cars at rest at s in [114, 300] m ahead of
//!   the ego, desired speeds 1.3-1.6 x the limit, never re-spawned (they are gone after the
//!   first seconds).

use super::render::CAR_DRAW_DISTANCE;
use mmrl_env::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Which traffic model a preset selects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrafficPreset {
    /// A density kept around the ego all episode (mmrl's default).
    #[default]
    Persistent,
    /// The released code's: cars at rest ahead of the ego, spawned once.
    Released,
}

impl TrafficPreset {
    /// The preset's name in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Persistent => "persistent",
            Self::Released => "released",
        }
    }
}

/// Default density of the `persistent` preset (cars per lane per km).
pub const DEFAULT_DENSITY: f32 = 18.0;
/// Highest density the window can hold with room to re-spawn (cars per lane per km).
pub const MAX_DENSITY: f32 = 40.0;
/// Default desired speeds of the `persistent` preset, as fractions of the speed limit.
pub const DEFAULT_DESIRED_SPEED: [f32; 2] = [0.1, 1.3];
/// The `released` preset's desired speeds (fractions of the limit) and spawn range (m).
pub const RELEASED_DESIRED_SPEED: [f32; 2] = [1.3, 1.6];
/// The `released` preset's spawn range of arc lengths (m).
pub const RELEASED_SPAWN: (f32, f32) = (114.0, 300.0);
/// Cars of the `released` preset when `cars` is unset.
pub const RELEASED_CARS: usize = 20;

/// The `[env.traffic]` table; unset fields take the preset's values.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrafficConfig {
    /// `persistent` (default) or `released`.
    #[serde(default)]
    pub preset: TrafficPreset,
    /// Cars per lane per km kept in the window (`persistent`; 18). The env's `cars`, when set,
    /// gives the number of cars in the window instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f32>,
    /// Window length ahead of the ego (m, `persistent`; 600). Must reach at least 100 m beyond
    /// the cameras' car draw distance (400 m): cars re-spawn unseen, 40 m or more beyond it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ahead: Option<f32>,
    /// Window length behind the ego (m, `persistent`; 150).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behind: Option<f32>,
    /// Desired speeds as `[low, high]` fractions of the speed limit, drawn uniformly
    /// (`persistent` [0.1, 1.3]; `released` [1.3, 1.6]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub desired_speed: Option<[f32; 2]>,
}

/// Traffic as resolved from the preset and the fields set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrafficPlan {
    /// Keep `cars` cars in `[s_ego - behind, s_ego + ahead]`.
    Persistent {
        /// Cars in the window.
        cars: usize,
        /// Window ahead (m).
        ahead: f32,
        /// Window behind (m).
        behind: f32,
        /// Desired speeds, fractions of the limit.
        desired_speed: [f32; 2],
    },
    /// Spawn `cars` cars at rest in `spawn` once.
    Released {
        /// Cars.
        cars: usize,
        /// Arc-length range (m).
        spawn: (f32, f32),
        /// Desired speeds, fractions of the limit.
        desired_speed: [f32; 2],
    },
}

impl TrafficPlan {
    /// Cars in play.
    pub fn cars(&self) -> usize {
        match *self {
            Self::Persistent { cars, .. } | Self::Released { cars, .. } => cars,
        }
    }
}

impl TrafficConfig {
    /// Write the values [`Self::plan`] resolves (with the env's `cars` and `lanes`) into `env`
    /// (the serialised `[env]` table): the car count for `released` (the env's `cars`), and under
    /// `[env.traffic]` the density (unless the env sets `cars`), the window and the desired
    /// speeds, so that a later change of a default cannot make an old run's `config.toml` read
    /// as this one's. An invalid config (which validation refuses anyway) is left as it is.
    pub fn fill_resolved(&self, cars: Option<usize>, lanes: usize, env: &mut toml::Table) {
        let Ok(plan) = self.plan(cars, lanes) else { return };
        let float = |v: f32| toml::Value::Float(f64::from(v));
        let speeds = |[lo, hi]: [f32; 2]| toml::Value::Array(vec![float(lo), float(hi)]);
        let mut fill = toml::Table::new();
        match plan {
            TrafficPlan::Persistent { ahead, behind, desired_speed, .. } => {
                if cars.is_none() {
                    fill.insert("density".into(), float(self.density.unwrap_or(DEFAULT_DENSITY)));
                }
                fill.insert("ahead".into(), float(ahead));
                fill.insert("behind".into(), float(behind));
                fill.insert("desired_speed".into(), speeds(desired_speed));
            }
            TrafficPlan::Released { cars, desired_speed, .. } => {
                env.insert("cars".into(), toml::Value::Integer(cars as i64));
                fill.insert("desired_speed".into(), speeds(desired_speed));
            }
        }
        let traffic = env.entry("traffic").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(traffic) = traffic {
            traffic.extend(fill);
        }
    }

    /// Resolve the preset with the fields set; `cars` is the env's `cars` (if set), `lanes` the
    /// road's lane count. Errors name the field under `traffic.` and the allowed values.
    pub fn plan(&self, cars: Option<usize>, lanes: usize) -> Result<TrafficPlan, InvalidConfig> {
        let err = |f: &str, m: String| Err(InvalidConfig::new(format!("traffic.{f}"), m));
        if let Some([lo, hi]) = self.desired_speed
            && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 3.0)
        {
            return err("desired_speed", format!("must be [low, high] with 0 < low <= high <= 3, got [{lo}, {hi}]"));
        }
        match self.preset {
            TrafficPreset::Released => {
                for (f, set) in [
                    ("density", self.density.is_some()),
                    ("ahead", self.ahead.is_some()),
                    ("behind", self.behind.is_some()),
                ] {
                    if set {
                        return err(
                            f,
                            "applies to preset = \"persistent\" only (`released` spawns once, ahead of the ego)".into(),
                        );
                    }
                }
                Ok(TrafficPlan::Released {
                    cars: cars.unwrap_or(RELEASED_CARS),
                    spawn: RELEASED_SPAWN,
                    desired_speed: self.desired_speed.unwrap_or(RELEASED_DESIRED_SPEED),
                })
            }
            TrafficPreset::Persistent => {
                let ahead = self.ahead.unwrap_or(600.0);
                let behind = self.behind.unwrap_or(150.0);
                let min_ahead = CAR_DRAW_DISTANCE + 100.0;
                if !(ahead.is_finite() && (min_ahead..=2000.0).contains(&ahead)) {
                    return err(
                        "ahead",
                        format!(
                            "must be in {min_ahead}..=2000 m (cars re-spawn unseen beyond the {CAR_DRAW_DISTANCE} m \
                             car draw distance), got {ahead}"
                        ),
                    );
                }
                if !(behind.is_finite() && (60.0..=1000.0).contains(&behind)) {
                    return err("behind", format!("must be in 60..=1000 m, got {behind}"));
                }
                let km = (ahead + behind) / 1000.0 * lanes as f32;
                let cars = match (cars, self.density) {
                    (Some(_), Some(_)) => {
                        return err("density", "set either the env's `cars` or `traffic.density`, not both".into());
                    }
                    (Some(n), None) => n,
                    (None, density) => {
                        let d = density.unwrap_or(DEFAULT_DENSITY);
                        if !(d.is_finite() && (0.0..=MAX_DENSITY).contains(&d)) {
                            return err(
                                "density",
                                format!("must be in 0..={MAX_DENSITY} cars per lane per km, got {d}"),
                            );
                        }
                        (d * km).round() as usize
                    }
                };
                if cars as f32 > MAX_DENSITY * km {
                    return Err(InvalidConfig::new(
                        "cars",
                        format!(
                            "{cars} cars in a {:.0} m window of {lanes} lanes is more than {MAX_DENSITY} cars per lane \
                             per km (at most {})",
                            ahead + behind,
                            (MAX_DENSITY * km).floor()
                        ),
                    ));
                }
                Ok(TrafficPlan::Persistent {
                    cars,
                    ahead,
                    behind,
                    desired_speed: self.desired_speed.unwrap_or(DEFAULT_DESIRED_SPEED),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_persistent_at_eighteen_cars_per_lane_km_over_750_m() {
        let plan = TrafficConfig::default().plan(None, 4).unwrap();
        assert_eq!(
            plan,
            TrafficPlan::Persistent { cars: 54, ahead: 600.0, behind: 150.0, desired_speed: DEFAULT_DESIRED_SPEED }
        );
    }

    /// `env` (an `[env]` table's text) filled as a run's `config.toml` holds it, and its traffic.
    fn filled(env: &str) -> (toml::Table, TrafficConfig, Option<usize>) {
        let mut table: toml::Table = toml::from_str(env).unwrap();
        let traffic: TrafficConfig =
            table.get("traffic").cloned().map_or(Ok(TrafficConfig::default()), |t| t.try_into()).unwrap();
        let cars = table.get("cars").map(|c| c.as_integer().unwrap() as usize);
        let plan = traffic.plan(cars, 4).unwrap();
        traffic.fill_resolved(cars, 4, &mut table);
        let refilled: TrafficConfig = table["traffic"].clone().try_into().unwrap();
        let cars_after = table.get("cars").map(|c| c.as_integer().unwrap() as usize);
        assert_eq!(refilled.plan(cars_after, 4).unwrap(), plan, "the filled table must mean the same traffic");
        (table, refilled, cars_after)
    }

    #[test]
    fn a_runs_config_names_every_traffic_value_its_preset_chose() {
        let (_, t, cars) = filled("");
        assert_eq!(t.density, Some(DEFAULT_DENSITY));
        assert_eq!((t.ahead, t.behind, t.desired_speed), (Some(600.0), Some(150.0), Some(DEFAULT_DESIRED_SPEED)));
        assert_eq!(cars, None);
        // The env's car count replaces the density: writing both would be refused.
        let (_, t, cars) = filled("cars = 30");
        assert_eq!((t.density, cars), (None, Some(30)));
        let (table, t, cars) = filled("traffic = { preset = \"released\" }");
        assert_eq!((cars, t.desired_speed, t.density), (Some(RELEASED_CARS), Some(RELEASED_DESIRED_SPEED), None));
        assert!(table["traffic"].get("ahead").is_none());
        // A value set in the study file stays as set.
        let (_, t, _) = filled("traffic = { density = 27.0, desired_speed = [0.5, 1.0] }");
        assert_eq!((t.density, t.desired_speed), (Some(27.0), Some([0.5, 1.0])));
    }

    #[test]
    fn released_is_the_authors_spawn_and_rejects_window_fields() {
        let cfg = TrafficConfig { preset: TrafficPreset::Released, ..Default::default() };
        assert_eq!(
            cfg.plan(None, 4).unwrap(),
            TrafficPlan::Released { cars: 20, spawn: (114.0, 300.0), desired_speed: [1.3, 1.6] }
        );
        assert_eq!(cfg.plan(Some(30), 4).unwrap().cars(), 30);
        let bad = TrafficConfig { density: Some(5.0), ..cfg };
        assert_eq!(bad.plan(None, 4).unwrap_err().field, "traffic.density");
    }

    #[test]
    fn impossible_settings_are_refused_with_the_field() {
        let with = |c: TrafficConfig, cars| c.plan(cars, 4).unwrap_err().field;
        assert_eq!(with(TrafficConfig { density: Some(41.0), ..Default::default() }, None), "traffic.density");
        assert_eq!(with(TrafficConfig { density: Some(5.0), ..Default::default() }, Some(10)), "traffic.density");
        assert_eq!(with(TrafficConfig { ahead: Some(450.0), ..Default::default() }, None), "traffic.ahead");
        assert_eq!(with(TrafficConfig { behind: Some(-1.0), ..Default::default() }, None), "traffic.behind");
        assert_eq!(
            with(TrafficConfig { desired_speed: Some([1.0, 0.5]), ..Default::default() }, None),
            "traffic.desired_speed"
        );
        assert_eq!(with(TrafficConfig::default(), Some(500)), "cars");
    }
}
