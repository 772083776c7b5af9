//! Control-point spheres on the links and the table/elbow null-space gradient.

use nalgebra::Point3;

use crate::chain::{Chain, LinkPoses, Matrix3x7, DOF};
use crate::error::KinError;

/// One control sphere fixed to a link, as written in config.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControlPointSpec {
    /// Unique name (used in records and summaries).
    pub name: String,
    /// URDF link the sphere is attached to.
    pub link: String,
    /// Sphere centre in the link frame, metres.
    pub offset_in_link_m: [f64; 3],
    /// Sphere radius, metres (distances are measured from its surface).
    pub radius_m: f64,
}

/// The default control points for `models/lwr4.urdf`: the tool point first (the primary,
/// end-effector point of the paper), then 9 spheres down the arm at about 0.1 m spacing
/// from the wrist (A6) to the shoulder (A2).
///
/// Radius 0.09 m at ≤ 0.1 m spacing covers the 0.07 m link capsules completely along the
/// straight segments: between two centres 0.1 m apart the union of the spheres still has
/// radius √(0.09² − 0.05²) ≈ 0.075 m. Below A2 the arm cannot move, so no points there.
pub fn default_control_points() -> Vec<ControlPointSpec> {
    let p = |name: &str, link: usize, z: f64, radius_m: f64| ControlPointSpec {
        name: name.to_string(),
        link: if link == 8 {
            "lwr_tool".to_string()
        } else {
            format!("lwr_link_{link}")
        },
        offset_in_link_m: [0.0, 0.0, z],
        radius_m,
    };
    vec![
        p("tool", 8, 0.0, 0.10),
        p("wrist", 6, 0.0, 0.09),
        p("forearm_2", 5, 0.095, 0.09),
        p("forearm_1", 5, 0.0, 0.09),
        p("forearm_0", 4, 0.1, 0.09),
        p("elbow", 4, 0.0, 0.09),
        p("upper_arm_2", 3, 0.1, 0.09),
        p("upper_arm_1", 3, 0.0, 0.09),
        p("upper_arm_0", 2, 0.1, 0.09),
        p("shoulder", 2, 0.0, 0.09),
    ]
}

/// Resolved control points: link indices, offsets and radii in flat arrays.
#[derive(Debug, Clone)]
pub struct ControlPoints {
    names: Vec<String>,
    links: Vec<usize>,
    offsets_in_link_m: Vec<Point3<f64>>,
    radii_m: Vec<f64>,
}

impl ControlPoints {
    /// Resolves `specs` against `chain`.
    ///
    /// # Errors
    /// [`KinError::UnknownLink`] for a link the chain lacks; [`KinError::BadParameter`] for
    /// an empty list, a duplicate name, a non-finite offset or a negative/non-finite radius.
    pub fn new(chain: &Chain, specs: &[ControlPointSpec]) -> Result<ControlPoints, KinError> {
        if specs.is_empty() {
            return Err(KinError::BadParameter {
                what: "control points".into(),
                reason: "at least one (the tool point) is required".into(),
            });
        }
        let mut points = ControlPoints {
            names: Vec::with_capacity(specs.len()),
            links: Vec::with_capacity(specs.len()),
            offsets_in_link_m: Vec::with_capacity(specs.len()),
            radii_m: Vec::with_capacity(specs.len()),
        };
        for spec in specs {
            let bad = |reason: &str| KinError::BadParameter {
                what: format!("control point {:?}", spec.name),
                reason: reason.to_string(),
            };
            if points.names.contains(&spec.name) {
                return Err(bad("duplicate name"));
            }
            let link = chain
                .link_index(&spec.link)
                .ok_or_else(|| KinError::UnknownLink {
                    what: "control point",
                    name: spec.name.clone(),
                    link: spec.link.clone(),
                })?;
            if !spec.offset_in_link_m.iter().all(|v| v.is_finite()) {
                return Err(bad("offset_in_link_m must be finite"));
            }
            if !(spec.radius_m.is_finite() && spec.radius_m >= 0.0) {
                return Err(bad("radius_m must be a non-negative number"));
            }
            points.names.push(spec.name.clone());
            points.links.push(link);
            points
                .offsets_in_link_m
                .push(Point3::from(spec.offset_in_link_m));
            points.radii_m.push(spec.radius_m);
        }
        Ok(points)
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Always false (construction requires at least one point).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Point names, in config order (index 0 is the tool point).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Sphere radius of point `i`, metres (0 if out of range).
    pub fn radius_m(&self, i: usize) -> f64 {
        self.radii_m.get(i).copied().unwrap_or(0.0)
    }

    /// Link index of point `i` (0, the base, if out of range).
    pub fn link(&self, i: usize) -> usize {
        self.links.get(i).copied().unwrap_or(0)
    }

    /// Centre of point `i` in its link frame, metres (origin if out of range).
    pub fn offset(&self, i: usize) -> Point3<f64> {
        self.offsets_in_link_m
            .get(i)
            .copied()
            .unwrap_or_else(Point3::origin)
    }

    /// Writes the sphere centres in the world frame (metres) for `poses`; writes
    /// `min(out.len(), len())` entries. No allocation.
    pub fn positions_in_world(&self, poses: &LinkPoses, out: &mut [Point3<f64>]) {
        for ((slot, link), offset) in out.iter_mut().zip(&self.links).zip(&self.offsets_in_link_m) {
            *slot = poses.world_from_link(*link) * offset;
        }
    }

    /// Position Jacobian (m/rad, world frame) of point `i`; zero if out of range.
    pub fn jacobian(&self, chain: &Chain, poses: &LinkPoses, i: usize) -> Matrix3x7<f64> {
        match (self.links.get(i), self.offsets_in_link_m.get(i)) {
            (Some(link), Some(offset)) => chain.point_jacobian(poses, *link, offset),
            _ => Matrix3x7::zeros(),
        }
    }
}

/// A point watched by [`TableAvoidance`], as written in config.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TablePointSpec {
    /// URDF link the point is fixed to.
    pub link: String,
    /// The point in the link frame, metres.
    #[serde(default)]
    pub offset_in_link_m: [f64; 3],
}

