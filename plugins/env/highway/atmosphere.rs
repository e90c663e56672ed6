//! Light from the sky: sun and sky illuminance, the sky's radiance in a direction (gradient,
//! clouds, Mie halo, sun disc), and fog / rain extinction with height falloff. Photometric
//! units: illuminance in lux, radiance in cd/m^2 (a white Lambertian surface under E lux has
//! E / pi cd/m^2).

use super::fast_math::{fast_exp, smoothstep};
use super::weather::WeatherParams;

/// Direct sun illuminance on a surface facing the sun (lux) in a clear sky at the zenith.
const SUN_ZENITH_LUX: f32 = 100_000.0;
/// Diffuse skylight on a horizontal surface (lux) with the sun at the zenith.
const SKY_ZENITH_LUX: f32 = 20_000.0;
/// Night-sky illuminance (lux): starlight and airglow, no moon.
const NIGHT_LUX: f32 = 0.002;

/// The warm tint of sunlight in the sky (per channel).
pub const SUN_TINT: [f32; 3] = [1.0, 0.92, 0.8];

/// The lighting of one weather state, precomputed once per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Atmosphere {
    /// Unit vector toward the sun.
    pub sun: [f32; 3],
    /// Direct sun illuminance on a surface facing it (lux), after clouds.
    pub sun_lux: f32,
    /// Ambient (sky) illuminance on an upward surface (lux).
    pub ambient_lux: f32,
    /// Sky colour at the horizon and at the zenith (cd/m^2 per channel).
    horizon: [f32; 3],
    zenith: [f32; 3],
    /// Mie halo strength.
    mie: f32,
    /// Fog extinction (1/m) at height 0, its start distance and height falloff (1/m).
    fog_k: f32,
    fog_start: f32,
    fog_falloff: f32,
    /// Rain extinction (1/m).
    rain_k: f32,
    /// Colour of fog and of light scattered in rain (cd/m^2 per channel).
    pub fog_colour: [f32; 3],
    /// Cos of the half-angle a pixel subtends: the sun disc is spread over one pixel.
    sun_cos: f32,
    sun_disc: f32,
}

