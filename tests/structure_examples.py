"""One example of every model structure, with θ giving stable, minimum-phase
polynomials; shared by the structure and identification tests."""

import casadi_oed as oed

EXAMPLES = {
    "ARX": (oed.ARX(na=2, nb=2, nk=1), [-1.5, 0.7, 1.0, 0.5]),
    "ARMAX": (oed.ARMAX(na=2, nb=2, nc=1, nk=2), [-1.5, 0.7, 1.0, 0.5, 0.3]),
    "OE": (oed.OE(nb=2, nf=2, nk=1), [1.0, 0.5, -1.5, 0.7]),
    "BJ": (oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
    "FIR": (oed.FIR(nb=3, nk=0), [1.0, 0.5, -0.3]),
}
