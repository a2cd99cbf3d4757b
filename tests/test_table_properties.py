"""Property tests over the channel and vehicle tables: bad values are ScenarioErrors.

Every key of every kind's schema gets numbers from the whole float range (NaN, infinities,
1e-300, 1e308, negatives), integers, booleans, strings and lists, one to three keys at a
time. Building the scenario either succeeds or raises ScenarioError naming a key under the
table; nothing else escapes (an OverflowError or ZeroDivisionError is shoal's own bug,
exit 70, where the input is at fault).
"""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shoal
from shoal.errors import ScenarioError, ShoalError
from shoal.scenario.load import build_scenario
from shoal.scenario.registry import channel_table_model, vehicle_table_model

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-300, 1e-9, 1e308, 0.5, 3.0, 100.0]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=False, min_value=-1e6, max_value=1e6), max_size=3),
)


def keys_of(model) -> list[str]:
    return sorted(k for k in model.model_fields if k not in ("kind", "model"))


CHANNEL_KEYS = {kind: keys_of(channel_table_model({"kind": kind})) for kind in ("delay", "tdma")}
VEHICLE_KEYS = {
    (model, parameters): keys_of(vehicle_table_model({"model": model}))
    for model, parameters in (("torpedo", "remus100"), ("auv3dof", "remus100"))
}

BASE_CHANNEL = {"delay": {"delay": 0.3}, "tdma": {"slot": 0.5}}


def scenario(channel=None, vehicle=None):
    data = {
        "name": "property",
        "topology": {"kind": "cycle", "agents": 3},
        "formation": {"position": ["5*cos(2*pi*i/3)", "5*sin(2*pi*i/3)"]},
        "simulation": {"duration": 5.0, "dt": 0.01},
    }
    if channel is not None:
        data["channel"] = channel
    if vehicle is not None:
        data["vehicle"] = vehicle
    return data


def builds_or_names(data, table: str) -> None:
    try:
        build_scenario(data)
    except ScenarioError as exc:
        assert exc.where.startswith(table) or exc.where.startswith("simulation"), str(exc)
        assert "\n" not in str(exc)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(sorted(CHANNEL_KEYS)),
    data=st.data(),
)
def test_any_channel_table_builds_or_names_its_key(kind, data):
    keys = data.draw(st.lists(st.sampled_from(CHANNEL_KEYS[kind]), min_size=1, max_size=3))
    table = {"kind": kind, **BASE_CHANNEL[kind]}
    for key in keys:
        table[key] = data.draw(VALUES)
    builds_or_names(scenario(channel=table), "channel")


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    which=st.sampled_from(sorted(VEHICLE_KEYS)),
    data=st.data(),
)
def test_any_vehicle_table_builds_or_names_its_key(which, data):
    model, parameters = which
    keys = data.draw(st.lists(st.sampled_from(VEHICLE_KEYS[which]), min_size=1, max_size=3))
    table = {"model": model, "parameters": parameters}
    for key in keys:
        value = data.draw(VALUES)
        table[key] = value if key != "parameters" or isinstance(value, str) else "remus100"
    builds_or_names(scenario(vehicle=table), "vehicle")


def test_the_strategies_reach_every_key():
    assert all(CHANNEL_KEYS.values()) and all(VEHICLE_KEYS.values())
    assert "bit_rate" in CHANNEL_KEYS["tdma"] and "loss_probability" in CHANNEL_KEYS["tdma"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(sorted(CHANNEL_KEYS)), data=st.data())
def test_a_channel_that_builds_is_designed_without_a_crash(kind, data):
    """What builds is certified: a verdict (any), never an exception that is not shoal's
    own (bit_rate = 1e-300 made an infinite slot and a LinAlgError, exit 70)."""
    keys = data.draw(st.lists(st.sampled_from(CHANNEL_KEYS[kind]), min_size=1, max_size=2))
    table = {"kind": kind, **BASE_CHANNEL[kind]}
    for key in keys:
        table[key] = data.draw(VALUES)
    try:
        sc = build_scenario(scenario(channel=table))
    except ScenarioError:
        return
    try:
        cert = shoal.design(sc)
    except ShoalError:
        return
    assert cert.channel is not None and cert.channel.stable in (True, False, None)
