"""Fuzz tests of the workspace reader and the CLI's options (issue 10, item 7).

The reader may only return a :class:`Workspace` or raise the project's :class:`InputError`;
the CLI may only exit 0, 1, 2 or 3, never 4 (an internal error) nor with a traceback.

Documents come from three sources: YAML-ish structures built from scratch (every YAML type:
nulls, bools, huge integers, NaN and infinities, strings, nested lists and mappings), the
shipped ``workspaces/*.yaml`` with their parsed structure mutated (a key dropped, added or
retyped, a value replaced) and the same files with their text mutated (truncated, a line
duplicated or dropped, bytes inserted, re-encoded). Each goes through ``workspace_from_dict``
and, written to a file, through ``load_workspace``.

The bugs these tests found are kept, minimised, in :data:`FOUND` as regression tests.
"""

from __future__ import annotations

import copy
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from shapely.errors import GEOSException

from ltlplan import workspace as wsmod
from ltlplan.exceptions import InputError
from ltlplan.workspace import Workspace, load_workspace, workspace_from_dict

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "workspaces").glob("*.yaml"))
TEXTS = {p.name: p.read_text(encoding="utf-8") for p in SHIPPED}
DOCS = {name: yaml.safe_load(text) for name, text in TEXTS.items()}

FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.data_too_large])


# ------------------------------------------------------------------------------ known bugs


def _fig1(**changes) -> dict:
    data = copy.deepcopy(DOCS["paper_fig1.yaml"])
    data.update(changes)
    return data


def _powerline_inspection(**changes) -> dict:
    data = copy.deepcopy(DOCS["powerline.yaml"])
    data["inspections"][0].update(changes)
    return data


def _load_text(text: str) -> Workspace:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "site.yaml"
        path.write_text(text, encoding="utf-8")
        return load_workspace(path)


@dataclass(frozen=True)
class Found:
    """A foreign exception the fuzz found in the reader (fixed since): the exception it
    was and a minimal reproduction."""

    exception: type[BaseException]
    reproduce: Callable[[], object]


FOUND = {
    # `? [a, b]`: a list as a mapping key met `key in seen` in the duplicate-key loader
    "unhashable_yaml_key": Found(
        TypeError, lambda: _load_text(TEXTS["paper_fig1.yaml"] + "? [a, b]\n: 1\n")),
    # integers beyond float range: math.isfinite(10**400) raises OverflowError
    "huge_int_number": Found(
        OverflowError, lambda: workspace_from_dict(_fig1(grid={"resolution": 10**400}))),
    "huge_int_param": Found(
        OverflowError, lambda: workspace_from_dict(_fig1(controller={"dt": 10**400}))),
    "huge_int_origin": Found(
        OverflowError, lambda: workspace_from_dict(_fig1(origin={"lat": 10**400, "lon": 0}))),
    # sorting unknown keys of mixed types
    "origin_mixed_keys": Found(TypeError, lambda: workspace_from_dict(
        _fig1(origin={"lat": 1, "lon": 1, True: 0, "x": 0}))),
    # (xmax - xmin) / resolution overflowing to inf, then round(inf)
    "cells_overflow": Found(OverflowError, lambda: workspace_from_dict(
        _fig1(bounds={"x": [-1e308, 1e308], "y": [0, 10]}))),
    "cells_overflow_resolution": Found(OverflowError, lambda: workspace_from_dict(
        _fig1(grid={"resolution": 1e-320}))),
    # `d["line"] not in lines` with a list or a mapping as the line
    "unhashable_inspection_line": Found(TypeError, lambda: workspace_from_dict(
        _powerline_inspection(line=["line_a"]))),
    "unhashable_inspection_line_mapping": Found(TypeError, lambda: workspace_from_dict(
        _powerline_inspection(line={"a": 1}))),
    # a finite but huge standoff made the corridor's offsets infinite (GEOSException)
    "corridor_overflow": Found(GEOSException, lambda: workspace_from_dict(
        _powerline_inspection(standoff=1e308))),
}


def _event(name: str) -> None:
    if currently_in_test_context():  # the regression tests call read_or_refuse directly
        event(name)


def read_or_refuse(read: Callable[[], object]) -> object:
    """Run one read: a Workspace or an InputError with a message; anything else raises."""
    try:
        result = read()
    except InputError as err:
        assert str(err).strip(), "an InputError with no message"
        _event("InputError")
        return err
    assert isinstance(result, Workspace), type(result)
    _event("Workspace")
    return result


@pytest.mark.parametrize("name", list(FOUND))
def test_found_by_the_fuzz(name):
    """Each reproduction gives a Workspace or an InputError naming the file, not the
    foreign exception it once raised."""
    try:
        read_or_refuse(FOUND[name].reproduce)
    except FOUND[name].exception as exc:
        pytest.fail(f"{name}: {type(exc).__name__}: {exc}")


