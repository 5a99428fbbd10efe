# 3 links, joints 1-2 actuated, joint 3 passive (Theorem 2, m = 2 > l = 1):
# three-link-bare.yaml's arm, law and start, over the bus: AK80-6 limits and
# sensing, the supervisor (the closed-loop PIL's 3-link case).
name: three-link-realistic
description: "3-link arm, joint 3 passive, stabilise q3 at 0 from -1 rad; AK80-6 limits and sensing, supervisor"
firmware:
  model:
    links:
      - {m: 0.3, l: 0.4}
      - {m: 0.25, l: 0.4}
      - {m: 0.2, l: 0.4}
    passive: [3]
  reference:
    - {kind: constant, value: 0.0}
  gains:
    - {Kp: 3.0, Fd: [-1.5, -2.0], P: [2.0, 1.5]}
  loop: {rate_hz: 1000}
  limits: {torque_Nm: 12.0, dq_envelope_rad_s: 22.5}
  supervisor: true
  drives: {profile: AK80-6}
initial: {q: [0.0, 0.3, -1.0], dq: [0.0, 0.0, 1.0]}
simulation: {delay_steps: 0, substeps: 4}
duration_s: 10.0
sensing: drive
