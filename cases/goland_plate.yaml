# The Goland wing as a beam-and-plate NASTRAN model: cases/goland_plate.bdf (written by
# studies/goland_plate_bdf.py) is the Goland CBEAM line (cases/goland.bdf) with a 0.3 m wide,
# 20 mm aluminium CQUAD4 panel (PSHELL 10, MAT1 2) on the elastic axis sharing the beam's
# grids; the panel carries 16.2 kg/m of the section mass (the PBEAM NSM is reduced by as
# much). Named parameters by card and ID: the beam's MAT1 1 and PBEAM 1, the panel's MAT1 2
# and PSHELL 10. Needs pyNastran (pip install 'casflutter[nastran]').
name: goland_plate
description: "Goland beam + CQUAD4 panel from a BDF (frame and shells), strip theory, speed sweep"

structure:
  model: nastran
  bdf: goland_plate.bdf
  reference_grids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21]
  leading_edge_x: 0.0        # m: the beam grids sit on the elastic axis, x = 0.33 chord
  chord: 1.8288              # m
  modes: 6
  named_parameters:
    "E of MAT1 1": 7.0e10    # Pa (beam: I1 = EI / E)
    "G of MAT1 1": 2.7e10    # Pa
    "nsm of PBEAM 1": null   # kg/m: from the BDF (19.51)
    "T of PSHELL 10": 0.02   # m: panel thickness
    "rho of MAT1 2": 2700.0  # kg/m^3: panel density
    "E of MAT1 2": 7.0e10    # Pa: panel modulus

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
  - {parameter: "T of PSHELL 10", distribution: normal, cov: 0.05}
  - {parameter: "rho of MAT1 2", distribution: normal, cov: 0.02}

analyses:
  flutter: {parameter: speed}
  output: {directory: out/goland_plate}
