//! `sensor_msgs/msg/JointState` → the URDF's 7 joint positions, matched by name (any order,
//! extra joints ignored).

use crate::inputs::InputFault;

/// Positions of `want` (URDF order) from a decoded joint state, or why not.
pub fn positions_by_name(
    names: &[String],
    positions: &[f64],
    want: &[String; 7],
) -> Result<[f64; 7], (InputFault, String)> {
    let mut q = [0.0; 7];
    for (slot, name) in q.iter_mut().zip(want) {
        let Some(i) = names.iter().position(|n| n == name) else {
            return Err((
                InputFault::MissingJoint,
                format!("no joint {name:?} in {names:?}"),
            ));
        };
        let Some(&v) = positions.get(i) else {
            return Err((
                InputFault::MissingJoint,
                format!("no position for {name:?} ({} positions)", positions.len()),
            ));
        };
        if !v.is_finite() {
            return Err((InputFault::NanJoint, format!("{name} = {v}")));
        }
        *slot = v;
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn want() -> [String; 7] {
        std::array::from_fn(|i| format!("j{i}"))
    }

    #[test]
    fn joints_are_matched_by_name_in_any_order_extras_ignored() {
        let names: Vec<String> = ["x", "j6", "j5", "j4", "j3", "j2", "j1", "j0"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let pos = [9.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.0];
        assert_eq!(
            positions_by_name(&names, &pos, &want()).unwrap(),
            [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
        let short: Vec<String> = names[..7].to_vec();
        assert_eq!(
            positions_by_name(&short, &pos, &want()).unwrap_err().0,
            InputFault::MissingJoint
        );
        let mut nan = pos;
        nan[3] = f64::NAN;
        assert_eq!(
            positions_by_name(&names, &nan, &want()).unwrap_err().0,
            InputFault::NanJoint
        );
    }
}
