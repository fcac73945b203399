"""The physical world (SPEC 1 and 2): the lattice's cells and faces (``lattice``),
the sliding-cube move rules (``rules``), the occupancy of the world (``world``) and
the lattice authority that grants, denies and applies moves (``authority``).

May import: ``heap``, ``random_streams``. Never the runtime, transport, roles,
checks, runs, output or services: physics knows nothing of actors or algorithms.
"""
