//! `mmrl render`: look at what an env's cameras see. Steps an env, writes a PNG per image
//! modality per step (RGB as is, events as red = positive / blue = negative summed over the
//! voxel bins, depth as grey), and optionally one contact sheet with a row per
//! condition and a column per sensor, and (`--gif`) an animated GIF of the episode. The `highway` env is driven by a scripted lane-keeping
//! controller (through a hidden `state` modality) so the frames show driving; other envs get
//! uniform random actions seeded by `--seed`. Depth is grey by the modality's own encoding
//! (CARLA's log, or linear to `max_range`).

pub use crate::plugin::picture::{Picture, encode_gif, picture, side_by_side};
use crate::plugin::{EnvConfig, FrameShape, FrameStorage, InvalidConfig, ModalitySpec, Observation};
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

/// Error of rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The env config refused.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// Writing a file failed.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Nothing to draw.
    #[error("the config has no image modality to render (rgb, events or depth)")]
    NoImages,
}

fn file_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Write `pic` as a PNG at `path`.
pub fn write_png(pic: &Picture, path: &Path) -> Result<(), RenderError> {
    let fail = |e: String| RenderError::Write { path: path.to_path_buf(), message: e };
    let root = BitMapBackend::new(path, (pic.width as u32, pic.height as u32)).into_drawing_area();
    for y in 0..pic.height {
        for x in 0..pic.width {
            let p = 3 * (y * pic.width + x);
            root.draw_pixel((x as i32, y as i32), &RGBColor(pic.rgb[p], pic.rgb[p + 1], pic.rgb[p + 2]))
                .map_err(|e| fail(e.to_string()))?;
        }
    }
    root.present().map_err(|e| fail(e.to_string()))
}

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderPlan {
    /// Conditions, in order.
    pub conditions: Vec<String>,
    /// Env steps after reset.
    pub steps: usize,
    /// Episode seed.
    pub seed: u64,
    /// Output directory.
    pub out: PathBuf,
    /// Write every step's PNGs (else only the last step's).
    pub every_step: bool,
    /// Also write `<condition>/episode.gif`: every step, the cameras side by side, at 20 Hz.
    pub gif: bool,
}

/// Lane keeping from highway's state `[speed / 30, d / half width, heading error, wheel]`:
/// steer toward the lane centre, hold about 20 m/s.
fn drive(state: &[f32]) -> Vec<f32> {
    let (speed, offset, heading) = (state[0] * 30.0, state[1], state[2]);
    // Offset in lane widths from the right edge (four lanes span 2 half widths); error to the
    // nearest lane centre in metres (3.5 m lanes). CARLA's steer is positive to the right;
    // offset and heading are positive to the left.
    let lanes = (offset + 1.0) * 2.0;
    let error = (lanes - (lanes.floor() + 0.5)) * 3.5;
    let steer = (0.08 * error + 1.0 * heading).clamp(-0.3, 0.3);
    let throttle = if speed < 20.0 { 0.6 } else { 0.0 };
    vec![steer, throttle]
}