/// Parameters of the elbow/table null-space task (paper §V).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableAvoidanceParams {
    /// Points kept above the table. Default: the elbow, origin of `lwr_link_4` (A4).
    pub points: Vec<TablePointSpec>,
    /// Table top height in the world frame, metres (SPEC §2: 0).
    pub table_height_m: f64,
    /// Required height of each point above the table top, metres. Default 0.20.
    pub clearance_m: f64,
    /// Gain k, 1/(m·s): q̇ = k·(h_min − h)·J_zᵀ per point below h_min. Default 2.0.
    pub gain: f64,
}

impl Default for TableAvoidanceParams {
    fn default() -> Self {
        TableAvoidanceParams {
            points: vec![TablePointSpec {
                link: "lwr_link_4".into(),
                offset_in_link_m: [0.0; 3],
            }],
            table_height_m: 0.0,
            clearance_m: 0.20,
            gain: 2.0,
        }
    }
}

/// Null-space gradient that lifts watched points (the elbow) above the table plus a
/// clearance (paper §V: unmodelled robot points versus fixed obstacles).
///
/// With h_k the world z of point k and h_min = table_height_m + clearance_m, the cost
/// H(q) = ½ Σ_k max(0, h_min − h_k)² is descended: q̇₀ = −k·∇H = k Σ_k max(0, h_min − h_k)·J_z,kᵀ,
/// where J_z,k is the z row of the point's position Jacobian. It is zero when every point is
/// high enough, continuous at the threshold, and meant to be projected: q̇ = J⁺ẋ + N·q̇₀.
#[derive(Debug, Clone)]
pub struct TableAvoidance {
    links: Vec<usize>,
    offsets_in_link_m: Vec<Point3<f64>>,
    min_height_m: f64,
    gain: f64,
}

impl TableAvoidance {
    /// Resolves the points against `chain` and checks the numbers.
    ///
    /// # Errors
    /// [`KinError::UnknownLink`] or [`KinError::BadParameter`] (non-finite values, negative
    /// gain).
    pub fn new(chain: &Chain, params: &TableAvoidanceParams) -> Result<TableAvoidance, KinError> {
        let bad = |what: &str, reason: &str| KinError::BadParameter {
            what: format!("table avoidance {what}"),
            reason: reason.to_string(),
        };
        if !params.table_height_m.is_finite() || !params.clearance_m.is_finite() {
            return Err(bad("table_height_m/clearance_m", "must be finite"));
        }
        if !(params.gain.is_finite() && params.gain >= 0.0) {
            return Err(bad("gain", "must be a non-negative number"));
        }
        let mut links = Vec::with_capacity(params.points.len());
        let mut offsets = Vec::with_capacity(params.points.len());
        for (i, point) in params.points.iter().enumerate() {
            let link = chain
                .link_index(&point.link)
                .ok_or_else(|| KinError::UnknownLink {
                    what: "table point",
                    name: i.to_string(),
                    link: point.link.clone(),
                })?;
            if !point.offset_in_link_m.iter().all(|v| v.is_finite()) {
                return Err(bad("offset_in_link_m", "must be finite"));
            }
            links.push(link);
            offsets.push(Point3::from(point.offset_in_link_m));
        }
        Ok(TableAvoidance {
            links,
            offsets_in_link_m: offsets,
            min_height_m: params.table_height_m + params.clearance_m,
            gain: params.gain,
        })
    }

    /// Joint velocity q̇₀ (rad/s) that raises the watched points below table + clearance;
    /// zero when all are high enough. No allocation.
    pub fn gradient(&self, chain: &Chain, poses: &LinkPoses) -> [f64; DOF] {
        let mut qdot = [0.0; DOF];
        for (link, offset) in self.links.iter().zip(&self.offsets_in_link_m) {
            let height_m = (poses.world_from_link(*link) * offset).z;
            let deficit_m = self.min_height_m - height_m;
            if deficit_m.is_nan() || deficit_m <= 0.0 {
                continue;
            }
            let jac = chain.point_jacobian(poses, *link, offset);
            for (j, slot) in qdot.iter_mut().enumerate() {
                *slot += self.gain * deficit_m * jac[(2, j)];
            }
        }
        qdot
    }

    /// h_min = table_height_m + clearance_m, metres (world z).
    pub fn min_height_m(&self) -> f64 {
        self.min_height_m
    }
}
