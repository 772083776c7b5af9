//! Scripted point paths: keyframes and straight-line passes, evaluated in closed form.

use nalgebra::Point3;

use crate::config::{check_finite3, check_positive, Keyframe, PassScript};
use crate::error::SimError;

/// A validated scripted path, world frame.
#[derive(Debug, Clone)]
pub(crate) enum Path {
    Keyframes(Vec<Keyframe>),
    Pass {
        from: Point3<f64>,
        to: Point3<f64>,
        speed_m_s: f64,
        start_s: f64,
        count: u32,
    },
}

impl Path {
    pub(crate) fn keyframes(key: &str, keyframes: &[Keyframe]) -> Result<Self, SimError> {
        if keyframes.len() < 2 {
            return Err(SimError::config(key, "needs at least two keyframes"));
        }
        for (i, k) in keyframes.iter().enumerate() {
            check_finite3(&format!("{key}[{i}].xyz_m"), &k.xyz_m)?;
            if !k.t_s.is_finite() {
                return Err(SimError::config(
                    format!("{key}[{i}].t_s"),
                    "must be finite",
                ));
            }
            if i > 0 && !(k.t_s > keyframes[i - 1].t_s) {
                return Err(SimError::config(
                    format!("{key}[{i}].t_s"),
                    "keyframe times must increase strictly",
                ));
            }
        }
        Ok(Self::Keyframes(keyframes.to_vec()))
    }

    pub(crate) fn pass(key: &str, script: &PassScript) -> Result<Self, SimError> {
        let PassScript {
            from_m,
            to_m,
            speed_m_s,
            start_s,
            count,
        } = script;
        check_finite3(&format!("{key}.from_m"), from_m)?;
        check_finite3(&format!("{key}.to_m"), to_m)?;
        check_positive(&format!("{key}.speed_m_s"), *speed_m_s)?;
        if !start_s.is_finite() {
            return Err(SimError::config(format!("{key}.start_s"), "must be finite"));
        }
        if from_m == to_m {
            return Err(SimError::config(format!("{key}.to_m"), "equals from_m"));
        }
        Ok(Self::Pass {
            from: Point3::from(*from_m),
            to: Point3::from(*to_m),
            speed_m_s: *speed_m_s,
            start_s: *start_s,
            count: *count,
        })
    }

    /// Position at scene time `t_s` (seconds), or `None` outside the active time range.
    pub(crate) fn position_at(&self, t_s: f64) -> Option<Point3<f64>> {
        match self {
            Self::Keyframes(keys) => {
                let first = keys.first()?;
                let last = keys.last()?;
                if t_s < first.t_s || t_s > last.t_s {
                    return None;
                }
                let i = keys
                    .partition_point(|k| k.t_s <= t_s)
                    .clamp(1, keys.len() - 1);
                let (k0, k1) = (&keys[i - 1], &keys[i]);
                let s = (t_s - k0.t_s) / (k1.t_s - k0.t_s);
                let p0 = Point3::from(k0.xyz_m);
                let p1 = Point3::from(k1.xyz_m);
                Some(p0 + (p1 - p0) * s.clamp(0.0, 1.0))
            }
            Self::Pass {
                from,
                to,
                speed_m_s,
                start_s,
                count,
            } => {
                let pass_s = (to - from).norm() / speed_m_s;
                let elapsed = t_s - start_s;
                if elapsed < 0.0 || elapsed > pass_s * f64::from(*count) {
                    return None;
                }
                let index = ((elapsed / pass_s).floor() as u32).min(count.saturating_sub(1));
                let s = (elapsed - f64::from(index) * pass_s) / pass_s;
                let (a, b) = if index % 2 == 0 {
                    (from, to)
                } else {
                    (to, from)
                };
                Some(a + (b - a) * s.clamp(0.0, 1.0))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn pass_moves_at_the_given_speed_and_alternates() {
        let script = PassScript {
            from_m: [0.0, 0.0, 0.0],
            to_m: [2.0, 0.0, 0.0],
            speed_m_s: 1.0,
            start_s: 1.0,
            count: 2,
        };
        let p = Path::pass("p", &script).unwrap();
        assert!(p.position_at(0.99).is_none());
        assert!((p.position_at(1.5).unwrap().x - 0.5).abs() < 1e-12);
        assert!((p.position_at(3.5).unwrap().x - 1.5).abs() < 1e-12);
        assert!((p.position_at(5.0).unwrap().x - 0.0).abs() < 1e-12);
        assert!(p.position_at(5.01).is_none());
    }

    #[test]
    fn keyframes_interpolate_linearly() {
        let keys = [
            Keyframe {
                t_s: 0.0,
                xyz_m: [0.0, 0.0, 0.0],
            },
            Keyframe {
                t_s: 2.0,
                xyz_m: [0.0, 2.0, 0.0],
            },
            Keyframe {
                t_s: 3.0,
                xyz_m: [0.0, 2.0, 1.0],
            },
        ];
        let p = Path::keyframes("k", &keys).unwrap();
        assert!((p.position_at(1.0).unwrap().y - 1.0).abs() < 1e-12);
        assert!((p.position_at(2.5).unwrap().z - 0.5).abs() < 1e-12);
        assert!((p.position_at(3.0).unwrap().z - 1.0).abs() < 1e-12);
        assert!(p.position_at(3.1).is_none());
        let bad = [keys[1], keys[0]];
        assert!(Path::keyframes("k", &bad).is_err());
    }
}