/// Render `plan` for `env` with `modalities`; returns, per condition, the last step's pictures
/// (one per image modality, in order) and writes PNGs under `plan.out/<condition>/`.
pub fn render(
    env: &dyn EnvConfig,
    modalities: &[ModalitySpec],
    plan: &RenderPlan,
) -> Result<Vec<(String, Vec<Picture>)>, RenderError> {
    let mut specs: Vec<ModalitySpec> = modalities.iter().filter(|m| m.is_image()).cloned().collect();
    if specs.is_empty() {
        return Err(RenderError::NoImages);
    }
    let image_count = specs.len();
    for m in &mut specs {
        m.stack = 1;
    }
    let scripted = env.typetag_name() == "highway";
    if scripted {
        specs.push(ModalitySpec {
            name: "__driver".into(),
            kind: "state".into(),
            frame: FrameShape::Vector { dim: 0 },
            stack: 1,
            storage: FrameStorage::F32,
            options: Default::default(),
        });
    }
    let mut sheet_rows = Vec::new();
    for condition in &plan.conditions {
        let mut e = env.build(&specs, condition)?;
        let spec = e.spec().clone();
        let dir = plan.out.join(file_name(condition));
        std::fs::create_dir_all(&dir)
            .map_err(|err| RenderError::Write { path: dir.clone(), message: err.to_string() })?;
        let mut obs: Observation = e.reset(plan.seed);
        let mut action_rng = ChaCha8Rng::seed_from_u64(plan.seed);
        let mut movie = Vec::new();
        for step in 0..=plan.steps {
            if step > 0 {
                let action = if scripted {
                    drive(obs.frames.last().expect("driver state"))
                } else {
                    (0..spec.action.dim()).map(|_| action_rng.gen_range(-1.0f32..=1.0)).collect()
                };
                obs = e.step(&action).observation;
            }
            if plan.gif {
                let pics: Vec<Picture> = spec
                    .modalities
                    .iter()
                    .zip(&obs.frames)
                    .take(image_count)
                    .filter_map(|(m, f)| picture(m, f))
                    .collect();
                movie.push(side_by_side(&pics));
            }
            if plan.every_step || step == plan.steps {
                for (m, frame) in spec.modalities.iter().zip(&obs.frames).take(image_count) {
                    let pic = picture(m, frame).expect("image modality");
                    write_png(&pic, &dir.join(format!("step_{step:04}_{}.png", file_name(&m.name))))?;
                }
            }
        }
        if plan.gif {
            let path = dir.join("episode.gif");
            let bytes = encode_gif(&movie, 5).map_err(|message| RenderError::Write { path: path.clone(), message })?;
            crate::engine::checkpoint::write_atomically(&path, &bytes)
                .map_err(|e| RenderError::Write { path: path.clone(), message: e.to_string() })?;
        }
        let pics =
            spec.modalities.iter().zip(&obs.frames).take(image_count).filter_map(|(m, f)| picture(m, f)).collect();
        sheet_rows.push((condition.clone(), pics));
    }
    Ok(sheet_rows)
}

/// One contact sheet: a row per condition (labelled), a column per sensor (labelled), at
/// `scale` times the frames' size.
pub fn contact_sheet(
    rows: &[(String, Vec<Picture>)],
    columns: &[String],
    scale: usize,
    path: &Path,
) -> Result<(), RenderError> {
    let fail = |e: String| RenderError::Write { path: path.to_path_buf(), message: e };
    let (w, h) = rows
        .first()
        .and_then(|r| r.1.first())
        .map(|p| (p.width * scale, p.height * scale))
        .ok_or(RenderError::NoImages)?;
    let (label_w, head_h, gap) = (150usize, 24usize, 4usize);
    let cols = columns.len();
    let total = ((label_w + cols * (w + gap)) as u32, (head_h + rows.len() * (h + gap)) as u32);
    let root = BitMapBackend::new(path, total).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let font = ("sans-serif", 15).into_font().color(&BLACK);
    for (c, name) in columns.iter().enumerate() {
        root.draw_text(name, &font, ((label_w + c * (w + gap) + 4) as i32, 4)).map_err(|e| fail(e.to_string()))?;
    }
    for (r, (condition, pics)) in rows.iter().enumerate() {
        let y0 = head_h + r * (h + gap);
        root.draw_text(condition, &font, (4, (y0 + h / 2 - 8) as i32)).map_err(|e| fail(e.to_string()))?;
        for (c, pic) in pics.iter().enumerate() {
            let x0 = label_w + c * (w + gap);
            for y in 0..h {
                for x in 0..w {
                    let p = 3 * ((y / scale) * pic.width + x / scale);
                    let colour = RGBColor(pic.rgb[p], pic.rgb[p + 1], pic.rgb[p + 2]);
                    root.draw_pixel(((x0 + x) as i32, (y0 + y) as i32), &colour).map_err(|e| fail(e.to_string()))?;
                }
            }
        }
    }
    root.present().map_err(|e| fail(e.to_string()))
}
