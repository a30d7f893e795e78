# Representative transport wing (36 m span) on a swept, tapered wing-box beam with
# doublet-lattice aerodynamics at M 0.85 -- the structural and DLM half of issue 11's
# transport wing. The founding study's geometry is not public; every number below is a
# representative choice, not a published aircraft, and the wall thicknesses were tuned
# (see the last paragraph).
#
# Planform: semispan 18 m (36 m span), root chord 6.0 m, taper 0.3 (tip chord 1.8 m),
#   quarter-chord sweep 27 deg (leading edge 29.6 deg, elastic axis 26.1 deg); half-wing
#   area 70.2 m^2, aspect ratio 9.2 -- the class of a 150-seat twin.
# Wing box: spars at 15 % and 60 % chord; spar heights 11 % and 8.5 % of the local chord
#   (the thickness at the spars of a ~12 % thick supercritical section; a chosen shape,
#   not read off a tabulated aerofoil); elastic axis at 33 % chord (an input: ahead of
#   mid-box, toward the deeper front spar). Root skins 5.5 mm with smeared stringers of
#   1.5 times the skin area (bending and mass, not torsion), webs 4.5 mm, all tapering
#   linearly to 35 % at the tip.
# Material: aluminium alloy, rho 2780 kg/m^3, E 70 GPa, G 27 GPa (each CoV 2.5 %).
# Non-structural mass: fuel 500 -> 150 kg/m (per metre of span) over 0-70 % span, CG at
#   42 % chord, radius of gyration 13 % chord (a box-full of fuel); secondary structure,
#   high-lift devices and systems 200 -> 60 kg/m at 55 % chord, gyration 30 % chord; an
#   engine with pylon of 2500 kg at 6.3 m span (35 %), CG 2.5 m ahead of and 1.4 m below
#   the elastic axis, inertias 1800 / 500 / 1800 kg m^2.
# Aerodynamics: DLM, 8 chordwise x 30 spanwise panels on the structure's planform,
#   mirrored at the root, Roger fit with 6 lags up to k = 1.5; M 0.85 fixed, altitude
#   (ISA, 12 -> 0 km) as the sweep parameter.
# Tuning: with root skins of 14 mm and no stringer term (torsion stiffness GJ ~ EI) the
#   wing is flutter-free down to sea level at M 0.85 on the DLM; the thinner shear skins
#   with stringers (GJ/EI 0.46 at the root), the elastic axis at 33 % and the aft secondary mass
#   bring the torsion branch down to where mode 1 (1st bending) goes unstable at
#   ~4.0 km (docs/validation.md, transport wing).
name: transport_wing_dlm
description: "Representative 36 m transport wing, wing-box beam, DLM at M 0.85, altitude sweep"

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
  model: dlm
  chordwise: 8
  spanwise: 30
  lags: 6
  k_max: 1.5
  frequencies: 12
  symmetry: symmetric

flight:
  mach: 0.85
  altitude_km: 12.0
  sweep:
    parameter: altitude
    start: 12.0
    stop: 0.0
    steps: 25

uncertain:
  - {parameter: rho, distribution: normal, cov: 0.025}
  - {parameter: E, distribution: normal, cov: 0.025}
  - {parameter: G, distribution: normal, cov: 0.025}

analyses:
  flutter: {parameter: altitude}
  uq: {samples: 40}
  output: {directory: out/transport_wing_dlm}
