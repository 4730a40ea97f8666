"""Rig files (processing/rig.py): presets and one clear line per bad rig."""
from __future__ import annotations

import numpy as np
import pytest

from processing.errors import InputError
from processing.rig import load_rig, parse_rig, presets


def _rig(*bones, **top):
    return parse_rig({"bone": list(bones), **top})


def _bone(name, parent="root", length_m=0.3, rest=(1, 0, 0), **kw):
    return {"name": name, "parent": parent, "length_m": length_m, "rest": list(rest), **kw}


def test_presets_load_with_the_documented_sensor_layouts():
    assert {"arm", "arm_leg", "full_body"} <= set(presets())
    arm = load_rig("arm")
    assert [(b.name, b.sensor) for b in arm.bones] == [
        ("upper_arm_r", "s1"), ("forearm_r", "s2"), ("hand_r", "s3")]
    body = load_rig("full_body")
    driven = {b.sensor: b.name for b in body.bones if b.sensor}
    assert driven == {"s1": "upper_arm_r", "s2": "forearm_r", "s3": "upper_arm_l",
                      "s4": "thigh_r", "s5": "shin_r"}
    assert len(body.bones) > 5  # unsensed bones present, held at rest
    assert len(load_rig("arm_leg").sensors) == 5


def test_bones_are_ordered_parents_first_whatever_the_file_order():
    rig = _rig(_bone("c", "b"), _bone("b", "a"), _bone("a"))
    assert rig.names == ["a", "b", "c"]
    assert [b.parent for b in rig.bones] == [-1, 0, 1]


def test_default_export_axes_are_y_up_facing_z():
    rig = _rig(_bone("a"))
    np.testing.assert_array_equal(rig.export_axes @ [0, 0, 1], [0, 1, 0])  # up -> +Y
    np.testing.assert_array_equal(rig.export_axes @ [1, 0, 0], [0, 0, 1])  # facing -> +Z


def test_keyed_root_is_interpolated_and_held():
    rig = _rig(_bone("a"), root={"keys": [[0.0, 0, 0, 1], [2.0, 1, 0, 1]]})
    np.testing.assert_allclose(rig.root_positions(np.array([-1.0, 1.0, 5.0]))[:, 0], [0, 0.5, 1])


@pytest.mark.parametrize("bones, message", [
    ((_bone("a", "b"), _bone("b", "a")), "bones form a cycle: a -> b -> a"),
    ((_bone("a", "nothere"),), "bone 'a': unknown parent 'nothere'"),
    ((_bone("a", length_m=0),), "bone 'a': length_m must be a positive number of metres, got 0"),
    ((_bone("a", length_m=-0.2),), "length_m must be a positive number"),
    ((_bone("a", rest=(0, 0, 0)),), "bone 'a': rest must be a non-zero direction"),
    ((_bone("a", sensor="s9"),), "bone 'a': sensor must be one of s1, s2, s3, s4, s5"),
    ((_bone("a", sensor="s1"), _bone("b", sensor="s1")), "sensor s1 drives more than one bone"),
    ((_bone("a", lenght_m=1),), "bone 'a': unknown key 'lenght_m'"),
    ((_bone("a"), _bone("a")), "bone name 'a' is used twice"),
    ((_bone("a"), _bone("b", "a", offset_m=[0, 0, 1])), "offset_m is only for bones attached to the root"),
])
def test_bad_rigs_give_one_clear_line(bones, message):
    with pytest.raises(InputError) as e:
        _rig(*bones)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_mirroring_export_axes_are_refused():
    with pytest.raises(InputError, match="a rotation, not a mirror"):
        _rig(_bone("a"), export={"x": "+z", "y": "-x", "z": "+y"})


def test_a_bone_driven_by_a_sensor_the_capture_lacks_is_named():
    rig = _rig(_bone("a", sensor="s1"), _bone("b", "a", sensor="s4"))
    rig.check_sensors(["s1", "s4"])
    with pytest.raises(InputError, match=r"bone 'b' is driven by sensor s4, which the capture does not "
                                         r"have \(it has s1, s2\)"):
        rig.check_sensors(["s1", "s2"])


def test_rig_file_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[[bone]]\nname = "a"\nlength_m = 0.3\nrest = [1, 0]\n')
    with pytest.raises(InputError, match=r"bad.toml: bone 'a': rest must be three numbers"):
        load_rig(p)
    with pytest.raises(InputError, match="no such rig file"):
        load_rig(tmp_path / "missing.toml")
    p.write_text("[[bone]\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_rig(p)


def test_a_folder_named_like_a_preset_does_not_hide_it(tmp_path, monkeypatch):
    """A take folder `arm/` processed from its parent with `rig = "arm"`: the name is the preset
    (it was read as the folder: "arm: is a directory, expected a rig file")."""
    from processing.rig import load_rig
    (tmp_path / "arm").mkdir()
    monkeypatch.chdir(tmp_path)
    assert load_rig("arm").name == "arm"
