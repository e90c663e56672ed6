//! Weather and lighting conditions: CARLA 0.9.13's eight presets with their exact parameters,
//! the supplement's DazzlingSunlight (Table A3), CARLA's dynamic weather (sun motion and storms
//! advancing with simulated time), and custom parameter sets from TOML.
//!
//! Sun azimuth convention: 270 deg points straight down the road's start direction (+x), so
//! DazzlingSunlight (azimuth 270, altitude 10) has the ego driving into a low sun; 180 is to the
//! left (+y), 0 / 360 to the right.

use mmrl_env::InvalidConfig;
use mmrl_env::error::in_ranges;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One set of weather parameters (CARLA's `WeatherParameters`; ranges in the field docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeatherParams {
    /// Cloud cover, 0..100: dims the sun and greys the sky.
    pub cloudiness: f32,
    /// Rain, 0..100: rain streaks and extinction.
    pub precipitation: f32,
    /// Puddles on the road, 0..100 (`precipitation_deposits`).
    pub precipitation_deposits: f32,
    /// Wind, 0..100: slants the rain.
    pub wind_intensity: f32,
    /// Sun azimuth (deg); see the module docs for the convention.
    pub sun_azimuth_angle: f32,
    /// Sun altitude (deg), -90 (midnight) .. 90; below the horizon it is night.
    pub sun_altitude_angle: f32,
    /// Fog density, 0..100.
    pub fog_density: f32,
    /// Distance (m) where fog starts.
    pub fog_distance: f32,
    /// Fog height falloff (larger: fog hugs the ground).
    pub fog_falloff: f32,
    /// Road wetness, 0..100: darker, mirror-like asphalt.
    pub wetness: f32,
    /// Scale of the light scattered by fog.
    pub scattering_intensity: f32,
    /// Mie scattering (the bright halo around the sun).
    pub mie_scattering_scale: f32,
    /// Rayleigh scattering (the sky's blue).
    pub rayleigh_scattering_scale: f32,
}

impl Default for WeatherParams {
    fn default() -> Self {
        preset("ClearNoon").expect("ClearNoon exists")
    }
}

/// The eight CARLA presets, DazzlingSunlight, then Dynamic: the built-in condition names.
pub const BUILT_IN: [&str; 10] = [
    "ClearNoon",
    "ClearNight",
    "CloudyNoon",
    "CloudyNight",
    "WetNoon",
    "WetNight",
    "HardRainNoon",
    "HardRainNight",
    "DazzlingSunlight",
    "Dynamic",
];

/// A preset's parameters (`None` for an unknown name, and for `Dynamic`, which changes over time).
pub fn preset(name: &str) -> Option<WeatherParams> {
    // cloudiness, precipitation, deposits, wind, sun altitude, fog density, distance, falloff, wetness
    let row: [f32; 9] = match name {
        "ClearNoon" => [5.0, 0.0, 0.0, 10.0, 45.0, 2.0, 0.75, 0.1, 0.0],
        "CloudyNoon" => [60.0, 0.0, 0.0, 10.0, 45.0, 3.0, 0.75, 0.1, 0.0],
        "WetNoon" => [5.0, 0.0, 50.0, 10.0, 45.0, 3.0, 0.75, 0.1, 0.0],
        "HardRainNoon" => [100.0, 100.0, 90.0, 100.0, 45.0, 7.0, 0.75, 0.1, 0.0],
        "ClearNight" => [5.0, 0.0, 0.0, 10.0, -90.0, 60.0, 75.0, 1.0, 0.0],
        "CloudyNight" => [60.0, 0.0, 0.0, 10.0, -90.0, 60.0, 0.75, 0.1, 0.0],
        "WetNight" => [5.0, 0.0, 50.0, 10.0, -90.0, 60.0, 75.0, 1.0, 60.0],
        "HardRainNight" => [100.0, 100.0, 90.0, 100.0, -90.0, 100.0, 0.75, 0.1, 100.0],
        "DazzlingSunlight" => {
            return Some(WeatherParams {
                cloudiness: 0.0,
                precipitation: 0.0,
                precipitation_deposits: 0.0,
                wind_intensity: 0.0,
                sun_azimuth_angle: 270.0,
                sun_altitude_angle: 10.0,
                fog_density: 0.0,
                fog_distance: 1000.0,
                fog_falloff: 0.0,
                wetness: 0.0,
                scattering_intensity: 0.0,
                mie_scattering_scale: 0.0,
                rayleigh_scattering_scale: 0.0,
            });
        }
        _ => return None,
    };
    Some(WeatherParams {
        cloudiness: row[0],
        precipitation: row[1],
        precipitation_deposits: row[2],
        wind_intensity: row[3],
        sun_azimuth_angle: -1.0,
        sun_altitude_angle: row[4],
        fog_density: row[5],
        fog_distance: row[6],
        fog_falloff: row[7],
        wetness: row[8],
        scattering_intensity: 1.0,
        mie_scattering_scale: 0.03,
        rayleigh_scattering_scale: 0.0331,
    })
}

