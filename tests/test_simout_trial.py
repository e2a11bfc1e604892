"""A reused ``simulate -o`` folder (issue 20, item 9): it ends holding exactly the last run's
files, beside the user's own files untouched, and the console and ``--json`` list every file
written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from ltlplan.cli import main

PAPER = Path(__file__).resolve().parents[1] / "workspaces" / "paper_fig1.yaml"
# Every file any simulation writes, as the README lists them: what a folder may hold from an
# earlier run.
ALL_OUTPUTS = {"trajectory.csv", "runs.csv", "path.csv", "trajectory.geojson", "trajectory.png",
               "timeseries.png"}
USER_BYTES = b"crew notes: do not delete\n\x00\xff"


def expected(runs: int, plots: bool, geographic: bool) -> set[str]:
    """The README's list of what one simulation writes."""
    names = {"trajectory.csv" if runs == 1 else "runs.csv", "path.csv"}
    if geographic:
        names.add("trajectory.geojson")
    if plots:
        names |= {"trajectory.png"} | ({"timeseries.png"} if runs == 1 else set())
    return names


@pytest.fixture
def sites(tmp_path: Path) -> dict[bool, Path]:
    """The paper's site, local and with an origin (geographic), by geographic-ness."""
    data = yaml.safe_load(PAPER.read_text(encoding="utf-8"))
    geo = dict(data, origin={"lat": 47.3977, "lon": 8.5456, "alt": 488.0}, altitude=30.0)
    (tmp_path / "geo.yaml").write_text(yaml.safe_dump(geo), encoding="utf-8")
    return {False: PAPER, True: tmp_path / "geo.yaml"}


def simulate(site: Path, runs: int, plots: bool, *extra: str) -> tuple[int, str]:
    """Run ``simulate`` into ``out`` (relative: the test's working folder), noiseless."""
    args = ["simulate", str(site), "-o", "out", "--runs", str(runs), "--noise-scale", "0",
            "--min-success", "0", *([] if plots else ["--no-plots"]), *extra]
    res = CliRunner().invoke(main, args, env={"NO_COLOR": "1", "COLUMNS": "400"})
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    return res.exit_code, res.stdout


def listing(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def console_row(stdout: str, key: str) -> list[str]:
    """The comma-separated paths of one row of the console table (none when it is absent)."""
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip("│").split("│")]
        if len(cells) == 2 and cells[0] == key:
            return [v.strip() for v in cells[1].split(" (")[0].split(", ")]
    return []


def put_user_files(out: Path) -> dict[Path, bytes]:
    """User files in the output folder that no simulation writes; return their bytes."""
    (out / "sub").mkdir(parents=True)
    files = {out / "notes.txt": USER_BYTES, out / "trajectory.csv.bak": b"mine",
             out / "sub" / "runs.csv": b"also mine"}
    for path, data in files.items():
        path.write_bytes(data)
    return files


@pytest.mark.parametrize(("first", "second"), [
    ((1, True, True), (2, True, True)),    # trajectory.csv, timeseries.png are left over
    ((2, True, True), (1, False, True)),   # runs.csv, trajectory.png are left over
    ((1, True, True), (2, False, False)),  # all but path.csv left over, with the GeoJSON
])
def test_second_run_leaves_exactly_its_own_files(tmp_path, monkeypatch, sites, first, second):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    user = put_user_files(out)
    runs, plots, geo = first
    code, _ = simulate(sites[geo], runs, plots)
    assert code == 0
    assert listing(out) == expected(runs, plots, geo) | {"notes.txt", "trajectory.csv.bak", "sub"}
    runs, plots, geo = second
    code, stdout = simulate(sites[geo], runs, plots)
    assert code == 0
    assert listing(out) == expected(runs, plots, geo) | {"notes.txt", "trajectory.csv.bak", "sub"}
    for path, data in user.items():
        assert path.read_bytes() == data, path
    if runs > 1:  # the second run's table: one row per run
        assert len((out / "runs.csv").read_text().splitlines()) == 1 + runs
    left = ALL_OUTPUTS & (expected(*first) - expected(*second))
    assert {Path(p).name for p in console_row(stdout, "removed")} == left


def test_listing_is_every_file_written(tmp_path, monkeypatch, sites):
    """Console: the ``written`` row names exactly the files the folder then holds; a first
    run's files (on a geographic site, with figures) then a second one's."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    for runs in (1, 3):
        code, stdout = simulate(sites[True], runs, True)
        assert code == 0
        written = console_row(stdout, "written")
        assert len(written) == len(set(written))
        assert {Path(p) for p in written} == {Path("out") / n for n in listing(out)}
        assert all((tmp_path / p).is_file() for p in written)


@pytest.mark.parametrize("runs", [1, 2])
def test_json_lists_every_file_written(tmp_path, monkeypatch, sites, runs):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    put_user_files(out)
    simulate(sites[True], 3 - runs, False)  # leftovers of the other kind
    code, stdout = simulate(sites[True], runs, True, "--json")
    assert code == 0
    doc = json.loads(stdout)
    ours = listing(out) - {"notes.txt", "trajectory.csv.bak", "sub"}
    assert sorted(Path(p).name for p in doc["written"]) == sorted(ours)
    assert {Path(p).parent for p in doc["written"]} == {Path("out")}
    kinds = [doc["csv"], doc["path_csv"], doc["geojson"], *doc["plots"]]
    assert sorted(kinds) == sorted(doc["written"])
    assert {Path(p).name for p in doc["removed"]} == expected(3 - runs, False, True) - ours


def test_a_leftover_symlink_is_removed_as_a_link_and_other_kinds_stay(tmp_path, monkeypatch):
    """An earlier output reached through a symlink: the link goes, its target (outside the
    folder) keeps its bytes; a folder bearing an output's name is no output and stays."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    target = tmp_path / "kept.csv"
    target.write_bytes(USER_BYTES)
    (out / "runs.csv").symlink_to(target)
    (out / "timeseries.png").mkdir()
    (out / "timeseries.png" / "inside").write_bytes(b"x")
    code, stdout = simulate(PAPER, 1, False)
    assert code == 0
    assert listing(out) == {"trajectory.csv", "path.csv", "timeseries.png"}
    assert target.read_bytes() == USER_BYTES
    assert (out / "timeseries.png" / "inside").read_bytes() == b"x"
    assert console_row(stdout, "removed") == ["out/runs.csv"]


def test_a_failure_before_commit_leaves_the_folder_as_it_was(tmp_path):
    """Leftovers are removed together with the new files' renames, so a writer failing
    first removes nothing and leaves no temporary file."""
    from ltlplan import simulate as run
    from ltlplan.export.simulation import write_outputs

    out = tmp_path / "out"
    put_user_files(out)
    for name, data in (("runs.csv", b"old runs"), ("trajectory.png", b"old png")):
        (out / name).write_bytes(data)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    result = run(PAPER, noise_scale=0)

    def fail(path):
        raise RuntimeError("the figure could not be drawn")

    with pytest.raises(RuntimeError):
        write_outputs(result, out, [("timeseries.png", fail)])
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
