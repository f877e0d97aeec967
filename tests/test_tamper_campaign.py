"""The tampered-folder campaign (``benchmarks/tamper_campaign.py``, its cases in
``benchmarks/tamper_cases.py``) still runs and ends every case of a class cleanly."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")


def test_every_class_has_cases_and_the_sac_class_ends_clean(capsys):
    """Catches the campaign losing its cases (a broken split of cases and runner) or a tampered
    SAC folder that the loader no longer refuses with a clean error naming the file."""
    from benchmarks.tamper_campaign import main
    from benchmarks.tamper_cases import CASES

    classes = {c[0] for c in CASES}
    assert {"model_json", "sizes", "tensor_refs", "weights", "vecnormalize", "config_json", "folder",
            "sac"} <= classes and len(CASES) >= 80
    out = main(["--only", "sac"])
    assert out["cases"] == sum(c[0] == "sac" for c in CASES) > 0
    assert out["total"] == {"clean": out["cases"]}, out["rows"]
