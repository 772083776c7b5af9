//! URDF → [`Chain`]: topology checks, joint data and collision primitives.

use std::collections::HashMap;

use ca_depth::{Capsule, Primitive, Sphere};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::chain::{Chain, DOF, MAX_LINKS};
use crate::error::KinError;

/// Containment tolerance when dropping redundant end spheres, metres.
const CONTAIN_TOL_M: f64 = 1e-9;

/// Builds the chain from a parsed URDF robot.
pub(crate) fn chain_from_robot(robot: &urdf_rs::Robot) -> Result<Chain, KinError> {
    let order = serial_order(robot)?;
    if order.links.len() > MAX_LINKS {
        return Err(KinError::TooManyLinks {
            found: order.links.len(),
            max: MAX_LINKS,
        });
    }
    let movable = order
        .joints
        .iter()
        .filter(|j| !matches!(robot.joints[**j].joint_type, urdf_rs::JointType::Fixed))
        .count();
    for &j in &order.joints {
        let joint = &robot.joints[j];
        use urdf_rs::JointType as T;
        if !matches!(joint.joint_type, T::Revolute | T::Continuous | T::Fixed) {
            return Err(KinError::UnsupportedJoint {
                joint: joint.name.clone(),
                kind: format!("{:?}", joint.joint_type).to_lowercase(),
            });
        }
    }
    if movable != DOF {
        return Err(KinError::JointCount {
            found: movable,
            expected: DOF,
        });
    }

    let num_links = order.links.len();
    let mut chain = Chain {
        link_names: order
            .links
            .iter()
            .map(|&l| robot.links[l].name.clone())
            .collect(),
        joint_names: Default::default(),
        num_links,
        parent_from_link: [Isometry3::identity(); MAX_LINKS],
        joint_of_link: [None; MAX_LINKS],
        link_of_joint: [0; DOF],
        axis_in_link: [Vector3::z_axis(); DOF],
        position_min_rad: [0.0; DOF],
        position_max_rad: [0.0; DOF],
        max_velocity_rad_s: [0.0; DOF],
        max_effort_nm: [0.0; DOF],
        primitives_in_link: Vec::new(),
        ignored_collision_elements: 0,
    };
    let mut next_joint = 0;
    for (k, &j) in order.joints.iter().enumerate() {
        let joint = &robot.joints[j];
        let link = k + 1;
        chain.parent_from_link[link] =
            pose_from_urdf(&joint.origin).ok_or_else(|| KinError::BadJoint {
                joint: joint.name.clone(),
                reason: "origin is not finite".into(),
            })?;
        if matches!(joint.joint_type, urdf_rs::JointType::Fixed) {
            continue;
        }
        fill_joint(&mut chain, next_joint, link, joint)?;
        next_joint += 1;
    }
    for (i, &l) in order.links.iter().enumerate() {
        let link = &robot.links[l];
        let (prims, ignored) = primitives_from_collisions(link)?;
        chain.ignored_collision_elements += ignored;
        chain
            .primitives_in_link
            .extend(prims.into_iter().map(|p| (i, p)));
    }
    Ok(chain)
}

/// Copies one movable joint's axis and limits into the chain.
fn fill_joint(
    chain: &mut Chain,
    j: usize,
    link: usize,
    joint: &urdf_rs::Joint,
) -> Result<(), KinError> {
    let bad = |reason: &str| KinError::BadJoint {
        joint: joint.name.clone(),
        reason: reason.to_string(),
    };
    let axis = Vector3::from(joint.axis.xyz.0);
    if !axis.iter().all(|v| v.is_finite()) || axis.norm() < 1e-9 {
        return Err(bad("axis is zero or not finite"));
    }
    let limit = &joint.limit;
    let (lower, upper) = match joint.joint_type {
        urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (limit.lower, limit.upper),
    };
    if lower.is_nan() || upper.is_nan() || lower > upper {
        return Err(bad("position limits are not an ordered pair of numbers"));
    }
    if !(limit.velocity.is_finite() && limit.velocity > 0.0) {
        return Err(bad("velocity limit must be a positive number"));
    }
    if !(limit.effort.is_finite() && limit.effort >= 0.0) {
        return Err(bad("effort limit must be a non-negative number"));
    }
    chain.joint_names[j] = joint.name.clone();
    chain.joint_of_link[link] = Some(j);
    chain.link_of_joint[j] = link;
    chain.axis_in_link[j] = Unit::new_normalize(axis);
    chain.position_min_rad[j] = lower;
    chain.position_max_rad[j] = upper;
    chain.max_velocity_rad_s[j] = limit.velocity;
    chain.max_effort_nm[j] = limit.effort;
    Ok(())
}

/// Link and joint indices (into the URDF vectors) along the chain, base to tip.
struct SerialOrder {
    links: Vec<usize>,
    joints: Vec<usize>,
}