impl WeatherParams {
    /// Reject values outside CARLA's ranges.
    pub fn validate(&self, field: &str) -> Result<(), InvalidConfig> {
        in_ranges(
            field,
            &[
                ("cloudiness", self.cloudiness, 0.0, 100.0),
                ("precipitation", self.precipitation, 0.0, 100.0),
                ("precipitation_deposits", self.precipitation_deposits, 0.0, 100.0),
                ("wind_intensity", self.wind_intensity, 0.0, 100.0),
                ("sun_azimuth_angle", self.sun_azimuth_angle, -360.0, 360.0),
                ("sun_altitude_angle", self.sun_altitude_angle, -90.0, 90.0),
                ("fog_density", self.fog_density, 0.0, 100.0),
                ("fog_distance", self.fog_distance, 0.0, 1e5),
                ("fog_falloff", self.fog_falloff, 0.0, 10.0),
                ("wetness", self.wetness, 0.0, 100.0),
                ("scattering_intensity", self.scattering_intensity, 0.0, 10.0),
                ("mie_scattering_scale", self.mie_scattering_scale, 0.0, 5.0),
                ("rayleigh_scattering_scale", self.rayleigh_scattering_scale, 0.0, 2.0),
            ],
        )?;
        Ok(())
    }

    /// Unit vector toward the sun in the world frame (x along the road's start, z up).
    pub fn sun_direction(&self) -> [f32; 3] {
        let az = (self.sun_azimuth_angle - 270.0).to_radians();
        let alt = self.sun_altitude_angle.to_radians();
        // Azimuth grows clockwise seen from above: 270 ahead (+x), 180 to the left (+y).
        [alt.cos() * az.cos(), -alt.cos() * az.sin(), alt.sin()]
    }
}

/// Where a `Dynamic` episode starts in the weather cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DynamicStart {
    /// A phase drawn from the episode's seed (sun phase and azimuth uniform, storm value uniform
    /// in -250..100, rising or falling): episodes cover the whole cycle, day and night (mmrl's
    /// choice; the script itself runs one endless cycle).
    #[default]
    Random,
    /// The script's start from ClearNoon: sun phase 0 (altitude -20 deg at the first tick, so
    /// night), azimuth -1 deg, storm at ClearNoon's precipitation (0, so -50), rising.
    Script,
}

/// `[env.dynamic]`: how the `Dynamic` condition runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicConfig {
    /// The script's `--speed` factor: simulated weather seconds per env second (1.0). One sun
    /// cycle is 2 pi / 0.008 = 785 s, so a 50 s episode moves the sun by at most 28 deg at 1.0.
    pub speed: f32,
    /// Where each episode starts.
    pub start: DynamicStart,
}

impl Default for DynamicConfig {
    fn default() -> Self {
        Self { speed: 1.0, start: DynamicStart::Random }
    }
}

impl DynamicConfig {
    /// Reject a speed outside 0..=10,000.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        in_ranges("dynamic", &[("speed", self.speed, 0.0, 10_000.0)])
    }
}

