"""Learning with Stable-Baselines3: training (``train``), per-scenario recipes (``recipes``), the
residual on a scripted law (``residual``), a v2 model on a v1 scenario (``v1_adapter``), the
SB3 glue (``algorithms``, ``sb3_policy``, ``sb3_scaling``), model files (``model_io``), run
folders (``run_files``, ``run_config``, ``checkpoints``), threads, learning records and curves.

May import ``uuv_env``, ``baselines.scripted`` and ``baselines.assignment``; never
``baselines.evaluation`` or ``baselines.experiments``.
"""
