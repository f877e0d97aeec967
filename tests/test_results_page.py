"""docs/results.md is generated from per-seed records (baselines/evaluation/results_page.py)."""

from __future__ import annotations

import json

import pytest

from baselines.evaluation.results_page import load_records, main, render_page


def _rec(policy, comm, errors, scenario="keep-v2", **extra):
    return {"scenario": scenario, "comm": comm, "policy": policy, "seeds": list(range(len(errors))),
            "formation_error_mean": errors, "formed": [1.0] * len(errors),
            "collisions": [0.0] * len(errors), **extra}


def test_a_submitted_row_joins_the_published_table(tmp_path):
    """Catches a generator that drops, duplicates or mis-averages a user's row."""
    pub = tmp_path / "published.json"
    pub.write_text(json.dumps([_rec("predictor", "2s", [0.3, 0.5]), _rec("pinning", "none", [0.1, 0.1])]))
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps([_rec("my-policy", "2s", [0.2, 0.2, 0.2])]))
    page = render_page(load_records([pub, mine]))
    assert "| my-policy | 2s | 0.200 ± 0.000 |" in page
    assert "| predictor | 2s | 0.400 ± 1.271 |" in page  # t(0.975, 1) = 12.706 x 0.1414 / 1.414
    assert page.count("| pinning |") == 1


def test_a_later_record_of_the_same_cell_replaces_the_earlier(tmp_path):
    """Catches a re-run cell listed twice."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps([_rec("predictor", "2s", [1.0, 1.0])]))
    b.write_text(json.dumps([_rec("predictor", "2s", [0.5, 0.5])]))
    assert "0.500" in render_page(load_records([a, b])) and "1.000" not in render_page(load_records([a, b]))


def test_reform_path_only_where_the_scenario_re_forms(tmp_path):
    """Catches a reform path column on a scenario that never re-forms."""
    recs = [_rec("p", "none", [0.1, 0.2], reform_path_length=[10.0, 12.0]),
            _rec("p", "none", [1.0, 2.0], scenario="reform-v2", reform_path_length=[10.0, 12.0])]
    page = render_page(recs)
    keep, reform = page.split("## reform-v2")
    assert "reform path" not in keep.split("## keep-v2")[1] and "reform path" in reform


def test_bad_records_name_the_file(tmp_path):
    """Catches a malformed submission failing with a bare KeyError."""
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"policy": "x"}]))
    with pytest.raises(ValueError, match="bad.json"):
        load_records([bad])


def test_the_command_writes_the_page(tmp_path):
    """Catches the command-line entry point not writing its output."""
    src = tmp_path / "r.json"
    src.write_text(json.dumps([_rec("predictor", "1s", [0.2, 0.3])]))
    out = tmp_path / "results.md"
    assert main([str(src), "--out", str(out)]) == 0
    assert "| predictor | 1s |" in out.read_text()
