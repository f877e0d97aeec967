"""The documentation's code runs and its links hold: README.md, docs/environment.md (rendering),
docs/custom_scenario.md (a scenario written and registered step by step), the README's figure
script, and the README's shape (its two set-up commands first, what CI runs, a few screens)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uuv_env import list_scenarios, make_env
from uuv_env.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])

#: Pages linked before they are written (by their own change); a link to one is checked once it exists.
PENDING = {"docs/own_policy.md"}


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


def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    """Catches a README example that no longer runs (a renamed function, key or info field)."""
    monkeypatch.chdir(tmp_path)
    namespace = run_blocks(ROOT / "README.md")
    assert not namespace["env"].agents  # the episode ran to its end
    assert len(capsys.readouterr().out.split()) == 3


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
    assert {"line-to-column-v1", "keep-slow-v1"} <= set(list_scenarios())
    assert make_env("keep-slow-v1").core.scenario.reference.speed == 0.8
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
    assert not {"line-to-column-v1", "keep-slow-v1"} & set(list_scenarios())


def test_readme_figure_script_renders_a_png(tmp_path):
    """Catches the README's figure script failing (it is re-run when the default scenario
    changes) or writing another size than asked."""
    from matplotlib.image import imread

    out = tmp_path / "figure.png"
    subprocess.run([sys.executable, str(ROOT / "docs" / "figures" / "make_readme_figure.py"),
                    "--max-cycles", "20", "--size", "400x200", "--out", str(out)],
                   check=True, cwd=tmp_path, capture_output=True, timeout=300)
    assert imread(out).shape[:2] == (200, 400)
    assert (ROOT / "docs" / "figures" / "readme_formation.png").is_file()


def _bash_blocks(text: str) -> list[str]:
    return re.findall(r"^```bash\n(.*?)^```", text, re.S | re.M)


def test_readme_starts_with_the_two_setup_commands_and_fits_a_few_screens():
    """Catches the README growing back into a report, its picture or its set-up commands
    moving down, and the test command drifting from what CI (.ci/run) installs and runs."""
    text = (ROOT / "README.md").read_text()
    lines = text.splitlines()
    assert len(lines) <= 200, len(lines)
    assert lines[2].startswith("![") and "docs/figures/" in lines[2]
    first, second = (b.strip() for b in _bash_blocks(text)[:2])
    setup = 'python3 -m venv .venv && . .venv/bin/activate && pip install torch==2.13.0 && pip install -e '
    assert first == setup + '".[rl,dev]" && uuv-env evaluate'
    assert second == setup + '".[rl,dev,torchrl,fast]" && python -m pytest -q'
    assert lines.index(second) < 40  # both on the first screen
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install --quiet torch==2.13.0" in ci
    assert 'pip install --quiet -e ".[rl,dev,torchrl,fast]"' in ci and "python -m pytest -q" in ci


def _links(path: Path) -> list[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)
    return re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_links_of_the_docs_resolve(path):
    """Catches a link to a file that moved or never existed (the README's reports moved to
    docs/; links inside docs/ are relative to it)."""
    bad = []
    for link in _links(path):
        if re.match(r"[a-z]+://", link):
            continue
        target = (path.parent / link).resolve()
        rel = target.relative_to(ROOT).as_posix() if target.is_relative_to(ROOT) else str(target)
        if not target.exists() and rel not in PENDING:
            bad.append(link)
    assert not bad, bad


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_docs_cite_no_temporary_or_outside_paths(path):
    """Catches documentation that cites a temporary folder, a path outside the repository or an
    issue number instead of a file of the repository or a paper."""
    text = path.read_text()
    for pattern in (r"/tmp/", r"\.\./shared", r"(?<![\w/])shared/", r"(?<![\w&])#\d+\b"):
        assert not re.search(pattern, text), (path.name, pattern)
