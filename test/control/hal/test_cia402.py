"""The host side of CiA 402 that needs no drive: the interpolation period's encoding,
the ``canopen`` section of a profile, and the enable / disable / fault-reset sequences
against the statusword values CiA 402 (IEC 61800-7-201) defines."""

from __future__ import annotations

import pytest
import yaml

from svea_control.core.config import config_dir
from svea_control.hal.cia402 import interpolation_period
from svea_control.hal.profile import ProfileError, load_profile, profile_from_dict

CAN = config_dir() / "can"


@pytest.mark.parametrize("rate, want", [(1000.0, (1, -3)), (500.0, (2, -3)), (250.0, (4, -3)),
                                        (3000.0, (33, -5)), (8000.0, (125, -6)), (10.0, (100, -3))])
def test_interpolation_period_is_the_closest_representable(rate: float, want: tuple[int, int]) -> None:
    # 0x60C2: period = value * 10^index s, value an UNSIGNED8; 1/3000 s = 333.3 us has no
    # exact form (333 needs more than 8 bits), 33e-5 s is the closest
    assert interpolation_period(1.0 / rate) == want


def test_shipped_cia402_profile_names_an_object_for_every_pdo_field() -> None:
    p = load_profile(CAN / "cia402_cst.yaml")
    assert p.canopen is not None and p.canopen.node_id == 1 and p.canopen.eds.is_file()
    objects = {f.name: f.object for fr in p.frames for f in fr.fields if f.object}
    # CiA 402's objects for the standard quantities
    assert objects["controlword"] == (0x6040, 0) and objects["tau_m"] == (0x6071, 0)
    assert objects["statusword"] == (0x6041, 0) and objects["theta"] == (0x6064, 0)
    assert objects["thetadot"] == (0x606C, 0) and objects["tau_m_actual"] == (0x6077, 0)


def test_cia402_sequences_follow_the_state_machine() -> None:
    p = load_profile(CAN / "cia402_cst.yaml")
    # controlword commands and statusword (mask, value) of CiA 402, written out here
    disable_voltage, fault_reset, shutdown, switch_on, enable_op = 0x00, 0x80, 0x06, 0x07, 0x0F
    sod, ready, switched_on, op_enabled = (0x4F, 0x40), (0x6F, 0x21), (0x6F, 0x23), (0x6F, 0x27)
    voltage_off = (0x07, 0x00)   # not ready to switch on, switch on disabled or fault

    def seq(what):
        return [(st.set[0][2], (st.expect[0].mask, st.expect[0].value)) for st in p.handshake[what]]

    reset = [(disable_voltage, voltage_off), (fault_reset, sod)]
    assert seq("enable") == reset + [(shutdown, ready), (switch_on, switched_on), (enable_op, op_enabled)]
    assert seq("disable") == [(shutdown, ready)]
    assert seq("reset") == reset
    # the fault reset is a rising edge of bit 7: the drive has seen bit 7 low first
    assert p.handshake["enable"][0].settle_cycles >= 2
    assert all(st.set[0][:2] == ("rpdo1", "controlword") and st.expect[0].field == "statusword"
               for st in p.handshake["enable"])


def _profile(tmp_path, edit) -> dict:
    d = yaml.safe_load((CAN / "cia402_cst.yaml").read_text())
    d["canopen"]["eds"] = str(CAN / "eds" / "svea_virtual_cst.eds")
    edit(d)
    return d


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["frames"]["tpdo4"]["fields"]["tau_j"].pop("object"),
     r"frame tpdo4: a CANopen profile names the object of every PDO field: tau_j has none"),
    (lambda d: d["frames"]["tpdo4"]["fields"]["tau_j"].update(object="0x20:00"),
     r"tau_j.object: index 0x1000..0xFFFF"),
    (lambda d: d["frames"]["tpdo4"]["fields"]["tau_j"].update(object=[1, 2]),
     r"tau_j.object: expected an object index"),
    (lambda d: d["canopen"].update(node_id=200), r"canopen.node_id: must be in \[1, 127\]"),
    (lambda d: d["canopen"].update(eds="nowhere.eds"), r"canopen.eds: nowhere.eds: no such file"),
    (lambda d: d["canopen"].update(sync_period=1), r"canopen: unknown keys \['sync_period'\]"),
    (lambda d: d["frames"]["rpdo1"]["fields"].update(cw=d["frames"]["rpdo1"]["fields"].pop("controlword")),
     r"CiA 402 needs a host field controlword"),
])
def test_bad_canopen_sections_are_refused_by_name(tmp_path, edit, match: str) -> None:
    with pytest.raises(ProfileError, match=match):
        profile_from_dict(_profile(tmp_path, edit), "cia402_test.yaml")


def test_a_profile_of_its_own_handshake_keeps_it() -> None:
    d = _profile(None, lambda d: d.update(handshake={"enable": [{"set": {"rpdo1.controlword": 0x0F},
                                                                  "expect": {"tpdo1.statusword": 0x27}}]}))
    p = profile_from_dict(d, "cia402_test.yaml")
    assert len(p.handshake["enable"]) == 1 and "reset" not in p.handshake
