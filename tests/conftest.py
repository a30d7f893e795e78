import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def check_frequency_derivatives():
    """``check(structure, names, n_modes=5)``: d omega / d theta of the mode map (CasADi)
    against central differences of eigen-solves for every named parameter, relative step
    1e-4 of the nominal (1e-4 absolute for a zero nominal), rtol 1e-5 on the derivative
    times that scale, atol 1e-8 of the largest frequency."""
    import casadi as ca

    from casflutter.structure.modes import ModeMap, normal_modes

    def check(structure, names, n_modes=5):
        theta = structure.pack()
        basis = normal_modes(structure, theta, n_modes)
        fn = ModeMap(structure, basis).function()
        x = fn.mx_in(0)
        jac = np.asarray(ca.Function("j", [x], [ca.jacobian(fn(x)[0], x)])(theta))
        for i, name in enumerate(names):
            scale = abs(theta[i]) or 1.0
            h = 1e-4 * scale
            up, dn = theta.copy(), theta.copy()
            up[i] += h
            dn[i] -= h
            fd = (normal_modes(structure, up, n_modes, reference=basis).omega
                  - normal_modes(structure, dn, n_modes, reference=basis).omega) / (2 * h)
            assert np.allclose(jac[:, i] * scale, fd * scale, rtol=1e-5,
                               atol=1e-8 * basis.omega.max()), name

    return check
