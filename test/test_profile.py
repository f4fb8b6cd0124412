"""Profiles: YAML loading, strict validation with file/key/expected/actual in the message."""

import pytest
import yaml

from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, ProfileError, check_value, controller_params
from sim_node.plant.config import PLANT_SCHEMA, SCHEMAS, load, plant_from_profile


def test_paper_profile_matches_spec_table_2():
    p = load("paper")
    c = p.controller()
    assert c.variant == "proposed"
    assert c.ipid.kp == (8.0,) * 4 and c.ipid.ki == (0.002,) * 4 and c.ipid.kd == (1.6,) * 4
    assert c.ipid.m_bar == (0.4, 0.002, 0.002, 0.004)
    assert c.rbf.centers == (-1.0, -0.5, 0.0, 0.5, 1.0) and c.rbf.width == (15.0,) * 4
    assert c.rbf.w0 == (0.1, 0.01, 0.1, 0.01, 0.1)
    assert (c.rbf.gamma[0], c.rbf.sigma[0], c.robust.mu1[0], c.robust.mu2[0]) == (0.7, 0.2, 0.5, 0.2)
    assert (c.robust.kappa[0], c.robust.beta[0], c.robust.threshold[0]) == (0.01, 0.001, 0.1)
    assert (c.lyapunov.p12, c.lyapunov.p22) == (0.5, 28.5) and c.pid.kp == (8.0,) * 4
    assert c.mixer_d == pytest.approx(0.024 * 1.8e-4)
    pl = plant_from_profile(p)
    assert pl.steps == 20000 and pl.initial_state[:6] == (0.3, 0.2, 0.0, 0.05, 0.035, 0.0)
    assert load("paper_literal").controller().ipid.m_bar == (0.02,) * 4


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
        ({"rbf": {"centers": [0.0, 1.0], "w0": [0.1]}}, "rbf", "one weight per centre (2), got 1"),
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


def test_the_built_in_parts_are_declared_once_and_the_schema_follows():
    """Each built-in parameter is one field of its part's dataclass (ipid.py, rbf.py, robust_term.py,
    lyapunov.py, pid.py); the ROS schema's name, default, range and read-only flag come from it."""
    from dataclasses import fields

    from quad_rbf_ipid.laws.controller import PARTS, ControllerParams, updated

    names = set()
    for part, cls in PARTS.items():
        for f in fields(cls):
            meta = f.metadata["quad_rbf_ipid"]
            spec = CONTROLLER_SCHEMA[f"{part}.{f.name}"]
            names.add(spec.name)
            assert spec.default == f.default and spec.read_only == (not meta["live"]), spec.name
            assert (spec.lo, spec.hi) == (meta["lo"], meta["hi"]) and meta["description"] in spec.description
    assert {"ipid.kp", "rbf.w0", "robust.threshold", "lyapunov.p22", "pid.kd"} <= names
    assert CONTROLLER_SCHEMA["rbf.centers"].length is None and CONTROLLER_SCHEMA["robust.mu1"].length == 4
    # a ROS-named change reaches the part
    p = updated(ControllerParams(), {"robust.threshold": (0.2,) * 4, "variant": "pid"})
    assert p.robust.threshold == (0.2,) * 4 and p.variant == "pid" and p.ipid == ControllerParams().ipid
    assert controller_params({"robust.threshold": [0.2] * 4}).robust.threshold == (0.2,) * 4


def _perturbed(spec, rng):
    """Another value for ``spec``: mostly valid (in range), sometimes one the checks refuse."""
    import math
    from quad_rbf_ipid.profile import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING

    def num(x):
        y = x * rng.uniform(0.5, 1.5) + rng.uniform(-0.1, 0.1)
        if rng.random() < 0.8:                       # keep it in range
            lo = -math.inf if spec.lo is None else spec.lo
            hi = math.inf if spec.hi is None else spec.hi
            y = min(max(y, lo + 1e-6 if spec.lo_open or lo > -math.inf else lo), hi)
        return y
    if spec.type == DOUBLE:
        return num(spec.default)
    if spec.type == DOUBLE_ARRAY:
        return [num(x) for x in spec.default]
    if spec.type == INTEGER:
        return int(spec.default) + rng.choice([-1, 1])
    if spec.type == BOOL:
        return not spec.default
    if spec.type == STRING and spec.choices:
        return rng.choice(spec.choices)
    return spec.default


@pytest.mark.parametrize("variant", ["proposed", "pid", "adrc", "px4_cascade"])
def test_a_live_sets_incremental_build_is_the_whole_build(variant):
    """The controller checks a live set with controller_params_changed (the changed fields only, issue #23):
    it must give what the whole build gives, values and refusals alike, for any set of changes."""
    import random

    from quad_rbf_ipid.profile import controller_params_changed, controller_schema

    rng = random.Random(7)
    schema = controller_schema(variant)
    base = {k: s.default for k, s in schema.items()}
    base["variant"] = variant
    p = controller_params(base)
    keys = [k for k, s in schema.items() if (s.field is not None or s.law is not None) and k != "variant"]
    assert len(keys) > 20
    refused = 0
    for _ in range(300):
        changes = {k: _perturbed(schema[k], rng) for k in rng.sample(keys, rng.choice([1, 1, 2, 3, 6]))}
        if rng.random() < 0.1:                        # a cross-field rule broken: refused by both builds
            changes["saturation.u_z_min"] = merged_max = {**base, **changes}["saturation.u_z_max"] + 1.0
            assert merged_max > 0
        if rng.random() < 0.05:
            changes["rbf.w0"] = [0.1]                 # not one weight per centre
        merged = {**base, **changes}
        try:
            want = controller_params(merged)
        except ProfileError as exc:
            refused += 1
            with pytest.raises(ProfileError) as got:
                controller_params_changed(p, base, changes)
            assert (str(got.value), got.value.key) == (str(exc), exc.key)
            continue
        assert controller_params_changed(p, base, changes) == want, changes
    assert 0 < refused < 300                          # both kinds were tried
    other = next(v for v in ("pid", "proposed") if v != variant)
    assert controller_params_changed(p, base, {"variant": other}) == controller_params({**base, "variant": other})
