# Goland wing with a tip store whose chordwise position is uncertain, on the 3D Euler model
# at the founding study's condition: M 0.91, alpha 0, altitude as the bifurcation
# parameter. The store is a point mass: its own aerodynamics are not modelled (the study's
# store is also structural only). Grid: the O-H coarse level (~41k cells).
# Same structure and store as cases/goland_store.yaml; its header follows.
#
# Wing: the clean Goland wing (cases/goland.yaml). Store at the tip, centre of gravity
# 7.5 cm aft of the leading edge, i.e. 52.5 cm ahead of the elastic axis (33 % chord).
#
# Store mass: the founding study quotes both "328.3 kg" and "one tenth of the wing mass".
# For this beam the wing mass is 35.71 kg/m x 6.096 m = 217.7 kg, so one tenth is 21.77 kg
# while 328.3 kg is 1.5 wing masses; they cannot both hold. We take 21.77 kg: a store of
# a tenth of the wing mass is the configuration the study's wording describes, and a
# 1.5-wing-mass point mass at 52.5 cm ahead of the elastic axis would make the store,
# not the wing, the structure being analysed. Inertias: a slender store of length one
# chord aligned with the flow, pitch inertia m l^2 / 12 = 6.07 kg m^2 about its CG, roll
# inertia m r^2 / 2 with r = 0.1 m, 0.11 kg m^2.
name: goland_store_euler
description: "Goland wing with a tip store (store position uncertain), 3D Euler at M 0.91"

structure:
  model: beam
  semispan: 6.096
  chord: 1.8288
  elastic_axis: 0.33
  centre_of_gravity: 0.43
  mass_per_length: 35.71
  I_alpha: 8.64
  EI: 9.77e6
  GJ: 0.987e6
  elements: 20
  modes: 4
  damping: 0.0
  store:
    mass: 21.77              # kg, one tenth of the wing mass (see header)
    x: 0.075                 # m aft of the leading edge (52.5 cm ahead of the EA)
    z: 0.0
    pitch_inertia: 6.07      # kg m^2 about the store CG
    roll_inertia: 0.11       # kg m^2

aero:
  model: euler3d
  section: parabolic4
  level: coarse
  alpha_deg: 0.0
  backend: auto
  cache_dir: out/goland_store_euler/cache

flight:
  mach: 0.91
  altitude_km: 0.0
  sweep:
    parameter: altitude
    start: 0.0
    stop: 16.0
    steps: 17

uncertain:
  - parameter: store.x
    distribution: normal
    cov: 0.028

analyses:
  track: {modes: null}
  flutter: {parameter: altitude}
  uq: {method: perturbation, route: all, samples: 250, seed: 1}
  output: {directory: out/goland_store_euler}
