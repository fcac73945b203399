"""Runs: scenario files and their validation (``scenario``), the start layouts
(``builders``), one simulation wired together (``sim``), sweeps over sizes, seeds
and models (``sweep``) and the benchmarks (``bench``).

May import every part below it: physics, output, checks, transport, runtime,
roles. Never ``services`` (services build on runs) or ``cli``.
"""
