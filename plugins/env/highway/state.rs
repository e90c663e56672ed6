//! The `state` modality's views of the road: the blind ego state, the nearest cars (privileged),
//! the lane-relative and the ego-lane traffic views; their options and lengths.

use mmrl_env::sensor_config::StateViews;
use mmrl_env::{InvalidConfig, ModalitySpec};

/// Length of the `state` modality's vector without other vehicles (the blind state).
pub const STATE_DIM: usize = 4;
/// Values per vehicle in the privileged state: present, ds, dd, dv_s, dv_d.
pub const VEHICLE_FEATURES: usize = 5;
/// Values per lane in the lane-relative traffic view: ahead and behind, `[present, ds, dv]` each.
pub const LANE_FEATURES: usize = 6;
/// How far ahead and behind (m) the lane-relative view looks.
pub const LANE_VIEW_RANGE: f32 = 150.0;
/// Values of the ego-lane view: the ego's offset from its lane's centre, then for the lane to
/// its right, its own and the one to its left `[lane exists, ahead: present, ds, dv, behind:
/// present, ds, dv]`.
pub const EGO_LANE_FEATURES: usize = 1 + 3 * 7;

/// Most vehicles the privileged state may list.
pub const MAX_STATE_VEHICLES: usize = 32;

/// Per lane, `(ds, dv)` of the nearest car ahead and of the nearest behind, if any.
pub(crate) type LaneNeighbours = (Vec<Option<(f32, f32)>>, Vec<Option<(f32, f32)>>);

/// Appends lane `lane`'s nearest car ahead and behind as `[present, ds / 100 m, dv / 30 m/s]`
/// each (zeros where none): the lane view's 6 values per lane.
pub(crate) fn push_neighbours((ahead, behind): &LaneNeighbours, lane: usize, out: &mut Vec<f32>) {
    for near in [ahead[lane], behind[lane]] {
        match near {
            Some((ds, dv)) => out.extend([1.0, ds / 100.0, dv / 30.0]),
            None => out.extend([0.0; 3]),
        }
    }
}

/// The traffic views a `state` modality asks for, `vehicles` within 0..=[`MAX_STATE_VEHICLES`],
/// or the error naming it.
pub(crate) fn state_views(m: &ModalitySpec) -> Result<StateViews, InvalidConfig> {
    match StateViews::of(m) {
        Ok(views) if views.vehicles <= MAX_STATE_VEHICLES => Ok(views),
        _ => {
            let v = m.options.get("vehicles").map_or("", String::as_str);
            Err(InvalidConfig::new(
                format!("modality `{}`.vehicles", m.name),
                format!("must be a whole number in 0..={MAX_STATE_VEHICLES}, got {v}"),
            ))
        }
    }
}

/// The state vector's length with `views` on a road of `lanes` lanes.
pub(crate) fn state_dim(views: StateViews, lanes: usize) -> usize {
    STATE_DIM
        + VEHICLE_FEATURES * views.vehicles
        + if views.lanes { LANE_FEATURES * lanes } else { 0 }
        + if views.ego_lanes { EGO_LANE_FEATURES } else { 0 }
}
