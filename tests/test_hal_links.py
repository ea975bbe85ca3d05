"""dirac.runtime.hal_links: --hal-mix and --robot-fault parsing, and what a
launch gives each robot's agent and emulator."""

import pytest

from dirac.runtime.hal_links import CAN_BUS, HalLinks, parse_hal_mix, parse_robot_faults


def test_mix_in_id_order():
    assert parse_hal_mix("sim:2,can:1,mavlink:2", 5) == ["sim", "sim", "can", "mavlink", "mavlink"]
    assert parse_hal_mix("mavlink:1, sim:1", 2) == ["mavlink", "sim"]


def test_mix_by_robot():
    assert parse_hal_mix("1=can,3=mavlink", 4) == ["sim", "can", "sim", "mavlink"]


@pytest.mark.parametrize("bad", ["sim:2,can:2", "sim:4", "dds:3", "sim:x", "sim", "3=can", "1=dds", "x=can"])
def test_bad_mix(bad):
    with pytest.raises(ValueError):
        parse_hal_mix(bad, 3)


def test_robot_faults():
    assert parse_robot_faults(["3:stall:2", "3:drop-tx:1", "0:die:4"]) == {3: ["stall:2", "drop-tx:1"], 0: ["die:4"]}
    with pytest.raises(ValueError):
        parse_robot_faults(["stall:2"])


def test_links_of_a_launch(tmp_path):
    links = HalLinks(["sim", "can", "mavlink", "mavlink"], tmp_path, isolate=True, faults={1: ["stall:2"]})
    assert links.robots() == [1, 2, 3]
    assert links.agent_args(0) == [] and links.agent_args(1) == ["--hal", CAN_BUS]
    p2, p3 = links.ports[2], links.ports[3]
    assert p2 != p3 and links.agent_args(2) == ["--hal", f"mavlink:udpout:127.0.0.1:{p2}"]
    assert links.emulator_args(1) == ["--id", "1", "--can", CAN_BUS, "--fault", "stall:2"]
    assert links.emulator_args(3)[:4] == ["--id", "3", "--mavlink", f"udpin:127.0.0.1:{p3}"]
    key = tmp_path / "mavlink.key"
    assert len(key.read_bytes()) == 32 and key.stat().st_mode & 0o077 == 0
    assert links.env() == {"DIRAC_MAVLINK_KEY_FILE": str(key)}
    assert links.summary() == {"links": {"can": 1, "mavlink": 2, "sim": 1},
                               "emulators": {"1": None, "2": None, "3": None}}  # no reports yet
    (tmp_path / "emulator-1.json").write_text('{"executed": [[5, 0, 1]], "repeats": 2, "dropped": 0, '
                                              '"refused": 0, "fired": ["stall:2"], "stalled": true, "dead": false}')
    assert links.summary()["emulators"]["1"] == {"commands": 1, "repeats": 2, "dropped": 0, "refused": 0,
                                                  "fired": ["stall:2"], "stalled": True}
    assert links.reports()["1"]["executed"] == [[5, 0, 1]]


def test_can_needs_the_namespace_and_faults_need_an_emulator(tmp_path):
    with pytest.raises(ValueError, match="--isolate"):
        HalLinks(["sim", "can"], tmp_path, isolate=False)
    with pytest.raises(ValueError, match="no emulator"):
        HalLinks(["sim", "mavlink"], tmp_path, isolate=False, faults={0: ["stall:1"]})
    assert HalLinks(["sim", "mavlink"], tmp_path, isolate=False).robots() == [1]  # MAVLink: loopback, no namespace
