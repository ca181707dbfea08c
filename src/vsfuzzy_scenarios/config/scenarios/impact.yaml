name: impact
description: The 200 mm/s square with a 100 N push for 20 ms at the upper link's tip, perpendicular to the link, mid-way along the second side (t = 2.0 s) - the paper's Fig. 10(g).
planner: {path: square, v_max: 0.2}
sim: {payload_mass: 0.0, payload_inertia: 0.0, quantise: true, disturbance.force: [0.0, 100.0], disturbance.frame: link, disturbance.start: 2.0, disturbance.duration: 0.02}
controller: {controller: vsfuzzy}
