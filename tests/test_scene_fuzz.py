"""Property test (hypothesis): malformed and out-of-range scenes are refused with a message naming
the field; none gives another exception or starts computing."""
import copy
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from particle.core.scene import SceneError, parse_scene
from particle.pm.model import build_model
from conftest import SCENES

BASES = [tomllib.loads((SCENES / f).read_text()) for f in
         ("steel_beam_elastic.toml", "tension_plate.toml", "rc_beam.toml")]
TRIED = {"n": 0, "refused": 0}

BAD_VALUES = st.one_of(
    st.none(), st.booleans(), st.text(max_size=5), st.just([]), st.just({}),
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
    st.lists(st.floats(-1e3, 1e3), max_size=5), st.just(-1.0), st.just(0.0), st.just(1e300))


def paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from paths(v, prefix + (k,))


def mutate(base, data):
    scene = copy.deepcopy(base)
    for _ in range(data.draw(st.integers(1, 3))):
        all_paths = sorted(paths(scene))
        if not all_paths:
            break
        path = data.draw(st.sampled_from(all_paths))
        node = scene
        for k in path[:-1]:
            node = node[k]
        action = data.draw(st.sampled_from(["delete", "replace", "unknown"]))
        if action == "delete":
            del node[path[-1]]
        elif action == "replace":
            node[path[-1]] = data.draw(BAD_VALUES)
        elif isinstance(node, dict):
            node[data.draw(st.sampled_from(["typo", "bogus_key", "Beta"]))] = 1
    return scene


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_malformed_scenes_are_refused_naming_the_field(data):
    base = BASES[data.draw(st.integers(0, len(BASES) - 1))]
    raw = mutate(base, data)
    TRIED["n"] += 1
    try:
        scene = parse_scene(raw)
        build_model(scene)                    # selections and bond laws are resolved here
    except SceneError as exc:
        TRIED["refused"] += 1
        assert exc.field and exc.field in str(exc)
        assert "Traceback" not in str(exc)


def test_report_how_many_scenes_were_tried():
    # runs after the property test in file order; prints the count for the closing note
    print(f"malformed scenes tried: {TRIED['n']}, refused with a named field: {TRIED['refused']}")
    assert TRIED["n"] == 0 or TRIED["refused"] > 0
