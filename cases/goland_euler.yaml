# Clean Goland wing (cases/goland_altitude.yaml for the structure and its sources) on the 3D
# Euler model: an O-H grid around the 4 % parabolic-arc half wing (root on a symmetry
# plane, far field 20 root chords out), rigid chordwise sections about the elastic axis
# moving with the beam. Altitude sweep at a fixed Mach number, so the analysis is
# Mach-matched. The coarse grid (~41k cells) is the founding study's coarse Goland size.
name: goland_euler
description: "Clean Goland wing, 3D Euler (O-H grid), altitude sweep at Mach 0.5"

structure:
  model: beam
  semispan: 6.096            # m (20 ft)
  chord: 1.8288              # m (6 ft)
  elastic_axis: 0.33         # fraction of chord from the leading edge
  centre_of_gravity: 0.43
  mass_per_length: 35.71     # kg/m
  I_alpha: 8.64              # kg m
  EI: 9.77e6                 # N m^2
  GJ: 0.987e6                # N m^2
  elements: 20
  modes: 4
  damping: 0.0

aero:
  model: euler3d
  section: parabolic4
  level: coarse
  alpha_deg: 0.0
  backend: auto
  cache_dir: out/goland_euler/cache

flight:
  mach: 0.5
  altitude_km: 0.0
  sweep:
    parameter: altitude
    start: 0.0
    stop: 12.0
    steps: 13

analyses:
  track: {modes: null}
  flutter: {parameter: altitude}
  output: {directory: out/goland_euler}