/// CARLA 0.9.13's dynamic weather (`PythonAPI/examples/dynamic_weather.py`), advancing with
/// simulated time. Sun: t += 0.008 / s (mod 2 pi), azimuth += 0.25 deg / s, altitude
/// `70 sin t - 20` (-90..50 deg: below the horizon for about 59 % of the cycle). Storm: a value
/// v ramps by 1.3 / s between -250 and 100, turning round at either end; clouds
/// `clamp(v + 40, 0, 90)`, rain `clamp(v, 0, 80)`, puddles `clamp(v + delay, 0, 85)` (delay -10
/// rising, 90 falling), wetness `clamp(5 v, 0, 100)`, wind 5 / 40 / 90 by clouds (at most 20,
/// between, at least 70), fog density `clamp(v - 10, 0, 30)`. Every other parameter stays at ClearNoon's (the
/// script keeps the world's current weather for them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicWeather {
    sun_t: f32,
    azimuth: f32,
    storm: f32,
    rising: bool,
}

/// The storm value's bounds.
const STORM_MIN: f32 = -250.0;
const STORM_MAX: f32 = 100.0;

impl DynamicWeather {
    /// Start at a phase drawn from `u` in [0, 1)^3 (the episode's seed), so episodes differ.
    pub fn new(u: [f32; 3]) -> Self {
        Self {
            sun_t: u[0] * std::f32::consts::TAU,
            azimuth: u[1] * 360.0,
            storm: STORM_MIN + (STORM_MAX - STORM_MIN) * u[2],
            rising: u[2] < 0.5,
        }
    }

    /// The script's own start from ClearNoon (see [`DynamicStart::Script`]).
    pub fn script_start() -> Self {
        let clear_noon = WeatherParams::default();
        let storm = if clear_noon.precipitation > 0.0 { clear_noon.precipitation } else { -50.0 };
        Self { sun_t: 0.0, azimuth: clear_noon.sun_azimuth_angle, storm, rising: true }
    }

    /// Where `cfg` starts an episode, `u` from the episode's seed.
    pub fn start(cfg: &DynamicConfig, u: [f32; 3]) -> Self {
        match cfg.start {
            DynamicStart::Random => Self::new(u),
            DynamicStart::Script => Self::script_start(),
        }
    }

    /// Advance by `dt` seconds of weather time (the env's seconds times `speed`).
    pub fn advance(&mut self, dt: f32) {
        self.sun_t = (self.sun_t + 0.008 * dt) % std::f32::consts::TAU;
        self.azimuth = (self.azimuth + 0.25 * dt) % 360.0;
        let delta = 1.3 * dt * if self.rising { 1.0 } else { -1.0 };
        self.storm = (self.storm + delta).clamp(STORM_MIN, STORM_MAX);
        if self.storm >= STORM_MAX {
            self.rising = false;
        } else if self.storm <= STORM_MIN {
            self.rising = true;
        }
    }

    /// The sun's altitude now (deg).
    pub fn sun_altitude(&self) -> f32 {
        70.0 * self.sun_t.sin() - 20.0
    }

    /// The parameters now.
    pub fn params(&self) -> WeatherParams {
        let v = self.storm;
        let delay = if self.rising { -10.0 } else { 90.0 };
        let cloudiness = (v + 40.0).clamp(0.0, 90.0);
        let wind_intensity = if cloudiness <= 20.0 {
            5.0
        } else if cloudiness >= 70.0 {
            90.0
        } else {
            40.0
        };
        WeatherParams {
            cloudiness,
            precipitation: v.clamp(0.0, 80.0),
            precipitation_deposits: (v + delay).clamp(0.0, 85.0),
            wind_intensity,
            wetness: (5.0 * v).clamp(0.0, 100.0),
            fog_density: (v - 10.0).clamp(0.0, 30.0),
            sun_azimuth_angle: self.azimuth,
            sun_altitude_angle: self.sun_altitude(),
            ..WeatherParams::default()
        }
    }
}

/// A condition: fixed parameters, the dynamic cycle, or a per-episode draw.
#[derive(Clone, Debug, PartialEq)]
pub enum Condition {
    /// The same weather all episode.
    Fixed(WeatherParams),
    /// CARLA's dynamic weather.
    Dynamic,
    /// One of these fixed weathers per episode, drawn uniformly from the episode's seed
    /// (`[env.mixed]`).
    Drawn(Vec<WeatherParams>),
}