impl Atmosphere {
    /// Lighting for `w`, for a camera whose pixels subtend `pixel_angle` radians.
    pub fn new(w: &WeatherParams, pixel_angle: f32) -> Self {
        let sun = w.sun_direction();
        let elevation = sun[2];
        let cloud = w.cloudiness / 100.0;
        let rain = w.precipitation / 100.0;
        let day = smoothstep(-0.1, 0.05, elevation);
        // Air mass dims and reddens a low sun; clouds block most direct light.
        let air = (-0.12 / elevation.max(0.02)).exp();
        let sun_lux = SUN_ZENITH_LUX * air * (1.0 - 0.97 * cloud.powf(1.5)) * smoothstep(-0.01, 0.03, elevation);
        let sky_lux =
            SKY_ZENITH_LUX * (0.08 + 0.92 * elevation.max(0.0).sqrt()) * (1.0 - 0.35 * cloud) * (1.0 - 0.4 * rain);
        let ambient_lux = NIGHT_LUX + sky_lux * day;
        let blue = (w.rayleigh_scattering_scale / 0.0331).min(3.0);
        let grey = ambient_lux / std::f32::consts::PI;
        // Rayleigh scattering (CARLA's 0.0331 = 1) deepens the zenith's blue and takes red and green out.
        let clear_z = [
            0.35 * grey * (1.5 - 0.5 * blue).max(0.2),
            0.55 * grey * (1.25 - 0.25 * blue).max(0.3),
            (0.55 + 0.45 * blue) * grey,
        ];
        let clear_h = [0.85 * grey, 0.9 * grey, 1.0 * grey];
        let overcast = [0.75 * grey, 0.75 * grey, 0.78 * grey];
        let mix = |a: [f32; 3], b: [f32; 3], t: f32| {
            [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
        };
        let sunset = smoothstep(0.35, 0.0, elevation) * day;
        let mut horizon = mix(clear_h, overcast, cloud);
        horizon =
            [horizon[0] * (1.0 + 0.6 * sunset), horizon[1] * (1.0 + 0.1 * sunset), horizon[2] * (1.0 - 0.3 * sunset)];
        let zenith = mix(clear_z, overcast, cloud);
        let fog = w.fog_density / 100.0;
        // The disc (0.27 deg) is smaller than a pixel: spread its light over one pixel's cone.
        let half = (pixel_angle * 0.75).max(0.0047);
        let sun_cos = half.cos();
        let solid = std::f32::consts::PI * half * half;
        Self {
            sun,
            sun_lux,
            ambient_lux,
            horizon,
            zenith,
            mie: (w.mie_scattering_scale / 0.03).clamp(0.25, 5.0),
            fog_k: 0.03 * fog * (0.3 + 0.7 * w.scattering_intensity.min(1.0)) + 2e-5,
            fog_start: w.fog_distance,
            fog_falloff: w.fog_falloff * 0.2,
            rain_k: 0.004 * rain,
            fog_colour: mix(horizon, [grey * 0.8; 3], 0.5),
            sun_cos,
            sun_disc: sun_lux / solid,
        }
    }

    /// Radiance of the sky seen along unit direction `dir`.
    #[inline]
    pub fn sky(&self, dir: [f32; 3]) -> [f32; 3] {
        let mut c = self.sky_gradient(dir[2]);
        let glow = self.sun_glow(dir[0] * self.sun[0] + dir[1] * self.sun[1] + dir[2] * self.sun[2]);
        if glow > 0.0 {
            for k in 0..3 {
                c[k] += glow * SUN_TINT[k];
            }
        }
        c
    }

    /// The sky's gradient from the horizon to the zenith for a direction whose up component is
    /// `up` (cd/m^2 per channel); below the horizon, the horizon's colour.
    #[inline]
    pub fn sky_gradient(&self, up: f32) -> [f32; 3] {
        let t = up.max(0.0).sqrt();
        [
            self.horizon[0] + (self.zenith[0] - self.horizon[0]) * t,
            self.horizon[1] + (self.zenith[1] - self.horizon[1]) * t,
            self.horizon[2] + (self.zenith[2] - self.horizon[2]) * t,
        ]
    }

    /// The sun's light around a direction at `cos` to it (cd/m^2, times [`SUN_TINT`]): the Mie
    /// halo (a Henyey-Greenstein forward lobe, g = 0.8) and, inside the pixel-sized cone, the
    /// disc. Zero at night and beyond 60 deg from the sun (where the halo is under 1 % of the sky).
    #[inline]
    pub fn sun_glow(&self, cos: f32) -> f32 {
        if self.sun_lux <= 0.0 || cos <= 0.5 {
            return 0.0;
        }
        let g = 0.8f32;
        let base = 1.0 + g * g - 2.0 * g * cos;
        let hg = (1.0 - g * g) / (4.0 * std::f32::consts::PI * base * base.sqrt());
        let halo = self.sun_lux * 0.02 * self.mie * hg;
        let disc = if cos >= self.sun_cos { self.sun_disc } else { 0.0 };
        halo + disc
    }

    /// Fraction of light surviving from a point at distance `dist` along unit `dir` from a camera
    /// at height `z0` (fog from `fog_start` on, thinning with height; rain everywhere).
    #[inline]
    pub fn transmittance(&self, z0: f32, dir_z: f32, dist: f32) -> f32 {
        let fog_len = (dist - self.fog_start).max(0.0);
        let mut optical = self.rain_k * dist;
        if fog_len > 0.0 {
            let z_start = z0 + dir_z * self.fog_start.min(dist);
            let b = self.fog_falloff * dir_z;
            let base = fast_exp(-self.fog_falloff * z_start.max(0.0));
            let integral = if b.abs() < 1e-5 { fog_len } else { (1.0 - fast_exp(-b * fog_len)) / b };
            optical += self.fog_k * base * integral.max(0.0);
        }
        if optical < 1e-4 { 1.0 - optical } else { fast_exp(-optical) }
    }

    /// Fog transmittance toward the sky (infinite distance) along `dir`.
    #[inline]
    pub fn sky_transmittance(&self, z0: f32, dir_z: f32) -> f32 {
        self.transmittance(z0, dir_z.max(0.0), 2000.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weather::preset;

    #[test]
    fn night_is_darker_than_noon_and_clouds_dim_the_sun() {
        let noon = Atmosphere::new(&preset("ClearNoon").unwrap(), 0.01);
        let night = Atmosphere::new(&preset("ClearNight").unwrap(), 0.01);
        let cloudy = Atmosphere::new(&preset("CloudyNoon").unwrap(), 0.01);
        assert!(noon.sun_lux > 50_000.0 && night.sun_lux == 0.0);
        assert!(night.ambient_lux < 0.01 && noon.ambient_lux > 5_000.0);
        assert!(cloudy.sun_lux < 0.6 * noon.sun_lux);
    }

    #[test]
    fn fog_thins_with_distance_beyond_its_start() {
        let fog = Atmosphere::new(&preset("ClearNight").unwrap(), 0.01);
        assert!((fog.transmittance(1.5, 0.0, 70.0) - 1.0).abs() < 1e-3, "no fog before 75 m");
        let (t100, t200) = (fog.transmittance(1.5, 0.0, 100.0), fog.transmittance(1.5, 0.0, 200.0));
        assert!(t100 < 1.0 && t200 < t100);
    }
}
