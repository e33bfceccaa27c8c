//! The robot: URDF chains, forward and inverse kinematics, limits, configuration data,
//! singularities, linear moves, and the real arm's error model.
//!
//! Units: metres and radians (degrees only at the command line and the ABB boundary); poses in
//! BF, the URDF's root link. The shipped IRB 140 is `robots/abb_irb140/irb140.urdf`.

mod chain;
mod circular_path;
mod collision_shapes;
mod configuration;
pub mod controller_resolution;
mod error_model;
mod limits;
mod linear_path;
mod opw_arm;
mod singularity;

pub use chain::{
    resolve_package_path, ChainJoint, ChainLink, JointKind, LinkShape, SerialChain, Shape,
};
pub use circular_path::{circular_path, Arc3};
pub use collision_shapes::{
    arm_collision_shapes, parry_shape, shape_distance, shape_from_urdf, z_from_y,
    ArmCollisionShape, FELT_TIP_M,
};
pub use configuration::{configuration, ConfData};
pub use error_model::{RobotErrorModel, TrueRobot, GRAVITY_M_S2};
pub use limits::LIMIT_TOLERANCE;
pub use linear_path::{linear_path, LinearPathOptions};
pub use opw_arm::{Joints, OpwArm};
pub use singularity::{singularities, Singularity, SingularityTolerance};

/// Path of the shipped IRB 140 URDF, relative to the repository root.
pub const IRB140_URDF: &str = "robots/abb_irb140/irb140.urdf";
