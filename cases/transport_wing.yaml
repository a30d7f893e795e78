# Representative 36 m transport wing on 3D Euler at M 0.85, alpha 1 deg: the founding
# study's third case (issue 11), the wing of cases/transport_wing_dlm.yaml (same wing-box
# beam, masses and engine; every structural choice is documented there) with the flow
# solved by the finite-volume Euler model instead of the doublet lattice.
#
# Section: NASA SC(2)-0714 supercritical aerofoil (14 % thick, design CL 0.7), coordinates
#   of NASA TP-2969 (Harris 1990) in cases/data/sections/sc20714.dat, streamwise at every
#   station (the grid's sections are streamwise; the wing box's transfer gives the
#   streamwise pitch about its elastic axis at each grid station).
# Planform: the wing box's (semispan 18 m, root chord 6 m, taper 0.3, quarter-chord sweep
#   27 deg = leading edge 29.6 deg); washout from +1 deg at the root to -2 deg at the tip
#   about the elastic axis (a usual transport-wing twist that unloads the tip; chosen, not
#   a published wing's).
# Flow: M 0.85, alpha 1 deg, altitude (ISA, 12 -> 0 km) the bifurcation parameter. The
#   steady flow depends on the altitude only through the static aeroelastic equilibrium
#   (route 1+2+3); routes 1 and 1+2 linearise about the jig-shape flow.
# Weight: flight.load_factor 1 -- the wing's own weight (box, fuel, systems, engine) acts
#   in the static aeroelastic equilibrium of route 1+2+3, so the material density moves
#   the static shape too (as in 1 g flight; the wing root is clamped).
# Grid: level tiny (5 120 cells) for a quick look and the tests.
# Known limits: the box was tuned for flutter on the DLM, which has no section moment;
#   under the SC(2)-0714's nose-down moment its 1 g shape twists the tip by about -8.5 deg
#   at 6 km -- beyond a small-rotation structure. A stiffer box twists nearly as much (more
#   lift outboard, more bending washout) and has no flutter in the envelope, so it is kept
#   (docs/validation.md). On the tiny grid the static equilibrium followed down from 12 km
#   ends at a fold of the discrete flow at q = 23.15 kPa (6.25 km): route 1+2+3 is there
#   from 12 km down to 6.3 km (the flight point below is on it), not at the jig-shape
#   flutter onset (1.64 km).

name: transport_wing
description: "Representative 36 m transport wing, wing-box beam, 3D Euler at M 0.85, alpha 1 deg"

structure:
  model: wingbox
  semispan: 18.0
  root_chord: 6.0
  taper: 0.3
  sweep_deg: 27.0
  elastic_axis: 0.33
  front_spar: 0.15
  rear_spar: 0.60
  front_height: 0.11
  rear_height: 0.085
  skin_thickness: 0.0055
  stringers: 1.5
  spar_thickness: 0.0045
  wall_taper: 0.35
  rho: 2780.0
  E: 70.0e9
  G: 27.0e9
  elements: 24
  modes: 7
  damping: 0.0
  distributed:
    fuel: {inboard: 500.0, outboard: 150.0, start: 0.0, end: 0.7, x: 0.42, gyration: 0.13}
    systems: {inboard: 200.0, outboard: 60.0, x: 0.55, gyration: 0.3}
  masses:
    engine: {mass: 2500.0, y: 6.3, x: -2.5, z: -1.4, pitch_inertia: 1800.0,
             roll_inertia: 500.0, yaw_inertia: 1800.0}

aero:
  model: euler3d
  section_file: data/sections/sc20714.dat
  level: tiny
  alpha_deg: 1.0
  twist_root_deg: 1.0
  twist_tip_deg: -2.0
  backend: auto
  cache_dir: out/transport_wing/cache

flight:
  mach: 0.85
  altitude_km: 7.0          # on the tiny grid's equilibrium branch (route 1+2+3)
  load_factor: 1.0          # the wing's weight (1 g) in the static equilibrium
  sweep:
    parameter: altitude
    start: 12.0
    stop: 0.0
    steps: 13

uncertain:
  - {parameter: rho, distribution: normal, cov: 0.025}
  - {parameter: E, distribution: normal, cov: 0.025}
  - {parameter: G, distribution: normal, cov: 0.025}

analyses:
  # the series track: O(1) factorisations per shift (the 3D resolvent's LU is the cost);
  # modes 1-4: the DLM model's flutter mode 1 and its partners 2 and 4 (docs/validation.md)
  track: {method: series, modes: [1, 2, 3, 4]}
  flutter: {parameter: altitude}
  uq: {method: perturbation, route: all, samples: 250, seed: 1}
  output: {directory: out/transport_wing}
