"""hal/__init__: the spec string picks the backend; hal_options gives the
frame to every backend but sim; a bad spec says what is known."""

import pytest

from dirac.runtime.scenario import Spec
from hal import BACKENDS, HalError, backend, hal_options
from hal.can import CanHal
from hal.mavlink import MavlinkHal
from hal.sim import SimHal


@pytest.mark.parametrize("spec, cls", [("sim", SimHal), ("sim:memq://", SimHal), ("can0", CanHal), ("vcan3", CanHal),
                                       ("socketcan:can1", CanHal), ("virtual:bus0", CanHal),
                                       ("udp_multicast:239.74.163.2", CanHal),
                                       ("mavlink:udpout:127.0.0.1:14550", MavlinkHal)])
def test_spec_picks_the_backend(spec, cls):
    assert backend(spec) is cls


def test_unknown_spec():
    with pytest.raises(HalError, match="known: mavlink, sim, socketcan, udp_multicast, virtual"):
        backend("pcan:1")
    assert sorted(BACKENDS) == ["mavlink", "sim", "socketcan", "udp_multicast", "virtual"]


def test_options_from_the_scenario():
    spec = Spec(map=None, zones="2x2", overlap=1, starts=[0], jobs=[], frame={"cell_size": 0.8, "yaw_deg": 90}).resolve()
    assert hal_options("sim", spec) == {}
    f = hal_options("virtual:x", spec)["frame"]
    assert (f.width, f.height, f.cell_size, f.yaw_deg) == (30, 30, 0.8, 90.0)
