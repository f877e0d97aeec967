"""One-off experiment reports that produced figures in ``docs/`` and ``benchmarks/results/``: the
consensus gain tuning (``evaluate_consensus``), the information-structure study
(``evaluate_information``), the link-layer grid (``evaluate_link``) and its step-cost
measurement (``link_measure``). Their findings are written up in ``docs/experiments.md``.

May import every other part of ``baselines``; nothing imports them.
"""
