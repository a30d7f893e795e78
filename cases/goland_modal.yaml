# The clean Goland wing from modal data only (no FE): cases/goland_modes.csv holds the six
# mass-normalised modes of cases/goland.yaml at its 21 beam nodes on the elastic axis
# (written by casflutter.api.modal_data + casflutter.io.modal.write_csv; format in
# docs/modal_data.md). The shapes reach the strips through thin-plate-spline RBFs along the
# span (heave T3 and twist R2). Route 1 only: modal data have no structural parameters.
name: goland_modal
description: "Clean Goland wing from modal data (CSV), strip theory, speed sweep"

structure:
  model: modal
  file: goland_modes.csv
  modes: 6
  chord: 1.8288              # m
  reference_axis: 0.33       # interface reference line (chord fraction); any line works
  leading_edge_x: 0.0        # m: x of the leading edge in the points' axes
  semispan: 6.096            # m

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

analyses:
  flutter: {parameter: speed}
  output: {directory: out/goland_modal}
