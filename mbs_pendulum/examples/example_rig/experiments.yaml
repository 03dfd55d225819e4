# Bundled example: written by `mbs-pendulum virtual-rig` from the C1 model with an undeclared
# quadratic air drag on link 3 (kd = 2e-3 N m s^2), its square-wave drive running in continuous time
# (switches between samples); `mbs-pendulum close-loop example-rig` should name the drag.
rig: 'virtual rig: Triple physical pendulum, Table 1 set C1, square-wave forcing of
  link 1 (q = 1.718 N m)'
links: 3
sample_rate_hz: 40.0
forcing:
  amplitude_nm: 1.718
  alpha: 0.5
source: mbs-pendulum virtual rig
experiments:
- name: periodic_0.20Hz
  file: periodic_0.20Hz.csv
  kind: periodic
  frequency_hz: 0.2
- name: periodic_0.35Hz
  file: periodic_0.35Hz.csv
  kind: periodic
  frequency_hz: 0.35
- name: decaying_0.50Hz
  file: decaying_0.50Hz.csv
  kind: decaying
  frequency_hz: 0.5