/// Every condition name: the built-ins, then custom ones in name order, then the mixed ones in
/// name order.
pub fn condition_names(custom: &BTreeMap<String, WeatherParams>, mixed: &BTreeMap<String, Vec<String>>) -> Vec<String> {
    BUILT_IN.iter().map(|s| s.to_string()).chain(custom.keys().cloned()).chain(mixed.keys().cloned()).collect()
}

/// The fixed weather `name` names: a custom one, else a built-in preset (`None` for `Dynamic`,
/// a mixed condition or an unknown name).
fn fixed_weather(name: &str, custom: &BTreeMap<String, WeatherParams>) -> Option<WeatherParams> {
    custom.get(name).copied().or_else(|| preset(name))
}

/// Resolve a condition name; an unknown one is an error listing the valid names.
pub fn condition(
    name: &str,
    custom: &BTreeMap<String, WeatherParams>,
    mixed: &BTreeMap<String, Vec<String>>,
) -> Result<Condition, InvalidConfig> {
    if name == "Dynamic" {
        return Ok(Condition::Dynamic);
    }
    if let Some(p) = fixed_weather(name, custom) {
        return Ok(Condition::Fixed(p));
    }
    if let Some(list) = mixed.get(name) {
        let fixed = mixed_members(name, list, custom)?;
        return Ok(Condition::Drawn(fixed));
    }
    Err(InvalidConfig::new(
        "conditions",
        format!("unknown weather `{name}`; expected one of: {}", condition_names(custom, mixed).join(", ")),
    ))
}

