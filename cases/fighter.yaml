# Generic fighter wing (F-16-like), plate model, ANTISYMMETRIC half model, doublet lattice
# with the antisymmetric root-plane image, M 0.85 (issue 12). The founding study's instability
# is antisymmetric (modes 2 and 3, antisymmetric torsion and bending, mode 3 undamped at
# 1969 m, M 0.85, alpha 0); cases/fighter.yaml is that half model, cases/fighter_symmetric
# .yaml the same wing with symmetric conditions (identical but for the two symmetry keys).
# This file: fighter.yaml (the other: fighter_symmetric.yaml). What each number is:
#
# Planform: the commonly quoted public F-16 figures -- span 9.45 m without the tip
# launchers (semispan 4.725 m, measured from the centre plane), reference wing area
# 27.87 m^2 (300 ft^2), aspect ratio 3.2, leading-edge sweep 40 deg, taper ratio about 0.23
# -- quoted from memory, not re-checked against a primary source in this repository. Root
# and tip chord follow for a trapezoid carried to the centre plane:
# c_r = 2 S / (b (1 + taper)) = 4.80 m, c_t = 1.09 m. The NACA 64A204 section and the
# wing incidences (root -1 deg, tip -2.4 deg) do not enter: the doublet lattice is a flat
# lifting surface, linear about alpha = 0.
#
# Structure (REPRESENTATIVE, not the founding study's model): an equivalent aluminium
# plate (E = 70 GPa, rho = 2800 kg/m^3) in three span regions root / pylon / tip with
# thicknesses 60 / 45 / 30 mm, chosen to put the first bending mode near 4 Hz with the
# store; the plate is carried through the fuselage to the centre plane and held by two
# stiff fuselage frames (ground springs of 1e9, all six components) at y = 0.8 m, so the
# fuselage does not roll or twist: the symmetric and antisymmetric half models differ at
# the centre-plane strip (v, theta_x, theta_z = 0 vs u, w, theta_y = 0 on y = 0) and in the
# aerodynamic image, and their frequencies within 1-5 %.
# Store: a 2000-lb class store, 900 kg, on a rigid pylon (RBE2 to three wing nodes at
# y = 2.48 m, 52.5 % semispan, i.e. mid-span as in the study) by six springs; store CG
# 0.6 m below the wing plane; inertias of a slender body of length 3.8 m and radius 0.3 m
# (Ixx = m r^2/2 = 40.5, Iyy = Izz = m (3 r^2 + L^2)/12 = 1103 kg m^2) -- representative.
# Store rotational springs: 2000 kN m/rad, the study's mean (issue 12); the translational
# springs 1e8 N/m are representative (stiff). The study's "store rotational spring" is
# taken here as the pitch spring kry (about the span axis); krx and krz stay at the mean.
#
# Change for the antisymmetric case (2026-12-19): the store CG and the pylon were at
# x = 3.15 m (37.5 % of the local chord, which runs 2.08-4.93 m at y = 2.48 m); with them
# the antisymmetric half model had no flutter in 0-10 km (mode 2, store pitch with wing
# torsion, g = -0.0002 at sea level). They are now at the local mid-chord, x = 3.50 m
# (50 %), with the three pylon attachment nodes +-0.45 m about it: a round representative
# position (a store CG aft of the wing's elastic axis is the classic store-flutter
# configuration), not tuned to an altitude. Measured with it (6 x 16 lattice, 4 Roger lags,
# docs/validation.md): antisymmetric flutter at 3.65 km in mode 2 (store pitch coupled with
# the first wing torsion, 5.2 Hz) approaching mode 1 (first bending); symmetric at 1.14 km,
# so the antisymmetric track is critical, as in the study (1969 m, modes 2 and 3).
#
# Uncertain parameters: the study's six (store rotational spring, Young's moduli of the
# wing root and the pylon region, densities of the wing root, tip and pylon region), normal
# with CoV 1.5 % (the study's), means = the values above.
name: fighter
description: "F-16-like wing, plate with root/pylon/tip regions, store on a pylon by six springs, antisymmetric half model, DLM with the antisymmetric image at M 0.85"

structure:
  model: plate
  planform: {root_chord: 4.80, tip_chord: 1.09, sweep_deg: 40.0, semispan: 4.725}
  mesh: {chordwise: 6, spanwise: 16}
  regions:
    root:  {end: 0.45, E: 7.0e10, density: 2800.0, thickness: 0.060}
    pylon: {end: 0.60, E: 7.0e10, density: 2800.0, thickness: 0.045}
    tip:   {end: 1.00, E: 7.0e10, density: 2800.0, thickness: 0.030}
  clamped: none
  symmetry: antisymmetric
  points:
    pylon: {x: 3.50, y: 2.48, z: -0.60}
    store: {x: 3.50, y: 2.48, z: -0.60}
  masses:
    store: {at: store, mass: 900.0, inertia: [40.5, 1103.0, 1103.0]}
  links:
    pylon: {independent: pylon, dependents: [[3.05, 2.48], [3.50, 2.48], [3.95, 2.48]]}
  springs:
    store: {a: pylon, b: store, kx: 1.0e8, ky: 1.0e8, kz: 1.0e8,
            krx: 2.0e6, kry: 2.0e6, krz: 2.0e6}
    frame_fwd: {a: [0.95, 0.80], kx: 1.0e9, ky: 1.0e9, kz: 1.0e9,
                krx: 1.0e9, kry: 1.0e9, krz: 1.0e9}
    frame_aft: {a: [4.50, 0.80], kx: 1.0e9, ky: 1.0e9, kz: 1.0e9,
                krx: 1.0e9, kry: 1.0e9, krz: 1.0e9}
  modes: 8

aero:
  model: dlm
  chordwise: 6
  spanwise: 16
  lags: 4
  k_max: 1.5
  frequencies: 12
  symmetry: antisymmetric

flight:
  mach: 0.85
  altitude_km: 10.0
  sweep:
    parameter: altitude      # km, at the fixed Mach number above
    start: 10.0
    stop: 0.0
    steps: 21

uncertain:
  - {parameter: springs.store.kry, distribution: normal, cov: 0.015}
  - {parameter: regions.root.E, distribution: normal, cov: 0.015}
  - {parameter: regions.pylon.E, distribution: normal, cov: 0.015}
  - {parameter: regions.root.density, distribution: normal, cov: 0.015}
  - {parameter: regions.tip.density, distribution: normal, cov: 0.015}
  - {parameter: regions.pylon.density, distribution: normal, cov: 0.015}

analyses:
  flutter: {parameter: altitude}
  output: {directory: out/fighter}
