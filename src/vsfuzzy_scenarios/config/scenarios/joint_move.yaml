name: joint_move
description: Paper §4 joint-space test - both joints 0 -> 1.0 rad by a 7th-order polynomial in 1.5 s, hold to 3.5 s.
planner: {path: joint, joint.start: [0.0, 0.0], joint.goal: [1.0, 1.0], joint.move_time: 1.5, joint.hold: 2.0}
sim: {payload_mass: 0.0, payload_inertia: 0.0, quantise: true}
controller: {controller: vsfuzzy}
