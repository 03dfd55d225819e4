# Piston - connecting rod - crankshaft as a special case of the triple physical pendulum
# (Awrejcewicz & Kudra, section 2 and Fig. 2): link 1 the crank (with the flywheel), link 2
# the connecting rod, link 3 the piston hanging from the piston pin O3. The cylinder axis is
# the vertical through joint 1 (the crankshaft), the cylinder below it: psi1 = 0 is top dead
# centre. Two points of the piston (crown land 15 mm beyond the pin, skirt end 20 mm before
# it) are kept within the bore by slots with the radial piston-to-cylinder clearance; the pin
# O3 moves across the axis within that clearance and the piston impacts the wall, e = 0.5.
#
# Dimensions and loads (SI), plausible for a small single-cylinder four-stroke engine:
#   bore 68 mm x stroke 45 mm (crank radius 22.5 mm): the class of a 160 cm^3 utility engine
#     (e.g. Honda GX160: 68 x 45 mm, maker's specification);
#   connecting rod 85 mm (L/r = 3.8, within the 3-4 typical of small and medium engines,
#     Heywood, Internal Combustion Engine Fundamentals, 1988, sec. 2.2);
#   piston + pin 0.20 kg, rod 0.15 kg with its centre of mass 25 mm from the big end
#     (aluminium parts of this size; our estimate);
#   crank + flywheel: 0.05 kg m^2 about the shaft, balanced (s1 = 0.5 mm): our estimate for a
#     recoil-started engine's flywheel (it keeps the speed within ~1 % over the cycle);
#   radial clearance 0.04 mm (service-manual ranges for aluminium pistons: 0.02-0.06 mm);
#   1500 rpm, no gas pressure and no friction: the loads are the inertia forces of the
#     reciprocating masses (and gravity); the flywheel carries the crank through.
name: piston
description: Piston-connecting rod-crankshaft as a triple pendulum, piston slap in the bore clearance, e = 0.5
gravity_mps2: 9.81
chain:
  links:
    - {mass_kg: 3.0, com_m: 0.0005, inertia_com_kgm2: 0.05, length_m: 0.0225}     # crank + flywheel
    - {mass_kg: 0.15, com_m: 0.025, inertia_com_kgm2: 1.3e-4, length_m: 0.085}    # connecting rod
    - {mass_kg: 0.20, com_m: 0.003, inertia_com_kgm2: 1.2e-4, length_m: 0.03}     # piston (+ pin)
resistance:
  convention: per_joint
  dry_torque: [0.0, 0.0, 0.0]
  eps_s: 1000.0
  viscous: [0.0, 0.0, 0.0]
forcing:
  type: none
initial:                       # top dead centre, 1500 rpm; rod and piston velocities consistent
  psi_rad: [0.0, 0.0, 0.0]     # with the pin on the axis: psi2_dot = -r psi1_dot / L, psi3_dot = 0
  omega_rad_s: [157.07963267948966, -41.5799027681002, 0.0]
limiters:
  - {type: slot, name: crown, link: 3, point_m: 0.015, direction: [0.0, 1.0], center_m: 0.0,
     half_width_m: 4.0e-5, restitution: 0.5}
  - {type: slot, name: skirt, link: 3, point_m: -0.020, direction: [0.0, 1.0], center_m: 0.0,
     half_width_m: 4.0e-5, restitution: 0.5}
contact_model:
  stiffness: 1.0e8             # N/m, the Exudyn penalty contact (crosscheck)
simulation:
  t_end_s: 0.16                # four revolutions (two four-stroke cycles)
  sample_rate_hz: 20000.0
  backend: analytic
  rtol: 1.0e-10
  atol: 1.0e-12