# ------------------------------------------------------------------------------ strategies


KEYS = sorted({*wsmod._READERS, "x", "y", "theta", "resolution", "connectivity", "name",
               "center", "radius", "safety_radius", "disc", "rect", "polygon", "min", "max",
               "points", "clearance", "line", "from", "to", "standoff", "side", "width",
               "lat", "lon", "alt", "sigma", "v_max", "omega_max", "lookahead",
               *(f.name for f in fields(wsmod.Controller))})

huge_ints = st.one_of(st.integers(min_value=2**53, max_value=10**320),
                      st.integers(min_value=-(10**320), max_value=-(2**53)))
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(-3, 10), huge_ints,
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-20, 20),
    st.sampled_from([0.0, -0.0, 1e-320, 1e308, -1e308, 5e-324, math.nan, math.inf]),
    st.text(max_size=10), st.sampled_from(["goal", "obs", "tower", "Goal", "G !obs & F goal",
                                           "left", "right", "hard", "smooth", "1", ""]),
)
keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=6), st.integers(-2, 2), st.none(),
                 st.booleans())
yamlish = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=5)), max_leaves=16)
# mostly mappings over the workspace's own keys, so that readers beyond the top level run
documents = st.one_of(yamlish, st.dictionaries(st.sampled_from(KEYS), yamlish, max_size=8))


def _paths(node, prefix=()):
    """Every (container path, key) in a parsed document, depth first."""
    if isinstance(node, dict):
        items = list(node.items())
    elif isinstance(node, list):
        items = list(enumerate(node))
    else:
        return
    for key, value in items:
        yield prefix, key
        yield from _paths(value, (*prefix, key))


def _at(doc, path):
    for key in path:
        doc = doc[key]
    return doc


def _retype(value):
    if isinstance(value, dict):
        return list(value.values())
    if isinstance(value, list):
        return {f"k{i}": v for i, v in enumerate(value)}
    if isinstance(value, str):
        return [value]
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, float)):
        return str(value)
    return {}


@st.composite
def mutated_documents(draw) -> dict:
    """A shipped workspace's parsed structure with one to four mutations."""
    doc = copy.deepcopy(DOCS[draw(st.sampled_from(sorted(DOCS)))])
    for _ in range(draw(st.integers(1, 4))):
        paths = list(_paths(doc))
        if not paths:
            break
        prefix, key = draw(st.sampled_from(paths))
        parent = _at(doc, prefix)
        kind = draw(st.sampled_from(["drop", "replace", "retype", "add", "scale"]))
        if kind == "drop":
            del parent[key]
        elif kind == "replace":
            parent[key] = draw(yamlish)
        elif kind == "retype":
            parent[key] = _retype(parent[key])
        elif kind == "scale" and isinstance(parent[key], (int, float)):
            factor = draw(st.sampled_from([0, -1, 0.5, 2, 1e300, 1e-300, 1e308, 1e-310]))
            try:
                parent[key] = parent[key] * factor
            except OverflowError:  # a huge integer times a float: keep the integer
                pass
        elif isinstance(parent, dict):
            parent[draw(keys)] = draw(yamlish)
        else:
            parent.append(draw(yamlish))
    return doc


@st.composite
def mutated_texts(draw) -> bytes:
    """A shipped workspace's text with one to three text mutations, then encoded."""
    text = TEXTS[draw(st.sampled_from(sorted(TEXTS)))]
    for _ in range(draw(st.integers(1, 3))):
        lines = text.splitlines(keepends=True)
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        pos = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["truncate", "duplicate", "drop", "insert", "swap",
                                     "indent"]))
        if kind == "truncate":
            text = text[:pos]
        elif kind == "duplicate" and lines:
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
            text = "".join(lines)
        elif kind == "drop" and lines:
            del lines[i]
            text = "".join(lines)
        elif kind == "insert":
            text = text[:pos] + draw(st.text(max_size=6)) + text[pos:]
        elif kind == "swap" and lines:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
            text = "".join(lines)
        elif lines:
            lines[i] = draw(st.sampled_from(["  ", "\t", "- ", "? ", "&a ", "*a ", "!!str "])) \
                + lines[i]
            text = "".join(lines)
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8-sig", "utf-16", "utf-32",
                                     "latin-1"]))
    raw = text.encode(encoding, errors="replace")
    if draw(st.booleans()):
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(max_size=6)) + raw[pos:]
    return raw


# ------------------------------------------------------------------------------ the reader


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as path:
        yield Path(path)


def _load_bytes(folder: Path, raw: bytes):
    fd, name = tempfile.mkstemp(suffix=".yaml", dir=folder)
    with os.fdopen(fd, "wb") as fh:
        fh.write(raw)
    try:
        return read_or_refuse(lambda: load_workspace(name))
    finally:
        os.unlink(name)


