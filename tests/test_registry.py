"""The one registry style (uuv_env/registry.py) and its users."""

from __future__ import annotations

import pytest

from uuv_env.registry import Registry


def test_register_get_list_and_errors():
    """Catches a registry that accepts duplicates silently, or an unknown-name error without
    the registered names and the near miss."""
    reg: Registry[int] = Registry("widget")
    reg.register("alpha", 1)
    reg.register("beta", 2)
    assert reg.get("alpha") == 1 and reg["beta"] == 2 and reg.list() == ["alpha", "beta"]
    assert "alpha" in reg and len(reg) == 2 and sorted(reg) == ["alpha", "beta"]
    with pytest.raises(ValueError, match="already registered"):
        reg.register("alpha", 3)
    reg.register("alpha", 3, replace=True)
    assert reg.get("alpha") == 3
    with pytest.raises(ValueError, match=r"unknown widget 'alpah' \(did you mean 'alpha'\?\); "
                                         r"registered: alpha, beta"):
        reg.get("alpah")
    with pytest.raises(ValueError, match="non-empty"):
        reg.register("", 0)


def test_name_validator_runs_on_register():
    """Catches a registry that skips its name check."""
    def versioned(name: str) -> None:
        if "-v" not in name:
            raise ValueError(f"{name!r}: expected '<name>-v<N>'")

    reg: Registry[int] = Registry("scenario", check_name=versioned)
    reg.register("a-v0", 1)
    with pytest.raises(ValueError, match="expected"):
        reg.register("a", 1)


def test_planners_solvers_and_policies_share_the_style():
    """Catches a registry of the project that does not say 'unknown <kind> ...; registered:'."""
    import baselines.assignment as A
    from baselines.scripted.registry import POLICIES, make_policy
    from uuv_env import EnvConfig
    from uuv_env.planning import make_planner

    for call, kind in ((lambda: make_planner("nope"), "planner"),
                       (lambda: A.solve("nope", None, None), "assignment solver"),
                       (lambda: make_policy("nope", EnvConfig()), "policy")):
        with pytest.raises(ValueError, match=f"unknown {kind} 'nope'.*registered: "):
            call()
    assert {"consensus", "random"} <= set(POLICIES.list())
    assert {"exact", "iaco", "pso"} <= set(A.SOLVERS.list())
