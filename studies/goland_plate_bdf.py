"""Write cases/goland_plate.bdf: the Goland beam (cases/goland.yaml as CBEAM/PBEAM, see
structure/frame.py beam_to_spec) with a CQUAD4 panel sharing its grids.

The panel is a 0.3 m wide, 20 mm aluminium strip centred on the elastic axis (two
elements chordwise per beam element; PSHELL 10, MAT1 2: E 70 GPa, nu 0.33, rho 2700
kg/m^3). It carries 16.2 kg/m of the section mass, so the PBEAM NSM is reduced by that
much (35.71 -> 19.51 kg/m) and the wing's mass stays Goland's; its own bending
stiffness is small next to the beam's (E w t^3/12 = 1.4e4 vs 9.77e6 N m^2). The panel's
root grids are clamped with the beam's. Run: python studies/goland_plate_bdf.py
"""

from dataclasses import replace
from pathlib import Path

import numpy as np

from casflutter.api import build_structural, load_case
from casflutter.io.nastran import Material, Shell, ShellProperty, write_bdf
from casflutter.structure.frame import beam_to_spec

ROOT = Path(__file__).resolve().parents[1]
HALF_WIDTH, THICKNESS, RHO = 0.15, 0.02, 2700.0


def goland_plate_spec():
    beam = build_structural(load_case(ROOT / "cases" / "goland.yaml").structure)
    spec = beam_to_spec(beam)
    n = len(spec.grids)
    line = spec.xyz
    fore, aft = line - [HALF_WIDTH, 0, 0], line + [HALF_WIDTH, 0, 0]
    grids = np.concatenate([spec.grids, 100 + spec.grids, 200 + spec.grids])
    xyz = np.vstack([line, fore, aft])
    shells = []
    for i in range(n - 1):
        a, b = int(spec.grids[i]), int(spec.grids[i + 1])
        # counter-clockwise seen from +z (x aft, y outboard): normal up
        shells.append(Shell(1000 + i, "CQUAD4", 10, (100 + a, a, b, 100 + b)))
        shells.append(Shell(1100 + i, "CQUAD4", 10, (a, 200 + a, 200 + b, b)))
    sec = spec.sections[1]
    sec = replace(sec, nsm=sec.nsm - RHO * THICKNESS * 2 * HALF_WIDTH)
    E, nu = 7.0e10, 0.33
    materials = dict(spec.materials)
    materials[2] = Material(2, E, E / (2 * (1 + nu)), RHO, nu=nu)
    spc = dict(spec.spc)
    spc.update({101: "123456", 201: "123456"})
    return replace(spec, grids=grids, xyz=xyz, sections={1: sec}, materials=materials,
                   shells=tuple(shells), spc=spc,
                   shell_properties={10: ShellProperty(10, 2, 2, 2, t=THICKNESS)},
                   title="Goland beam with a CQUAD4 panel")


if __name__ == "__main__":
    path = write_bdf(goland_plate_spec(), ROOT / "cases" / "goland_plate.bdf",
                     title="casflutter goland_plate (studies/goland_plate_bdf.py)")
    print(path)
