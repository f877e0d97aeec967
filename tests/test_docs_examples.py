"""The documentation's code runs: docs/environment.md (rendering) and docs/custom_scenario.md (a
scenario written and registered step by step)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from uuv_env import list_scenarios, make_env
from uuv_env.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a markdown file, in order."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), re.S | re.M)


def run_blocks(path: Path) -> dict:
    """Run every python block of ``path`` in order in one namespace (as a reader pastes them)
    and return the namespace."""
    namespace: dict = {"__name__": f"docs:{path.name}"}
    blocks = python_blocks(path)
    assert blocks, f"{path.name} has no python block"
    for k, block in enumerate(blocks):
        exec(compile(block, f"{path.name}, python block {k + 1}", "exec"), namespace)
    return namespace


@pytest.fixture
def scratch_registry(monkeypatch):
    """A copy of the scenario registry for the test, restored after it (a scenario registered
    by a guide must not leak into the tests parametrised over every scenario)."""
    monkeypatch.setattr(SCENARIOS, "_entries", dict(SCENARIOS._entries))
    yield SCENARIOS


def test_rendering_example_gives_frames(tmp_path, monkeypatch):
    """Catches the documented rgb_array rendering returning nothing, the wrong shape or a blank
    frame, and the example's PNG not written."""
    monkeypatch.chdir(tmp_path)
    frames = run_blocks(ROOT / "docs" / "environment.md")["frames"]
    assert len(frames) == 5
    for frame in frames:
        assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
        assert np.any(frame != frame[0, 0], axis=-1).mean() > 0.01  # more than the background
    assert not np.array_equal(frames[0], frames[-1])  # the vehicles moved
    assert (tmp_path / "keep-v1.png").stat().st_size > 1000


@pytest.mark.parametrize("scenario", ["keep-v1", "obstacle-v1"])
def test_rgb_array_render_of_the_env(scenario):
    """Catches env.render() in rgb_array mode failing or ignoring render_size, before and after
    the episode's end, and a frame before reset()."""
    env = make_env(scenario, render_mode="rgb_array", render_size=200, max_cycles=3)
    assert env.render() is None  # nothing to draw before reset()
    env.reset(seed=1)
    first = env.render()
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    last = env.render()
    env.close()
    for frame in (first, last):
        assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8


def test_custom_scenario_guide_runs(tmp_path, monkeypatch, scratch_registry, capsys):
    """Catches a scenario guide whose steps fail (write, register, use, evaluate, render) or
    whose numbers are no longer what the code gives."""
    monkeypatch.chdir(tmp_path)
    namespace = run_blocks(ROOT / "docs" / "custom_scenario.md")
    assert "line-to-column-v1" in list_scenarios()
    out = capsys.readouterr().out
    assert "6 (106,)" in out and "(640, 640, 3) uint8" in out
    rows = {r["policy"]: r for r in namespace["result"].rows}
    assert set(rows) == {"consensus", "pinning"}
    text = (ROOT / "docs" / "custom_scenario.md").read_text()
    for policy, words in (("consensus", "consensus about"), ("pinning", "pinning about")):
        said = float(re.search(words + r" (\d+) s", text).group(1))
        assert abs(rows[policy]["reform_time_mean"] - said) < 2.5, (policy, rows[policy]["reform_time_mean"])
    assert (tmp_path / "line-to-column.png").is_file()


def test_custom_scenario_guide_leaves_the_registry_alone():
    """Catches the guide's scenario leaking out of its test into the registry."""
    assert "line-to-column-v1" not in list_scenarios()
