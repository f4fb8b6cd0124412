"""Profiles: YAML loading, strict validation with file/key/expected/actual in the message."""

import pytest
import yaml

from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, ProfileError, check_value, controller_params
from sim_node.plant.config import PLANT_SCHEMA, SCHEMAS, load, plant_from_profile


def test_paper_profile_matches_spec_table_2():
    p = load("paper")
    c = p.controller()
    assert c.variant == "proposed"
    assert c.ipid_kp == (8.0,) * 4 and c.ipid_ki == (0.002,) * 4 and c.ipid_kd == (1.6,) * 4
    assert c.m_bar == (0.4, 0.002, 0.002, 0.004)
    assert c.rbf_centers == (-1.0, -0.5, 0.0, 0.5, 1.0) and c.rbf_width == (15.0,) * 4
    assert c.rbf_w0 == (0.1, 0.01, 0.1, 0.01, 0.1)
    assert (c.rbf_gamma[0], c.rbf_sigma[0], c.mu1[0], c.mu2[0]) == (0.7, 0.2, 0.5, 0.2)
    assert (c.kappa[0], c.beta[0], c.threshold[0]) == (0.01, 0.001, 0.1)
    assert c.mixer_d == pytest.approx(0.024 * 1.8e-4)
    pl = plant_from_profile(p)
    assert pl.steps == 20000 and pl.initial_state[:6] == (0.3, 0.2, 0.0, 0.05, 0.035, 0.0)
    assert load("paper_literal").controller().m_bar == (0.02,) * 4


def test_profile_files_only_use_known_keys_and_defaults_agree():
    """The YAML states every default explicitly and agrees with the schema defaults."""
    p = load("paper")
    for node, schema in (("controller", CONTROLLER_SCHEMA), ("plant", PLANT_SCHEMA)):
        for k, v in p.sections[node].items():
            assert v == schema[k].default or k in ("variant",), (node, k)


def _write(tmp_path, data):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(data))
    return str(f)


@pytest.mark.parametrize(
    "params, key, fragment",
    [
        ({"ipid": {"kp": [8.0, 8.0]}}, "controller.ipid.kp", "wrong length"),
        ({"ipid": {"kp": [8, 8, 8, 8]}}, "controller.ipid.kp", "8.0, not 8"),
        ({"ipid": {"kx": [8.0, 8.0, 8.0, 8.0]}}, "controller.ipid.kx", "unknown parameter"),
        ({"variant": "fuzzy"}, "controller.variant", "unknown value"),
        ({"ipid": {"m_bar": [0.0, 0.1, 0.1, 0.1]}}, "controller.ipid.m_bar", "out of range"),
        ({"gravity": ".nan"}, "controller.gravity", "wrong type"),
        ({"saturation": {"u_z_min": 11.0}}, "saturation.u_z_min", "u_z_min < u_z_max"),
    ],
)
def test_bad_controller_values_name_file_key_expected_actual(tmp_path, params, key, fragment):
    path = _write(tmp_path, {"controller": {"ros__parameters": params}})
    with pytest.raises(ProfileError) as ei:
        load(path)
    msg = str(ei.value)
    assert path in msg and key in msg and fragment in msg and "expected" in msg


def test_nan_is_rejected():
    with pytest.raises(ProfileError, match="not finite"):
        check_value(CONTROLLER_SCHEMA["gravity"], float("nan"))
    with pytest.raises(ProfileError, match="not finite"):
        check_value(CONTROLLER_SCHEMA["ipid.kp"], [8.0, float("inf"), 8.0, 8.0])


def test_unknown_node_section_and_missing_ros_parameters(tmp_path):
    with pytest.raises(ProfileError, match="unknown node section"):
        load(_write(tmp_path, {"planner": {"ros__parameters": {}}}))
    with pytest.raises(ProfileError, match="ros__parameters"):
        load(_write(tmp_path, {"controller": {"variant": "pid"}}))


def test_unknown_profile_name_lists_known():
    with pytest.raises(ProfileError, match="paper"):
        load("no_such_profile")


def test_schema_defaults_are_the_paper_values():
    assert controller_params({}) == load("paper").controller()
    assert set(SCHEMAS) == {"controller", "plant"}
