# The 2-DOF direct-drive SCARA of the paper (§3) — the ONE place the robot's constants live.
# Units are SI.  Every entry says where it comes from: "paper" (stated there) or "derived" / "project"
# (follows from the paper, or is a decision of this project; the reason is given).
name: paper-scara
sample_time: {value: 0.005, source: "paper §4: T = 5 ms"}

links:
  a1: {value: 0.32, source: "derived: payload terms of p1, p3: a1*a2 = 0.08, a1^2 + a2^2 = 0.165"}
  a2: {value: 0.25, source: "derived: payload term of p2: a2^2 = 0.0625"}

# M(theta) = [[p3 + 2 p1 cos th2, p2 + p1 cos th2], [p2 + p1 cos th2, p2]]
# p_i = base + per_payload_mass * Mp (+ Ip for p2 and p3)
inertia:
  p1: {base: 0.123, per_payload_mass: 0.08, payload_inertia: 0.0, source: "paper §3"}
  p2: {base: 0.138, per_payload_mass: 0.0625, payload_inertia: 1.0, source: "paper §3"}
  p3: {base: 1.676, per_payload_mass: 0.165, payload_inertia: 1.0, source: "paper §3"}

payloads:
  none: {mass: 0.0, inertia: 0.0, source: "paper §3: Mp = 0"}
  paper: {mass: 3.76, inertia: 0.012, source: "paper §3: Mp = 3.76 kg, Ip = 0.012 kg m^2"}

drive:
  volts_full_scale: {value: 10.0, source: "paper §3: driver input -10 V .. 10 V, torque proportional to voltage"}

joints:
  - name: base_joint
    torque_limit: {value: 147.0, source: "paper §3: maximum torque of the base motor"}
    speed_limit: {value: 18.84955592153876, source: "paper §3: 3 rev/s"}
    viscous_friction: {value: 0.24, source: "paper §3: f1 = 0.24 w1 + f1"}
    coulomb_friction: {value: 3.2, source: "paper §3: T1 = 3.2 N m"}
    counts_per_rev: {value: 38400, source: "paper §3: resolver resolution"}
    position_limits: {value: [-3.141592653589793, 3.141592653589793], source: "project: one turn either way (paper gives none)"}
  - name: upper_joint
    torque_limit: {value: 9.8, source: "paper §3: maximum torque of the upper motor"}
    speed_limit: {value: 28.274333882308138, source: "paper §3: 4.5 rev/s"}
    viscous_friction: {value: 0.035, source: "paper §3: f2 = 0.035 w2 + f2"}
    coulomb_friction: {value: 0.17, source: "paper §3: T2 = 0.17 N m"}
    counts_per_rev: {value: 25600, source: "paper §3: resolver resolution"}
    position_limits: {value: [-2.6, 2.6], source: "project: keeps the links from folding onto each other (paper gives none)"}
