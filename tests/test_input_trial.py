"""Issue 20, items 6 and 12: what a crew's own input files met.

Every text input (workspace, ``--spec``, ``--clearances``, a GeoJSON given to ``import``) is
read by the same rules: UTF-8, or UTF-16/32 with a byte-order mark, each giving the same
answer as UTF-8; Latin-1 is refused in one line that names the file and the encoding to save
it in. A name YAML reads as a boolean or number gets advice that, followed, is accepted; an
empty file, the memory guard, a tiny region on a refined grid and the help texts say what
they mean.
"""

from __future__ import annotations

import codecs
import json
import re
from pathlib import Path

import pytest
import yaml
from test_hardening import FIG1, assert_refused, run_inprocess, snapshot

ROOT = Path(__file__).resolve().parents[1]
GIS = ROOT / "tests" / "data" / "gis"
NON_ASCII = "# caf\u00e9 \u2014 the inspection of span 1\n"

BOMS = {"utf-8-sig": (codecs.BOM_UTF8, "utf-8"), "utf-16-le": (codecs.BOM_UTF16_LE, "utf-16-le"),
        "utf-16-be": (codecs.BOM_UTF16_BE, "utf-16-be"),
        "utf-32-le": (codecs.BOM_UTF32_LE, "utf-32-le")}


def _encoded(text: str, encoding: str) -> bytes:
    bom, codec = BOMS[encoding]
    return bom + text.encode(codec)


# ================================================================ item 6: encodings


@pytest.mark.parametrize("encoding", list(BOMS))
def test_spec_file_with_a_bom_reads_as_its_utf8_twin(tmp_path, encoding):
    """PowerShell's ``>`` writes UTF-16 with a BOM: the spec file says what its UTF-8 twin
    says (was: exit 4, UnicodeDecodeError)."""
    text = NON_ASCII + "G !obs &\n  G F goal  # the disc, again and again\n"
    (tmp_path / "utf8.ltl").write_text(text, encoding="utf-8")
    (tmp_path / "bom.ltl").write_bytes(_encoded(text, encoding))
    answers = []
    for args in (["--spec", "utf8.ltl"], ["--spec", "bom.ltl"], ["--formula", "G !obs & G F goal"]):
        run = run_inprocess("plan", FIG1, *args, "--json", cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        data = json.loads(run.stdout)
        answers.append((data["classification"], data["formula"], data["waypoints"]))
    assert answers[0] == answers[1] == answers[2] and answers[0][0] == "feasible"


CLEARANCES_ARGS = ["import", GIS / "line_a.osm", "-o", "site.yaml", "--clearances", "table.yaml"]
GEOJSON_ARGS = ["import", "site.json", "-o", "site.yaml"]  # .json: the format told by content


@pytest.mark.parametrize("encoding", ["utf-16-le", "utf-16-be", "utf-32-le", "utf-8-sig"])
@pytest.mark.parametrize("kind", ["clearances", "geojson"])
def test_import_inputs_with_a_bom_give_the_utf8_workspace(tmp_path, kind, encoding):
    """A ``--clearances`` table or a GeoJSON file with a BOM imports to the very bytes its
    UTF-8 twin gives (was: "cannot read the clearances file", "not valid JSON")."""
    if kind == "clearances":
        name, args = "table.yaml", CLEARANCES_ARGS
        text = NON_ASCII + "standard: site rule\ntable:\n  - {up_to_kv: 400, distance: 4.5}\n"
    else:
        name, args = "site.json", GEOJSON_ARGS
        text = (GIS / "line_a.geojson").read_text(encoding="utf-8")
    written = []
    for sub, raw in (("utf8", text.encode("utf-8")), ("bom", _encoded(text, encoding))):
        folder = tmp_path / sub
        folder.mkdir()
        (folder / name).write_bytes(raw)
        run = run_inprocess(*args, cwd=folder)
        assert run.returncode == 0, run.stderr
        written.append((folder / "site.yaml").read_bytes())
    assert written[0] == written[1]
    if kind == "clearances":  # the table was read, not the shipped one
        ws = yaml.safe_load(written[0])
        assert [line["clearance"] for line in ws["lines"]] == [4.5]


def _latin1_case(tmp_path: Path, kind: str) -> tuple[str, list]:
    """Write a Latin-1 input of ``kind``; return its name and the command reading it."""
    latin = "# Z\u00fcrich\n"
    if kind == "workspace":
        text = latin + FIG1.read_text(encoding="utf-8")
        name, args = "site.yaml", ["check", "site.yaml"]
    elif kind == "spec":
        text, name, args = latin + "G !obs & F goal\n", "s.ltl", ["check", FIG1, "--spec", "s.ltl"]
    elif kind == "clearances":
        text = latin + "table:\n  - {up_to_kv: 400, distance: 4.5}\n"
        name, args = "table.yaml", CLEARANCES_ARGS
    else:
        text = (GIS / "line_a.geojson").read_text(encoding="utf-8").replace(
            '"type": "FeatureCollection"', '"type": "FeatureCollection", "n": "Z\u00fcrich"', 1)
        name, args = "site.json", GEOJSON_ARGS
    (tmp_path / name).write_bytes(text.encode("latin-1"))
    return name, args


@pytest.mark.parametrize("kind", ["workspace", "spec", "clearances", "geojson"])
def test_latin1_input_refused_naming_the_file_and_the_encoding(tmp_path, kind):
    """The same rule for every input: exit 2, the first line names the file, the byte that is
    not UTF-8 and the encoding to save it in; nothing is written (was: exit 4 for a spec)."""
    name, args = _latin1_case(tmp_path, kind)
    before = snapshot(tmp_path)
    first = assert_refused(run_inprocess(*args, cwd=tmp_path), name)
    raw = (tmp_path / name).read_bytes()
    line = raw[:raw.index(b"\xfc")].count(b"\n") + 1
    assert f"byte 0xfc on line {line} " in first, first  # the u-umlaut, where it is
    assert re.search(r"save the [A-Za-z ]+ as UTF-8", first), first
    assert "UnicodeDecodeError" not in first and "codec" not in first, first
    assert snapshot(tmp_path) == before


