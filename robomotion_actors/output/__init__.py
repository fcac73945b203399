"""What a run leaves behind: the JSON Lines trace (``trace``: writer and record
reader), pictures and the 3D replay page (``render``), and atomic writes of
result files (``files``).

May import: ``physics.lattice`` (cell packing). Never the runtime, roles, checks,
runs or services.
"""
