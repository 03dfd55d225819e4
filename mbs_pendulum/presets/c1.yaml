# Preset C1 of Table 1 (Awrejcewicz & Kudra): the real rig's triple physical pendulum,
# dry friction with identified eps and viscous damping: the paper's final model.
# Numbers are in the paper's units (units: paper) and converted to SI on load:
#   B, N [kg cm^2] x 1e-4 -> kg m^2;  M [N cm] x 1e-2 -> N m;
#   T [N mm] x 1e-3 -> N m;  c [N mm s] x 1e-3 -> N m s;  eps [s].
# The table's second "N12" row is N13; M3 = M2 N13/N12 is derived (M has 2 entries).
name: C1
description: Triple physical pendulum, Table 1 set C1, square-wave forcing of link 1 (q = 1.718 N m)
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
  frequency_hz: 0.2        # one of the identification runs (periodic response)
  phase_rad: 0.0
  duty: 0.5
initial:
  psi_rad: [0.0, 0.0, 0.0]
  omega_rad_s: [0.0, 0.0, 0.0]
simulation:
  t_end_s: 20.0
  sample_rate_hz: 100.0
  backend: analytic
  rtol: 1.0e-10
  atol: 1.0e-12
