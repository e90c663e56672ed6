//! What the fusions that read feature maps share: the check that every branch's map has one
//! spatial size.

use crate::plugin::{EncodedSpec, InvalidConfig};

/// All maps must share one spatial size; returns it.
pub fn common_spatial(plugin: &str, inputs: &[EncodedSpec]) -> Result<[usize; 2], InvalidConfig> {
    let Some(first) = inputs.first() else { return Err(InvalidConfig::new("", "needs at least one modality")) };
    let hw = [first.map[1], first.map[2]];
    if let Some(other) = inputs.iter().find(|s| [s.map[1], s.map[2]] != hw) {
        return Err(InvalidConfig::new(
            "",
            format!(
                "`{plugin}` needs feature maps of one spatial size; `{}` is {}x{} but `{}` is {}x{} \
                 (use the same resolution and encoder for every modality)",
                first.name, hw[0], hw[1], other.name, other.map[1], other.map[2]
            ),
        ));
    }
    Ok(hw)
}
