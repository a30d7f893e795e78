# Clean Goland wing with doublet-lattice aerodynamics (PanelAero VLM/DLM, incompressible).
# Structure as cases/goland.yaml. Aerodynamics: 10 chordwise x 40 spanwise panels on the
# rectangular 6.096 m x 1.8288 m planform, mirrored at the root (half wing at a wall),
# splined to heave/pitch at the elastic axis of each spanwise panel strip; Q(k) tabulated
# at 10 reduced frequencies k = omega b / U (b = 0.9144 m) from 0 to 1.3 and fitted by a
# Roger rational function with 4 lags (state space: 320 lag states). The flutter command
# prints the Hopf point of the fitted model, the fit error per k and the p-k cross-check
# on the tabulated DLM Q(k) itself (no fit).
# Density 1.02 kg/m^3 as SHARPy's linear-UVLM Goland flutter test (166 m/s there).
name: goland_dlm
description: "Clean Goland wing, doublet lattice (10x40 panels, Roger RFA 4 lags), speed sweep"

structure:
  model: beam
  semispan: 6.096            # m (20 ft)
  chord: 1.8288              # m (6 ft)
  elastic_axis: 0.33         # fraction of chord from the leading edge
  centre_of_gravity: 0.43    # fraction of chord from the leading edge
  mass_per_length: 35.71     # kg/m
  I_alpha: 8.64              # kg m, per unit span about the elastic axis
  EI: 9.77e6                 # N m^2
  GJ: 0.987e6                # N m^2
  elements: 20
  modes: 6
  damping: 0.0

aero:
  model: dlm
  chordwise: 10
  spanwise: 40
  lags: 4
  k_max: 1.3
  frequencies: 10
  symmetry: symmetric

flight:
  speed: 120.0               # m/s (nominal, start of the sweep)
  density: 1.02              # kg/m^3
  sweep:
    parameter: speed
    start: 120.0
    stop: 220.0
    steps: 26

analyses:
  track: {modes: null}
  flutter: {parameter: speed}
  output: {directory: out/goland_dlm}
