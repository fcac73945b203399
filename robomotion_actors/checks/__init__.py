"""The checks (SPEC 3 and 8): invariant monitors (connectivity, stability,
conservation) over a world's occupancy, and the independent replay of a trace
(``replay``) with its own copy of the move rules.

May import: the lattice's cell packing from ``physics.lattice`` and the trace
records from ``output``. Never roles, runtime, transport or runs, and never the
authority's rules: a check shares no code with what it checks.
"""
