//! What the image modalities share: the size settings and their checks (from the env API's
//! [`sensor_config`](crate::plugin::sensor_config), where the sensors' settings live).

pub use crate::plugin::sensor_config::{default_side, default_stack, image_spec as spec, validate_image as validate};
