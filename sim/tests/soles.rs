//! The clearance between the two feet (`World::sole_clearance`): positive while the project OP3
//! stands, zero (touching) once the hip yaws turn one foot onto the other, and reset with the
//! world. The project's MJCF makes the two soles collide, so they meet and stop there instead of
//! passing through each other.

mod common;

use firmware_bridge::{JointCommand, ServoBus};
use synergait_sim::World;

/// Steps `seconds` with every joint at the standing pose, the hip yaws at `yaw` (right) and
/// `-yaw` (left, mirrored), rad.
fn hold(w: &mut World, yaw: f64, seconds: f64) {
    let names = w.joint_names(0).unwrap().to_vec();
    let mut pose: Vec<JointCommand> = w.stand_pose(0).unwrap().iter().map(|&p| JointCommand { position: p }).collect();
    for (n, c) in names.iter().zip(pose.iter_mut()) {
        match n.as_str() {
            "r_hip_yaw" => c.position += yaw,
            "l_hip_yaw" => c.position -= yaw,
            _ => {}
        }
    }
    for _ in 0..(seconds / w.control_dt()).round() as usize {
        w.bus(0).unwrap().write_targets(&pose).unwrap();
        w.tick();
    }
}

#[test]
fn the_feet_keep_clear_standing_and_meet_without_passing_through_when_the_hips_turn_them_together() {
    let mut w = World::single(common::own_op3()).unwrap();
    hold(&mut w, 0.0, 0.5);
    let c = w.sole_clearance(0).unwrap();
    println!("standing: {c:?}");
    // Ankles 0.07 m apart, soles 0.078 m wide and 0.0125 m outboard: a gap of about 17 mm.
    assert!(c.ticks > 0 && c.touching_ticks == 0 && c.min_m > 0.01 && c.min_m < 0.03, "{c:?}");
    // Toes or heels in by 0.45 rad: the toe and the heel are 63.5 mm ahead of and behind the ankle.
    let mut turned = Vec::new();
    for yaw in [0.45, -0.45] {
        let mut w = World::single(common::own_op3()).unwrap();
        hold(&mut w, yaw, 1.0);
        turned.push(w.sole_clearance(0).unwrap());
    }
    println!("hip yaws ±0.45 rad: {turned:?}");
    let toes_in = turned.iter().min_by(|a, b| a.min_m.total_cmp(&b.min_m)).unwrap();
    assert!(toes_in.touching_ticks > 0, "one way the soles meet: {turned:?}");
    // Both ways the toe or the heel would reach 10 mm or more into the other sole; the contact
    // between the soles stops them at its softness (under 2 mm).
    assert!(turned.iter().all(|c| c.min_m > -0.002), "the soles do not pass through each other: {turned:?}");
    w.reset();
    assert_eq!(w.sole_clearance(0).unwrap().ticks, 0, "reset clears it");
    assert!(w.sole_clearance(1).is_err(), "no robot 1");
}
