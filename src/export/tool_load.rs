//! The tool's load for the controller (`loaddata` in a RAPID `tooldata`): its mass and centre
//! of gravity in tool0, summed from the robot's URDF over the links fixed after the flange.

use nalgebra::{Point3, Vector3};

use crate::error::{Error, Result};
use crate::robot::OpwArm;

/// The tool's mass and centre of gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolLoad {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of gravity in tool0 (m).
    pub cog_tool0_m: Vector3<f64>,
}

/// The tool of `arm`'s URDF: every link fixed after the last joint's own link (the flange,
/// the robot's), each link's mass at its centre of mass carried into tool0 by the chain's
/// fixed transforms. An error when those links have no mass: the controller needs the
/// tool's load for its dynamics, and a RAPID `loaddata` of 0 kg is refused.
pub fn tool_load(arm: &OpwArm) -> Result<ToolLoad> {
    let chain = &arm.chain;
    let n = chain.joints.len();
    let q = [0.0; 6];
    let tool0 = arm.forward(&q, "tool0")?;
    let mut mass = 0.0;
    let mut moment = Vector3::zeros();
    for link in chain.links.iter().filter(|l| l.after_joints == n).skip(1) {
        if link.mass <= 0.0 {
            continue;
        }
        let tool0_from_link = tool0.inverse() * arm.forward(&q, &link.name)?;
        let c = tool0_from_link * Point3::from(link.centre_of_mass);
        mass += link.mass;
        moment += link.mass * c.coords;
    }
    if mass <= 0.0 {
        return Err(Error::InvalidArgument {
            name: "robot URDF".into(),
            message: format!(
                "{}: no link fixed after the flange has a mass, so the tool's load (RAPID \
                 loaddata) is unknown: give the tool's links <inertial> masses",
                chain.name
            ),
        });
    }
    Ok(ToolLoad {
        mass_kg: mass,
        cog_tool0_m: moment / mass,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::SerialChain;

    #[test]
    fn the_irb140_tool_is_its_nozzle_and_led_box() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/abb_irb140/irb140.urdf");
        let arm = OpwArm::new(SerialChain::from_urdf_file(&path).unwrap()).unwrap();
        let load = tool_load(&arm).unwrap();
        // By hand from the URDF: the nozzle 0.4 kg at (0, 0, 50) mm in tool0, the LED box
        // 0.3 kg at its frame; the flange link's 0.5 kg is the robot's.
        assert!((load.mass_kg - 0.7).abs() < 1e-12, "{load:?}");
        let tool0 = arm.forward(&[0.0; 6], "tool0").unwrap();
        let box_at = (tool0.inverse() * arm.forward(&[0.0; 6], "led_box").unwrap())
            .translation
            .vector;
        let want: Vector3<f64> = (0.4 * Vector3::new(0.0, 0.0, 0.05) + 0.3 * box_at) / 0.7;
        assert!(
            (load.cog_tool0_m - want).norm() < 1e-12,
            "{load:?} vs {want:?}"
        );
    }

    #[test]
    fn the_two_led_tool_is_its_nozzle_and_two_clips() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("robots/abb_irb140/irb140_axis_leds.urdf");
        let arm = OpwArm::new(SerialChain::from_urdf_file(&path).unwrap()).unwrap();
        let load = tool_load(&arm).unwrap();
        // By hand from the URDF: the nozzle 0.4 kg at (0, 0, 50) mm in tool0, the two clips
        // 0.02 kg each at (-11, 0, 128) and (-23, 0, 50) mm: 0.44 kg at
        // ((-0.22 - 0.46) / 0.44, 0, (20 + 2.56 + 1) / 0.44) = (-1.5455, 0, 53.5455) mm.
        assert!((load.mass_kg - 0.44).abs() < 1e-12, "{load:?}");
        let want = Vector3::new(-0.68 / 0.44, 0.0, 23.56 / 0.44) * 1e-3;
        assert!(
            (load.cog_tool0_m - want).norm() < 1e-12,
            "{load:?} vs {want:?}"
        );
    }
}
