"""The node model's stress peaks at the default Radau tolerance against the converged solution.

The reference (``tests/data/peak_reference.npz``) holds the elastic-measure peaks of the first 50
Table I study directions of both vehicles (seed 0, bending factor 16: the paper's Fig. 4 cases)
solved at rtol 1e-9, atol 1e-12 m, written by ``scripts/peak_tolerance.py --save-reference``.
The default tolerance (``analytic.solver.DEFAULT_RTOL`` / ``DEFAULT_ATOL_M``) was chosen so that
every one of these peaks is within 0.1 % of it (docs/stress.md, "The default tolerance"): the peaks
are refined on the dense output, so this bounds the accepted steps' own error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tensegrity_mj import stress
from tensegrity_mj.backends import get_backend, make_options
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

REFERENCE = Path(__file__).parent / "data" / "peak_reference.npz"
ELASTIC = {
    "string": "string_stress_Pa",
    "rod": "rod_stress_Pa",
    "bending": "bending_stress_Pa",
    "node": "node_stress_Pa",
}
PEAK_RTOL = 1e-3


def _reference():
    data = np.load(REFERENCE)
    assert float(data["factor"]) == 16.0 and float(data["rtol"]) == 1e-9
    names = [str(n) for n in data["peak_names"]]
    return data["sample"], data["vehicle"], {k: data["peaks"][:, names.index(k)] for k in ELASTIC}


def _case_peaks(config, sample: int, vehicle: str, **options) -> dict:
    net = study_network(config, vehicle)
    scen = case_scenario(config, config.direction(int(sample)), vehicle)
    traj = get_backend("analytic").simulate(net, scen, make_options("analytic", **options))
    report = stress.analyze(traj, measure="elastic")
    return {k: float(report.peaks[key]) for k, key in ELASTIC.items()}


@pytest.fixture(scope="module")
def config():
    return StudyConfig(load_spec("table1").with_bending(bending_stiffness_factor=16.0))


def test_default_tolerance_peaks_are_within_a_tenth_of_a_percent_of_the_converged_ones(config):
    samples, vehicles, ref = _reference()
    assert len(samples) == 100 and set(vehicles) == {"tensegrity", "prop_guard"}
    worst = dict.fromkeys(ELASTIC, 0.0)
    for row, (i, veh) in enumerate(zip(samples, vehicles)):
        peaks = _case_peaks(config, i, str(veh))
        for k in ELASTIC:
            r = ref[k][row]
            err = abs(peaks[k] - r) / r if r else abs(peaks[k])
            worst[k] = max(worst[k], err)
    assert max(worst.values()) <= PEAK_RTOL, worst
    # Not trivially met: the former default (rtol 1e-3, atol 1e-6 m) missed by up to 0.3 %.
    assert max(worst.values()) > 1e-6, worst


@pytest.mark.slow
def test_the_stored_reference_is_the_converged_solution(config):
    """Five stored cases re-solved at the reference tolerance agree with the file to 1e-6."""
    samples, vehicles, ref = _reference()
    for row in (0, 1, 37, 64, 99):
        peaks = _case_peaks(
            config, samples[row], str(vehicles[row]), rtol=1e-9, atol_m=1e-12, atol_mps=1e-9
        )
        for k in ELASTIC:
            assert peaks[k] == pytest.approx(ref[k][row], rel=1e-6), (row, k)