/// The fixed weathers of the mixed condition `name` (`[env.mixed] name = [...]`): at least one,
/// each a built-in preset other than `Dynamic` or a custom weather.
pub fn mixed_members(
    name: &str,
    list: &[String],
    custom: &BTreeMap<String, WeatherParams>,
) -> Result<Vec<WeatherParams>, InvalidConfig> {
    let place = format!("mixed.{name}");
    if BUILT_IN.contains(&name) || custom.contains_key(name) {
        return Err(InvalidConfig::new(place, "names a built-in or custom weather already; pick another name"));
    }
    if list.is_empty() {
        return Err(InvalidConfig::new(place, "needs at least one weather to draw from"));
    }
    list.iter()
        .enumerate()
        .map(|(i, member)| {
            fixed_weather(member, custom).ok_or_else(|| {
                let fixed: Vec<String> = BUILT_IN
                    .iter()
                    .filter(|n| **n != "Dynamic")
                    .map(|s| s.to_string())
                    .chain(custom.keys().cloned())
                    .collect();
                InvalidConfig::new(
                    format!("{place}[{i}]"),
                    format!("`{member}` is not a fixed weather; expected one of: {}", fixed.join(", ")),
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_carry_carlas_values_and_unknown_names_list_the_valid_ones() {
        let wn = preset("WetNight").unwrap();
        assert_eq!((wn.precipitation_deposits, wn.fog_density, wn.fog_distance, wn.wetness), (50.0, 60.0, 75.0, 60.0));
        assert_eq!(preset("HardRainNight").unwrap().wetness, 100.0);
        let err = condition("Foggy", &BTreeMap::new(), &BTreeMap::new()).unwrap_err();
        assert!(err.message.contains("ClearNoon") && err.message.contains("Dynamic"), "{err}");
        for name in BUILT_IN {
            assert!(condition(name, &BTreeMap::new(), &BTreeMap::new()).is_ok(), "{name}");
        }
    }

    #[test]
    fn dazzling_sun_is_ahead_and_low() {
        let s = preset("DazzlingSunlight").unwrap().sun_direction();
        assert!(s[0] > 0.98 && s[1].abs() < 1e-4 && (s[2] - 10f32.to_radians().sin()).abs() < 1e-5);
    }

    #[test]
    fn dynamic_sun_sets_and_rises_within_one_cycle() {
        // One cycle: 2 pi / 0.008 s; sample it every 5 s from the script's start.
        let mut w = DynamicWeather::script_start();
        let (mut lowest, mut highest, mut night) = (f32::MAX, f32::MIN, 0usize);
        let steps = (std::f32::consts::TAU / 0.008 / 5.0) as usize;
        for _ in 0..steps {
            w.advance(5.0);
            let alt = w.params().sun_altitude_angle;
            lowest = lowest.min(alt);
            highest = highest.max(alt);
            night += usize::from(alt < 0.0);
        }
        assert!(lowest < -85.0 && highest > 49.0, "{lowest} .. {highest}");
        // Below the horizon while sin t < 2/7: 1 - (pi - 2 asin(2/7)) / (2 pi) = 59 % of the cycle.
        let share = night as f32 / steps as f32;
        assert!((share - 0.593).abs() < 0.01, "{share}");
    }

    #[test]
    fn storm_parameters_follow_the_scripts_piecewise_formulas() {
        let at = |storm: f32, rising: bool| DynamicWeather { sun_t: 0.0, azimuth: 0.0, storm, rising }.params();
        // Deep calm: no clouds, rain, puddles, fog; wind 5.
        let calm = at(-100.0, true);
        assert_eq!(
            (calm.cloudiness, calm.precipitation, calm.precipitation_deposits, calm.wetness),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!((calm.wind_intensity, calm.fog_density), (5.0, 0.0));
        // v = 0 rising: clouds 40 -> wind 40; puddles v - 10 < 0 -> 0.
        let mid = at(0.0, true);
        assert_eq!((mid.cloudiness, mid.wind_intensity, mid.precipitation_deposits), (40.0, 40.0, 0.0));
        // v = 10 falling: puddles v + 90 = 100 -> 85; wetness 50; fog 0; clouds 50.
        let falling = at(10.0, false);
        assert_eq!((falling.precipitation_deposits, falling.wetness, falling.fog_density), (85.0, 50.0, 0.0));
        // v = 35 rising: clouds 75 -> wind 90; rain 35; puddles 25; wetness 100; fog 25.
        let storm = at(35.0, true);
        assert_eq!((storm.cloudiness, storm.wind_intensity, storm.precipitation), (75.0, 90.0, 35.0));
        assert_eq!((storm.precipitation_deposits, storm.wetness, storm.fog_density), (25.0, 100.0, 25.0));
        // The peak: clouds capped at 90, rain at 80, fog at 30; the rest is ClearNoon's.
        let peak = at(100.0, false);
        assert_eq!((peak.cloudiness, peak.precipitation, peak.fog_density), (90.0, 80.0, 30.0));
        assert_eq!(peak.fog_distance, WeatherParams::default().fog_distance);
        // The script's start: ClearNoon has no rain, so the storm starts at -50, rising.
        let s = DynamicWeather::script_start();
        assert_eq!((s.storm, s.rising, s.sun_altitude()), (-50.0, true, -20.0));
    }

    #[test]
    fn dynamic_weather_follows_the_storm_ramp() {
        let mut w = DynamicWeather::new([0.0, 0.0, 0.2]);
        let v0 = w.storm;
        w.advance(10.0);
        assert!((w.storm - (v0 + 13.0)).abs() < 1e-3);
        let p = w.params();
        assert_eq!(p.cloudiness, (w.storm + 40.0).clamp(0.0, 90.0));
        assert!((p.sun_azimuth_angle - 2.5).abs() < 1e-4);
    }

    #[test]
    fn mixed_conditions_resolve_to_their_fixed_members_and_refuse_the_rest() {
        let mut mixed = BTreeMap::new();
        mixed.insert("DayNight".to_string(), vec!["ClearNoon".to_string(), "ClearNight".to_string()]);
        let got = condition("DayNight", &BTreeMap::new(), &mixed).unwrap();
        assert_eq!(got, Condition::Drawn(vec![preset("ClearNoon").unwrap(), preset("ClearNight").unwrap()]));
        assert!(condition_names(&BTreeMap::new(), &mixed).contains(&"DayNight".to_string()));
        let err = mixed_members("Storm", &["Dynamic".to_string()], &BTreeMap::new()).unwrap_err();
        assert!(
            err.field == "mixed.Storm[0]" && err.message.contains("ClearNoon") && !err.message.contains("Dynamic,"),
            "{err}"
        );
        let err = mixed_members("ClearNoon", &["ClearNight".to_string()], &BTreeMap::new()).unwrap_err();
        assert!(err.message.contains("pick another name"), "{err}");
        assert!(mixed_members("Empty", &[], &BTreeMap::new()).is_err());
    }
}
