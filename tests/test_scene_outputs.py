"""`mag evaluate --scene ... --out` writes the format its suffix names, as the single-arm --out does."""

from __future__ import annotations

import csv
import json

import pytest
from conftest import ROOT, run_cli

SCENE = str(ROOT / "scenes" / "one_3r_bar.yaml")


@pytest.fixture(scope="module")
def csv_rows(tmp_path_factory) -> list[dict[str, str]]:
    out = tmp_path_factory.mktemp("scene") / "pairs.csv"
    result = run_cli("evaluate", "--scene", SCENE, "--out", str(out), "--quiet", "--top", "1")
    assert result.exit_code == 0, result.output
    with out.open(newline="") as fh:
        return list(csv.DictReader(fh))


def same(value: object, text: str) -> bool:
    """A JSON/Parquet value against the CSV's text of it."""
    if isinstance(value, bool):
        return text == ("true" if value else "false")
    if isinstance(value, float):
        return (text == "" and value != value) or (text != "" and abs(value - float(text)) <= 1e-12)
    return value == text or (value is None and text == "")


def test_scene_json_out_is_json(tmp_path, csv_rows):
    """--out pairs.json holds the scene, arms and one object per tuple with the CSV's columns and values."""
    out = tmp_path / "pairs.json"
    result = run_cli("evaluate", "--scene", SCENE, "--out", str(out), "--quiet", "--top", "1")
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert (doc["scene"], doc["arms"], doc["load_sharing"]) == ("one_3r_bar", ["arm"], "equal")
    assert doc["columns"] == list(csv_rows[0])
    assert len(doc["rows"]) == len(csv_rows)
    for got, want in zip(doc["rows"], csv_rows, strict=True):
        assert all(same(got[c], want[c]) for c in want), (got, want)


def test_scene_parquet_out_is_parquet(tmp_path, csv_rows):
    """--out pairs.parquet is a Parquet table with the CSV's columns and values."""
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "pairs.parquet"
    result = run_cli("evaluate", "--scene", SCENE, "--out", str(out), "--quiet", "--top", "1")
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:4] == b"PAR1"
    table = pq.read_table(out)
    assert table.column_names == list(csv_rows[0])
    for got, want in zip(table.to_pylist(), csv_rows, strict=True):
        assert all(same(got[c], want[c]) for c in want), (got, want)


@pytest.mark.parametrize("option", [["--environment", "tasks/spatial_line.yaml"], ["--approach", "0.1"],
                                    ["--rank-by", "yoshikawa"]])
def test_single_arm_options_are_refused_with_a_scene(option):
    """Options a scene run would ignore (environment, approach, ranking by a measure) are refused
    (--no-collisions applies to a scene: tests/test_cli_conventions.py)."""
    result = run_cli("evaluate", "--scene", "scenes/two_3r_bar.yaml", *option)
    assert result.exit_code == 2 and option[0] in result.output and "Traceback" not in result.output
