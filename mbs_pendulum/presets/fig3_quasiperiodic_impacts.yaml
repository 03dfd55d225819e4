# Fig. 3 analogue (Awrejcewicz & Kudra, section 2): the triple physical pendulum (Table 1
# set C1, the rig's identified model) with a horizontal barrier below joint 1 that the end
# of link 3 (O4) cannot cross, link 1 harmonically forced, restitution e = 0.
# The barrier y = -0.57 m lies above the hanging end (reach 0.594 m with l3 = 0.2 m), so the
# chain comes to lie on it: impacts and stretches of permanent contact (sliding along it).
# Found by a scan of the forcing amplitude and frequency (comparisons/fig3_barrier.py --scan);
# quasi-periodic: two impacts per forcing period, the stroboscopic samples do not repeat
# (no period up to 60 T over 400 T) and a twin start (psi1 + 1e-8 rad) separates only
# linearly (6.6e-8 rad at 200 T, 3.7e-7 rad at 800 T): a torus. It has NO sliding stretch:
# its plastic impacts (v_n+ = 0, then lift-off) each lose one direction, so its spectrum
# has one -inf (fig3_quasiperiodic is the paper-like torus with sliding and two).
name: fig3_quasiperiodic_impacts
description: "Triple pendulum C1 + horizontal barrier under O4, e = 0, sine forcing q = 2.25 N m, f = 0.7 Hz (quasiperiodic, impacts only)"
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
  amplitude_nm: 2.25
  frequency_hz: 0.7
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
