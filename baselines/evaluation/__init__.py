"""Evaluation of any policy on identical episodes: the grid runner (``evaluate``), a trained run
against the scripted baseline (``compare``), tables, confidence intervals and plots (``plots``).

May import ``uuv_env``, ``baselines.scripted``, ``baselines.learning`` and
``baselines.assignment``; never ``baselines.experiments``.
"""
