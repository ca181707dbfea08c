name: triangle_400
description: The default triangle, centred at (0.35, 0) m, at 400 mm/s, LSPB sides (1/6, 2/3, 1/6), 0.5 s hold, no payload.
planner: {path: triangle, v_max: 0.4}
sim: {payload_mass: 0.0, payload_inertia: 0.0, quantise: true}
controller: {controller: vsfuzzy}
