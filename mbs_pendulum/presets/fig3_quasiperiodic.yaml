# Fig. 3 analogue (Awrejcewicz & Kudra, section 2): the triple physical pendulum (Table 1
# set C1, the rig's identified model) with a horizontal barrier below joint 1 that the end
# of link 3 (O4) cannot cross, link 1 harmonically forced, restitution e = 0.
# The barrier y = -0.57 m lies above the hanging end (reach 0.594 m with l3 = 0.2 m), so the
# chain comes to lie on it: impacts and stretches of permanent contact (sliding along it).
# Found by a scan of the forcing amplitude and frequency (comparisons/fig3_barrier.py --scan);
# Quasi-periodic WITH sliding, as in the paper's Fig. 3(b): found by a scan of Lyapunov
# spectra (q = 1.75-2.5 N m, f = 0.55-0.95 Hz, then 0.69-0.72 Hz in steps of 0.0025 Hz at
# q = 2 N m), just past the frequency where a periodic sliding orbit's complex multiplier
# pair leaves the unit circle. Per forcing period four impacts and two stretches of
# permanent contact; the stroboscopic samples do not repeat (no period up to 24 T over
# 400 T) and a twin start (psi1 + 1e-8 rad) stays within 1.1e-7 rad: a torus. Spectrum
# (1000 periods after 200): 0.0012, 0, -0.026, -0.427, -0.429, -inf, -inf 1/s.
name: fig3_quasiperiodic
description: "Triple pendulum C1 + horizontal barrier under O4, e = 0, sine forcing q = 2.0 N m, f = 0.6975 Hz (quasiperiodic, with sliding)"
gravity_mps2: 9.81
chain:
  lumped:
    units: paper
    B: [1641.3, 1390.9, 164.50]
    N: {"12": 1112.6, "13": 199.92, "23": 257.15}
    M: [875.00, 633.13]
    last_length_m: 0.2
resistance:
  units: paper
  convention: paper
  dry_torque: [97.53, 13.77, 6.61]
  eps_s: 6.77
  viscous: 0.532
forcing:
  type: sine
  amplitude_nm: 2.0
  frequency_hz: 0.6975
  phase_rad: 0.0
initial:
  psi_rad: [0.5, 0.5, 0.5]      # O4 at y = -0.521 m, above the barrier
  omega_rad_s: [0.0, 0.0, 0.0]
limiters:
  - type: line
    name: barrier
    link: 3
    point_m: 0.2                 # O4, the end of link 3
    normal: [0.0, 1.0]
    offset_m: -0.57              # y_O4 >= -0.57 m
    restitution: 0.0
contact_model:
  stiffness: 1.0e6               # N/m, the Exudyn penalty contact (crosscheck)
simulation:
  t_end_s: 200.0
  sample_rate_hz: 100.0
  backend: analytic
  rtol: 1.0e-10
  atol: 1.0e-12