/// Checks that the URDF is one serial chain and orders it from the root.
fn serial_order(robot: &urdf_rs::Robot) -> Result<SerialOrder, KinError> {
    let not_serial = |reason: String| KinError::NotSerial { reason };
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, link) in robot.links.iter().enumerate() {
        if index.insert(link.name.as_str(), i).is_some() {
            return Err(not_serial(format!("duplicate link {:?}", link.name)));
        }
    }
    if robot.links.is_empty() {
        return Err(not_serial("no links".into()));
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        let find = |name: &str| {
            index.get(name).copied().ok_or_else(|| {
                not_serial(format!(
                    "joint {:?} refers to unknown link {name:?}",
                    joint.name
                ))
            })
        };
        let parent = find(&joint.parent.link)?;
        let child = find(&joint.child.link)?;
        if parent_joint[child].replace(j).is_some() {
            return Err(not_serial(format!(
                "link {:?} has more than one parent joint",
                joint.child.link
            )));
        }
        if child_joint[parent].replace(j).is_some() {
            return Err(not_serial(format!(
                "link {:?} has more than one child joint (a branch)",
                joint.parent.link
            )));
        }
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let [root] = roots[..] else {
        let names: Vec<&str> = roots
            .iter()
            .map(|&l| robot.links[l].name.as_str())
            .collect();
        return Err(not_serial(format!(
            "expected one root link, found {}: {names:?}",
            roots.len()
        )));
    };
    let mut order = SerialOrder {
        links: vec![root],
        joints: Vec::new(),
    };
    let mut link = root;
    while let Some(j) = child_joint[link] {
        order.joints.push(j);
        link = index[robot.joints[j].child.link.as_str()];
        order.links.push(link);
        if order.links.len() > robot.links.len() {
            return Err(not_serial("the joints form a cycle".into()));
        }
    }
    if order.links.len() != robot.links.len() {
        return Err(not_serial(format!(
            "{} links are not connected to the root {:?}",
            robot.links.len() - order.links.len(),
            robot.links[root].name
        )));
    }
    Ok(order)
}

/// URDF `<origin xyz rpy>` as an isometry (rpy: fixed-axis roll about x, pitch about y,
/// yaw about z, i.e. R = Rz(yaw)·Ry(pitch)·Rx(roll)); `None` if not finite.
fn pose_from_urdf(pose: &urdf_rs::Pose) -> Option<Isometry3<f64>> {
    let [x, y, z] = pose.xyz.0;
    let [roll, pitch, yaw] = pose.rpy.0;
    if ![x, y, z, roll, pitch, yaw].iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    ))
}

/// Collision elements of one link as primitives in the link frame, and the count of
/// ignored (mesh) elements. See the crate docs for the rules.
fn primitives_from_collisions(link: &urdf_rs::Link) -> Result<(Vec<Primitive>, usize), KinError> {
    let bad = |reason: &str| KinError::BadGeometry {
        link: link.name.clone(),
        reason: reason.to_string(),
    };
    let size_ok = |v: f64| v.is_finite() && v >= 0.0;
    let mut prims = Vec::new();
    let mut ignored = 0;
    for collision in &link.collision {
        let link_from_geom = pose_from_urdf(&collision.origin).ok_or_else(|| bad("origin"))?;
        let prim = match &collision.geometry {
            urdf_rs::Geometry::Cylinder { radius, length }
            | urdf_rs::Geometry::Capsule { radius, length } => {
                if !size_ok(*radius) || !size_ok(*length) {
                    return Err(bad("cylinder radius/length must be non-negative numbers"));
                }
                Primitive::Capsule(Capsule {
                    a: link_from_geom * Point3::new(0.0, 0.0, -0.5 * length),
                    b: link_from_geom * Point3::new(0.0, 0.0, 0.5 * length),
                    radius_m: *radius,
                })
            }
            urdf_rs::Geometry::Sphere { radius } => {
                if !size_ok(*radius) {
                    return Err(bad("sphere radius must be a non-negative number"));
                }
                Primitive::Sphere(Sphere {
                    center: link_from_geom * Point3::origin(),
                    radius_m: *radius,
                })
            }
            urdf_rs::Geometry::Box { size } => {
                if !size.0.iter().all(|v| size_ok(*v)) {
                    return Err(bad("box size must be non-negative numbers"));
                }
                Primitive::Sphere(Sphere {
                    center: link_from_geom * Point3::origin(),
                    radius_m: 0.5 * Vector3::from(size.0).norm(),
                })
            }
            urdf_rs::Geometry::Mesh { .. } => {
                ignored += 1;
                continue;
            }
        };
        prims.push(prim);
    }
    Ok((drop_contained_spheres(prims), ignored))
}

/// Removes spheres that lie inside another primitive of the same link (the end caps that
/// turn a URDF cylinder into a capsule for standard tools are redundant for us).
fn drop_contained_spheres(prims: Vec<Primitive>) -> Vec<Primitive> {
    let mut kept: Vec<Primitive> = Vec::with_capacity(prims.len());
    for (i, prim) in prims.iter().enumerate() {
        let Primitive::Sphere(s) = prim else {
            kept.push(*prim);
            continue;
        };
        // A sphere is redundant if some capsule, or some other sphere (an earlier one when
        // both are equal), contains it: distance from its centre to the other's surface ≤ −r.
        let contained = prims.iter().enumerate().any(|(k, other)| {
            let equal = other == prim;
            k != i
                && (!equal || k < i)
                && other.distance_to_point(&s.center) + s.radius_m <= CONTAIN_TOL_M
        });
        if !contained {
            kept.push(*prim);
        }
    }
    kept
}
