"""robomotion: a simulator of the Robomotion locomotion algorithm (Slee and Reif).

The parts, from the bottom floor up (each may import only the floors below it;
``tests/test_layout.py`` checks this from the imports themselves):

- ``heap``, ``random_streams``: small shared helpers (garbage-collector settings,
  seeded random streams); they import nothing of the package.
- ``physics/``: the lattice, the move rules, the world and the lattice authority.
- ``output/``: writing and reading trace files, rendering them, atomic files.
- ``checks/``: the invariant monitors and the independent replay of traces.
- ``transport/``, ``runtime/``: how envelopes travel (and the fault policy), and the
  actor runtime in its execution models.
- ``roles/``: the algorithm, seen by each module only through its context.
- ``runs/``: scenarios, layouts, simulations, sweeps and benchmarks.
- ``services/``: the processes of a multi-host run over Eclipse Zenoh.

``protocols/`` (envelopes, codec, question-reply layer) sits beside this package,
below everything here; ``cli/`` sits above it, and nothing here imports it.
"""
