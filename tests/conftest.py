"""Shared test fixtures: rig dicts for every force law, built from the bundled McGill rig."""

import contextlib
import copy
from pathlib import Path

import pytest

from maglab.cli.main import main
from maglab.rig import load_rig, read_rig_dict
from maglab.web.api import DesignerSession
from maglab.web.server import DesignerServer

RIGS_DIR = Path(__file__).parent / "rigs"   # rigs of other labs, not bundled

# Magnet tables for every force law, each holding a 10.85 g ball near 6 mm with a few hundred mA.
LAW_MAGNETS = {
    "reluctance": {"law": "reluctance", "L0_H": 0.11512, "k1_H_m": 4.3892e-4, "k2_m": 0.0146},
    "constant_inductance": {"law": "constant_inductance", "L_H": 0.14, "k_N_m2_per_A2": 2.2e-4,
                            "z_offset_m": 0.0146},
    "exponential": {"law": "exponential", "p1_N_m_per_A2": 8.9e-3, "p2_m": 0.008, "L_face_H": 0.15,
                    "L_decay_m": 0.03},
    "fitted": {"law": "fitted", "L_H": 0.14, "b0_A2_per_N": 0.9713, "b1_A2_per_N_m": 133.0, "b2_A2_per_N_m2": 4556.0,
               "b3_A2_per_N_m3": 1000.0},
}


def rig_dict_with(**tables):
    """The McGill rig dict with some tables replaced (sources and uncertainty dropped, so they never name a key
    the new tables lack)."""
    data = copy.deepcopy(read_rig_dict("mcgill-2015"))
    data.pop("sources")
    data.pop("uncertainty")
    data.update(copy.deepcopy(tables))
    return data


@pytest.fixture(params=sorted(LAW_MAGNETS))
def law_rig_dict(request):
    """A rig dict for each force law."""
    return rig_dict_with(magnet=LAW_MAGNETS[request.param])


def run_cli(capsys, *argv):
    """Run ``maglab argv...`` in-process: (exit status, stdout, stderr)."""
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@contextlib.contextmanager
def designer_server():
    """A designer server for the bundled default rig on a free loopback port, shut down afterwards."""
    srv = DesignerServer(DesignerSession(load_rig("mcgill-2015")))
    srv.start_background()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()
