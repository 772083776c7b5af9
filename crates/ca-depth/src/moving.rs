//! Moving obstacles (SPEC §3, paper §IV): the obstacle-velocity estimate and the rotation of
//! the repulsive direction. World frame, `f64`.

use nalgebra::{Point3, Vector3};

/// Parameters of [`ObstacleVelocityEstimator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleVelocityParams {
    /// Time constant τ of the first-order low-pass on the finite-difference velocity,
    /// seconds (0 = no filtering).
    pub filter_time_constant_s: f64,
    /// A closest point that moves farther than this between two frames (metres) is taken to
    /// be a different obstacle: the estimate restarts.
    pub jump_gate_m: f64,
    /// A gap between frames longer than this (nanoseconds) restarts the estimate.
    pub max_gap_ns: u64,
}

impl Default for ObstacleVelocityParams {
    /// τ = 0.1 s, gate 0.15 m, gap 0.1 s (three Kinect frames at 30 Hz).
    fn default() -> Self {
        ObstacleVelocityParams {
            filter_time_constant_s: 0.1,
            jump_gate_m: 0.15,
            max_gap_ns: 100_000_000,
        }
    }
}

/// Velocity of the closest obstacle point of one control point, from the time variation of
/// that point across frames: finite difference, then a first-order low-pass with gain
/// β = Δt/(τ + Δt). Allocation-free.
#[derive(Debug, Clone)]
pub struct ObstacleVelocityEstimator {
    params: ObstacleVelocityParams,
    last: Option<(u64, Point3<f64>)>,
    velocity: Option<Vector3<f64>>,
}

impl ObstacleVelocityEstimator {
    /// A fresh estimator (no estimate until two consistent samples arrived).
    pub fn new(params: ObstacleVelocityParams) -> ObstacleVelocityEstimator {
        ObstacleVelocityEstimator {
            params,
            last: None,
            velocity: None,
        }
    }

    /// Forgets all history.
    pub fn reset(&mut self) {
        self.last = None;
        self.velocity = None;
    }

    /// The current estimate, m/s, world frame.
    pub fn velocity(&self) -> Option<Vector3<f64>> {
        self.velocity
    }

    /// Feeds the closest obstacle point (metres, world frame) of the frame captured at
    /// `stamp_ns` and returns the velocity estimate, m/s, world frame.
    ///
    /// `None` (and a restart) when there is no closest point, the point is not finite, the
    /// gap since the last frame exceeds `max_gap_ns`, or the point jumped farther than
    /// `jump_gate_m`; `None` also on the first sample after a restart. A stamp that does not
    /// advance is ignored (the previous estimate is returned).
    pub fn update(
        &mut self,
        stamp_ns: u64,
        closest_point_in_world: Option<&Point3<f64>>,
    ) -> Option<Vector3<f64>> {
        let Some(p) = closest_point_in_world.filter(|p| p.coords.iter().all(|x| x.is_finite()))
        else {
            self.reset();
            return None;
        };
        let Some((t_last, p_last)) = self.last else {
            self.last = Some((stamp_ns, *p));
            return None;
        };
        if stamp_ns <= t_last {
            return self.velocity;
        }
        let gap_ns = stamp_ns - t_last;
        if gap_ns > self.params.max_gap_ns || (p - p_last).norm() > self.params.jump_gate_m {
            self.reset();
            self.last = Some((stamp_ns, *p));
            return None;
        }
        let dt_s = gap_ns as f64 * 1e-9;
        let raw = (p - p_last) / dt_s;
        let tau = self.params.filter_time_constant_s.max(0.0);
        let beta = dt_s / (tau + dt_s);
        let v = match self.velocity {
            Some(v) => v + (raw - v) * beta,
            None => raw,
        };
        self.last = Some((stamp_ns, *p));
        self.velocity = Some(v);
        self.velocity
    }
}

/// Below this sine of the angle between r̂ and ô the approach counts as head-on: the part of
/// r̂ orthogonal to ô is then shorter than 0.35 (about 20°) and its direction is set by
/// pixel noise and the occlusion rule rather than by the geometry, so the deterministic
/// head-on normal is used instead (a noisy residual would send the point in a random
/// sideways direction, often too little out of the obstacle's path).
pub const HEAD_ON_SIN: f64 = 0.35;

/// Lower edge of the blend into the head-on normal: below this sine of the angle between r̂
/// and ô (about 14.5°) only the head-on normal is used; between it and [`HEAD_ON_SIN`] the
/// two rotated directions are blended smoothly, so the result changes continuously with the
/// geometry (a hard switch jumped by up to ~40° at s ≈ 0 and up to 180° at s = 1).
pub const HEAD_ON_BLEND_SIN: f64 = 0.25;

