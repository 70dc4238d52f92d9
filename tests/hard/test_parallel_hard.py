"""Hard case 14: the hard cases that touch MPI give the same numbers on 1, 2 and 3 ranks.

Difficulty: another partition sums in another order, so every number differs by round-off; where
eigenvalues repeat, single modes are any basis of their eigenspace and differ by O(1) between
rank counts (measured 1e-3..1e-2 on the square bar), so only basis-independent quantities can
agree. And a check that decides (resonance moved or not, a warning issued or not, a cluster
completed or not) must decide the same on every rank count.

Checked on 1, 2 and 3 ranks (`mpirun`, as the other mpi tests): the square bar's pair of
frequencies and its projector P = U Uᵀ of the tip motions U (6 × 2) of the M-orthonormal pair —
invariant under a rotation within the eigenspace — the frm resonance guard's moved shift
(inertia counts over the partition), and the thin-body report (node statistics by allreduce).
Tolerance: round-off of each run, κ·β with κ(K) ~ 1e5 for these stubby bars (tests/hard/
test_units.py), ≤ 1e-10 relative; 1e-8 leaves the margin of tests/tolerances.SAFETY and more,
while a basis-dependent comparison would be off by 1e-3 or more.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_python

SNIPPET = r"""
import json, warnings
import numpy as np
from mpi4py import MPI
from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.unit_loads import unit_loads
from reference.components import LOAD_COMPONENTS
from reference.thin_body import thin_body_report
from tests.reduction.bodies import bar
warnings.simplefilter("ignore")
sq = bar(size=0.03, length=0.3, width=0.03, height=0.03)
em = eigenmodes(sq.K, sq.M, 1, free=True, coords=sq.coords)
U = np.array([sq.interfaces["end1"].motion(v) for v in em.vectors]).T
rect = bar(size=0.03, length=0.3, width=0.03, height=0.04)
e4 = eigenmodes(rect.K, rect.M, 4, free=True, coords=rect.coords)
f4 = float(e4.frequencies_hz[3])
loads = unit_loads(rect.interfaces, {n: LOAD_COMPONENTS[:3] for n in rect.interfaces})
fr = frequency_response_modes(rect.K, rect.M, loads, free=True, omega0=f4, coords=rect.coords)
thin = thin_body_report(rect.eb.V, 2)
out = {"f_pair": em.frequencies_hz.tolist(), "P": (U @ U.T).tolist(), "f4": f4,
       "moved": fr.provenance["frm"]["resonance"]["used_hz"], "checked_by": fr.provenance["frm"]["resonance"]["checked_by"],
       "thin": [thin.slenderness, thin.aspect, thin.layers]}
if MPI.COMM_WORLD.rank == 0:
    print("JSON" + json.dumps(out))
"""


def _run(ranks):
    out = run_python(SNIPPET, ranks=ranks).stdout
    return json.loads(next(line for line in out.splitlines() if line.startswith("JSON"))[4:])


@pytest.mark.mpi
def test_hard_cases_agree_on_1_2_and_3_ranks():
    runs = {n: _run(n) for n in (1, 2, 3)}
    one = runs[1]
    assert len(one["f_pair"]) == 2 and one["checked_by"] == "inertia count"
    assert one["moved"] < one["f4"]                             # the resonance at f4 was seen and moved
    P1 = np.array(one["P"])
    for n in (2, 3):
        r = runs[n]
        assert len(r["f_pair"]) == 2                            # the cluster completed on every partition
        assert np.allclose(r["f_pair"], one["f_pair"], rtol=1e-8, atol=0)
        assert np.allclose(np.array(r["P"]), P1, rtol=0, atol=1e-8 * np.abs(P1).max())
        assert r["moved"] == pytest.approx(one["moved"], rel=1e-8)
        # The thin-body measures are sums and extrema of node coordinates: round-off, and the
        # principal axes of a symmetric node cloud (degenerate covariance directions) do not matter here.
        assert np.allclose(r["thin"], one["thin"], rtol=1e-8)