def _dump(doc) -> str | None:
    try:
        return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    except yaml.YAMLError:
        return None


@settings(FUZZ, max_examples=500)
@given(doc=documents)
def test_fuzz_documents_from_scratch(folder, doc):
    read_or_refuse(lambda: workspace_from_dict(copy.deepcopy(doc), "fuzz.yaml"))
    text = _dump(doc)
    if text is not None:
        _load_bytes(folder, text.encode("utf-8"))


@settings(FUZZ, max_examples=700)
@given(doc=mutated_documents())
def test_fuzz_mutated_workspaces(folder, doc):
    read_or_refuse(lambda: workspace_from_dict(copy.deepcopy(doc), "fuzz.yaml"))
    text = _dump(doc)
    if text is not None:
        _load_bytes(folder, text.encode("utf-8"))


@settings(FUZZ, max_examples=700)
@given(raw=mutated_texts())
def test_fuzz_mutated_texts(folder, raw):
    _load_bytes(folder, raw)


def test_shipped_workspaces_load():
    """The mutations start from documents the reader accepts."""
    for path in SHIPPED:
        assert isinstance(load_workspace(path), Workspace), path


# ------------------------------------------------------------------------------ the CLI


TINY = {
    "bounds": {"x": [0, 3], "y": [0, 2]},
    "grid": {"resolution": 0.5},
    "start": {"x": 0.25, "y": 0.25},
    "obstacles": [{"name": "tower", "center": [1.5, 1], "radius": 0.2, "safety_radius": 0.4}],
    "regions": [{"name": "goal", "rect": {"min": [2.5, 1.5], "max": [3, 2]}}],
    "spec": "G !obs & F goal",
}
FORMULAS = ["G !obs & F goal", "F goal", "G F goal & G !tower", "F Goal", "G !obs &", "X",
            "goal U obs", "F nowhere", "", "G(!obs) & F(goal & X goal)", "!"]
CHECK_OPTIONS = {"--formula": st.one_of(st.sampled_from(FORMULAS), st.text(max_size=8)),
                 "--spec": st.sampled_from(["missing.ltl", "spec.ltl", ".", "site.yaml"]),
                 "--max-memory": st.one_of(st.sampled_from(["1", "8G", "1k", "0", "-1", "x",
                                                            "1.5m", "2TiB"]),
                                           st.text(max_size=4)),
                 "--json": None, "--debug": None, "--quiet": None, "-q": None,
                 "--bogus": None, "--help": None}
PLAN_OPTIONS = {**CHECK_OPTIONS,
                "--alpha": st.sampled_from(["1", "0", "-1", "nan", "inf", "1e308", "x", "0.5"]),
                "-o": st.sampled_from(["m.csv", "m.json", "m.plan", "m.kml", "m.txt", "noext",
                                       ".", "sub/m.csv", "/proc/m.csv", ""]),
                "--format": st.sampled_from(["csv", "json", "qgc", "wpl", "geojson", "kml",
                                             "nope"]),
                "--laps": st.sampled_from(["1", "2", "0", "-3", "x"]),
                "--end": st.sampled_from(["rtl", "land", "loiter", "fly"]),
                "--dot": st.sampled_from(["p.dot", ".", "/proc/p.dot", "sub/p.dot"]),
                "--plot": st.sampled_from(["p.png", "p.svg", "p.txt", "p", "/proc/p.png"])}


@st.composite
def command_lines(draw) -> list[str]:
    command = draw(st.sampled_from(["check", "plan"]))
    table = CHECK_OPTIONS if command == "check" else PLAN_OPTIONS
    args = [command, draw(st.sampled_from(["site.yaml", "site.yaml", "missing.yaml", "."]))]
    for name in draw(st.lists(st.sampled_from(sorted(table)), max_size=5)):
        args.append(name)
        if table[name] is not None:
            args.append(draw(table[name]))
    if draw(st.booleans()):
        args = draw(st.permutations(args))
    return list(args)


@settings(FUZZ, max_examples=300)
@given(args=command_lines())
def test_fuzz_cli_options(folder, args):
    from click.testing import CliRunner

    from ltlplan.cli import main

    work = Path(tempfile.mkdtemp(dir=folder))
    (work / "site.yaml").write_text(yaml.safe_dump(TINY), encoding="utf-8")
    (work / "spec.ltl").write_text("# a spec\nG !obs & F goal\n", encoding="utf-8")
    old = os.getcwd()
    os.chdir(work)
    try:
        result = CliRunner().invoke(main, args, env={"NO_COLOR": "1"})
    finally:
        os.chdir(old)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    output = result.stdout + result.stderr
    assert "Traceback" not in output, output
    assert not any(line.startswith("internal error") for line in result.stderr.splitlines()), \
        (args, output)
    assert result.exit_code in (0, 1, 2, 3), (args, result.exit_code, output)
    event(f"exit {result.exit_code}")
