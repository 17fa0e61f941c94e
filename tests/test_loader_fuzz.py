"""Property-based tests: random and mutated system/task files never escape as a bare
traceback — every failure is an ffplanner error with a message."""

import shutil
import tempfile
from pathlib import Path

import yaml
from factories import SERIAL_DIR
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ffplanner
from ffplanner import FFPlannerError

SYSTEM = yaml.safe_load((SERIAL_DIR / "system.yaml").read_text())
TASK = yaml.safe_load((SERIAL_DIR / "task.yaml").read_text())

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda kids: st.one_of(
        st.lists(kids, max_size=4), st.dictionaries(st.text(max_size=8), kids, max_size=4)
    ),
    max_leaves=10,
)


def _paths(tree, prefix=()):
    """All key paths of a nested dict/list tree."""
    out = [prefix]
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(tree, path, new, delete):
    import copy

    tree = copy.deepcopy(tree)
    if not path:
        return new
    node = tree
    for key in path[:-1]:
        node = node[key]
    if delete and isinstance(node, dict):
        node.pop(path[-1], None)
    else:
        node[path[-1]] = new
    return tree


def _load(system_doc, task_doc, raw_system=None, raw_task=None):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        shutil.copy(SERIAL_DIR / "robot.urdf", d / "robot.urdf")
        (d / "system.yaml").write_text(raw_system if raw_system is not None else yaml.safe_dump(system_doc))
        (d / "task.yaml").write_text(raw_task if raw_task is not None else yaml.safe_dump(task_doc))
        try:
            task = ffplanner.load_task(d / "task.yaml")
            # building the NLP and the guess validates the rest (paths vs outputs, reach)
            nlp = ffplanner.build(task.problem.with_nodes(5), task.transcription)
            from ffplanner.transcription.guess import rigid_guess

            rigid_guess(nlp, task.problem.seed)
        except FFPlannerError as exc:
            assert str(exc).strip(), "an error without a message"


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(st.sampled_from(_paths(SYSTEM)), values, st.booleans())
def test_mutated_system_file(path, new, delete):
    _load(_mutate(SYSTEM, path, new, delete), TASK)


@SETTINGS
@given(st.sampled_from(_paths(TASK)), values, st.booleans())
def test_mutated_task_file(path, new, delete):
    _load(SYSTEM, _mutate(TASK, path, new, delete))


@SETTINGS
@given(st.text(max_size=200))
def test_random_text_as_task(text):
    _load(SYSTEM, None, raw_task=text)


@SETTINGS
@given(st.text(max_size=200))
def test_random_text_as_system(text):
    _load(None, TASK, raw_system=text)


@SETTINGS
@given(values)
def test_random_tree_as_task(tree):
    _load(SYSTEM, tree)
