# The clean Goland wing (cases/goland.yaml) read from a NASTRAN bulk data file:
# cases/goland.bdf was written by `casflutter bdf cases/goland.yaml --output cases/goland.bdf`
# (21 grids on the elastic axis, 20 CBEAM with a PBEAM whose non-structural mass carries the
# section mass, CG offset and pitch inertia; COUPMASS 1). Read back through pyNastran
# (pip install 'casflutter[nastran]') it gives the beam's frequencies and flutter point
# (137.4 m/s) to round-off; the named parameters are MAT1 and PBEAM fields by ID.
name: goland_nastran
description: "Clean Goland wing from a BDF (frame model), strip theory, speed sweep"

structure:
  model: nastran
  bdf: goland.bdf
  reference_grids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21]
  leading_edge_x: 0.0        # m: the grids sit on the elastic axis, x = 0.33 chord
  chord: 1.8288              # m
  modes: 6
  named_parameters:
    "E of MAT1 1": 7.0e10    # Pa (the BDF's value: I1 = EI / E)
    "G of MAT1 1": 2.7e10    # Pa
    "nsm of PBEAM 1": 35.71  # kg/m: all the section mass is non-structural
    "nsi of PBEAM 1": null   # kg m: from the BDF (pitch inertia about the CG)

aero:
  model: strip
  strips: 20
  lift_slope: 6.283185307
  compressibility: none
  wagner: jones

flight:
  speed: 100.0
  density: 1.225
  sweep: {parameter: speed, start: 100.0, stop: 180.0, steps: 41}

uncertain:
  - {parameter: "E of MAT1 1", distribution: normal, cov: 0.05}
  - {parameter: "G of MAT1 1", distribution: normal, cov: 0.05}
  - {parameter: "nsm of PBEAM 1", distribution: normal, cov: 0.02}

analyses:
  flutter: {parameter: speed}
  output: {directory: out/goland_nastran}
