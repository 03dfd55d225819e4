# Bundled impact example with e > 0: the triple pendulum of Table 1 set C1 (paper units,
# as in c1.yaml), square-wave forcing at 0.5 Hz, and a rigid angle stop that link 1 hits
# when it swings past psi1 = 0.2 rad (Newton restitution e = 0.8). The attractor has
# repeated impacts and no permanent contact, so every saltation matrix is regular
# (det S = e^2) and the exponents obey sum = <div f> + (impacts / t) log e^2
# (mbs-pendulum lyapunov c1_stop; comparisons/lyapunov_checks.py).
name: c1_stop
description: "C1 with a rigid stop on link 1 at psi1 <= 0.2 rad (e = 0.8), square wave 0.5 Hz: repeated impacts, no sliding"
gravity_mps2: 9.81
chain:
  lumped:
    units: paper
    B: [1641.3, 1390.9, 164.50]
    N: {"12": 1112.6, "13": 199.92, "23": 257.15}
    M: [875.00, 633.13]
resistance:
  units: paper
  convention: paper        # one c; joint 1 has 2c (four bearings), joints 2, 3 have c
  dry_torque: [97.53, 13.77, 6.61]
  eps_s: 6.77
  viscous: 0.532
forcing:
  type: square             # eq. 4
  amplitude_nm: 1.718
  frequency_hz: 0.5
  phase_rad: 0.0
  duty: 0.5
initial:
  psi_rad: [0.0, 0.0, 0.0]
  omega_rad_s: [0.0, 0.0, 0.0]
limiters:
  - type: angle_stop
    name: stop
    link: 1
    side: max
    angle_rad: 0.2
    restitution: 0.8
simulation:
  t_end_s: 20.0
  sample_rate_hz: 100.0
  backend: analytic
  rtol: 1.0e-10
  atol: 1.0e-12