/// Rotates the repulsive vector away from an approaching obstacle (paper §IV).
///
/// With r̂ = repulsive/‖repulsive‖ and ô = v_O/‖v_O‖: if the obstacle approaches (ô·r̂ > 0),
/// r̂ is turned in the plane of r̂ and ô towards n̂ = normalise(r̂ − (r̂·ô)ô) by the fraction
/// s = min(‖v_O‖ / robot_max_speed_m_s, 1) of the angle between r̂ and n̂; at s = 1 the
/// result is orthogonal to v_O. Head-on (‖r̂ − (r̂·ô)ô‖ < [`HEAD_ON_BLEND_SIN`]), r̂ is
/// instead turned by the fraction s of its angle toward the head-on normal ĥ (in the plane of
/// r̂ and ĥ), which is, in order of preference: world up (+z) made orthogonal to ô (away
/// from the table and the floor), the part of `robot_point_velocity` orthogonal to ô (when ô
/// is near vertical), world +x or +y made orthogonal to ô. Between [`HEAD_ON_BLEND_SIN`] and
/// [`HEAD_ON_SIN`] the two turned directions are blended with a smoothstep weight and
/// renormalised, so the result is continuous in r̂ and ô (at s = 1 except where the two
/// normals are exactly opposite inside that band: no continuous choice of a normal to ô
/// exists over the whole cone, so that one set is left, and ĥ is taken there).
/// World up comes first because a point fleeing along ô has an
/// orthogonal velocity part made of noise: preferring it sent the sweep scenario's tool in
/// random sideways directions (rotation helped at no ball speed; with up first it turns a
/// 1.5–1.7 m/s collision into a 4–5 cm miss). The magnitude is unchanged. A receding or zero or
/// non-finite obstacle velocity, or a zero repulsive vector, returns `repulsive` unchanged.
/// Units: repulsive and robot velocities m/s, world frame; obstacle velocity m/s, world.
pub fn rotate_repulsive(
    repulsive: &Vector3<f64>,
    obstacle_velocity: &Vector3<f64>,
    robot_max_speed_m_s: f64,
    robot_point_velocity: &Vector3<f64>,
) -> Vector3<f64> {
    let mag = repulsive.norm();
    let speed_o = obstacle_velocity.norm();
    if !(mag > 0.0 && mag.is_finite() && speed_o > 0.0 && speed_o.is_finite()) {
        return *repulsive;
    }
    let r_hat = repulsive / mag;
    let o_hat = obstacle_velocity / speed_o;
    let c = r_hat.dot(&o_hat);
    if c <= 0.0 {
        return *repulsive;
    }
    let s = if robot_max_speed_m_s > 0.0 {
        (speed_o / robot_max_speed_m_s).min(1.0)
    } else {
        1.0
    };
    let n_raw = r_hat - o_hat * c;
    let n_len = n_raw.norm();
    let w = smoothstep((n_len - HEAD_ON_BLEND_SIN) / (HEAD_ON_SIN - HEAD_ON_BLEND_SIN));
    if w >= 1.0 {
        return turn_in_plane(&(n_raw / n_len), &o_hat, c, n_len, s) * mag;
    }
    let head_on = turn_toward(&r_hat, &head_on_normal(&o_hat, robot_point_velocity), s);
    if w <= 0.0 {
        return head_on * mag;
    }
    let blend = turn_in_plane(&(n_raw / n_len), &o_hat, c, n_len, s) * w + head_on * (1.0 - w);
    let len = blend.norm();
    if len > 1e-9 {
        blend * (mag / len)
    } else {
        head_on * mag
    }
}

/// 3t² − 2t³ of t clamped to [0, 1].
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// r̂ = sin θ·ô + cos θ·n̂ (θ the angle from n̂ to r̂, from c = r̂·ô and n_len = ‖r̂ − cô‖)
/// turned to keep the angle (1 − s)·θ from n̂.
fn turn_in_plane(
    n_hat: &Vector3<f64>,
    o_hat: &Vector3<f64>,
    c: f64,
    n_len: f64,
    s: f64,
) -> Vector3<f64> {
    if s >= 1.0 {
        return *n_hat;
    }
    let theta = c.atan2(n_len.min(1.0));
    let phi = (1.0 - s) * theta;
    n_hat * phi.cos() + o_hat * phi.sin()
}

/// Unit `r_hat` turned toward unit `target` by the fraction `s` of the angle between them,
/// in their plane (`target` itself at s ≥ 1).
fn turn_toward(r_hat: &Vector3<f64>, target: &Vector3<f64>, s: f64) -> Vector3<f64> {
    if s >= 1.0 {
        return *target;
    }
    let cos = r_hat.dot(target);
    let perp = target - r_hat * cos;
    let sin = perp.norm();
    if sin <= 1e-12 {
        return *r_hat;
    }
    let angle = sin.atan2(cos) * s;
    r_hat * angle.cos() + perp * (angle.sin() / sin)
}

/// A unit vector orthogonal to `o_hat`, chosen deterministically (see [`rotate_repulsive`]).
fn head_on_normal(o_hat: &Vector3<f64>, robot_point_velocity: &Vector3<f64>) -> Vector3<f64> {
    let candidates = [
        Vector3::z(),
        *robot_point_velocity,
        Vector3::x(),
        Vector3::y(),
    ];
    for cand in candidates {
        if !cand.iter().all(|x| x.is_finite()) {
            continue;
        }
        let perp = cand - o_hat * cand.dot(o_hat);
        let len = perp.norm();
        // Accept only a well-conditioned component (≥ 10 % of a unit vector for the fixed
        // axes; any non-negligible part of the robot's own velocity).
        if len > 1e-6 && len >= 0.1 * cand.norm().min(1.0) {
            let n = perp / len;
            // Re-orthogonalise once for exactness.
            let n = n - o_hat * n.dot(o_hat);
            return n / n.norm();
        }
    }
    // Unreachable for a unit o_hat (x, y and z cannot all be near-parallel to it).
    Vector3::x()
}
