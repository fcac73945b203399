"""The matrices the steering tests run over, in one place: each test file imports the ones it
uses (the ids name the cases as ``pytest -k`` takes them)."""

from __future__ import annotations

EXECUTION_MODELS = ("serial", "synchronous", "asynchronous")

# (model, drop): the three models with and without message loss 0.3.
DROPS = [(m, d) for m in EXECUTION_MODELS for d in (0.0, 0.3)]
DROP_IDS = [f"{m}-drop-{d}" if d else m for m, d in DROPS]

# (model, faults): the same as fault tables (``[faults]`` keys) ...
FAULTS = [(m, {"drop": d} if d else {}) for m, d in DROPS]
FAULT_IDS = DROP_IDS
# ... and two more: every fault at once, serial, and the controller's requests lost as well.
EVERY = {"drop": 0.3, "duplicate": 0.1, "delay_max": 3, "skip_turn": 0.2, "move_delay_max": 3}
MORE_FAULTS = [("serial", EVERY), ("asynchronous", {"drop": 0.3, "controller_drop": 0.5})]
MORE_FAULT_IDS = ["serial-every-fault", "asynchronous-drop-0.3-controller-drop-0.5"]

# (request, the new axis): facing +x with +z up, left is +y and right is -y.
LEFT_RIGHT = [("turn-left", "+y"), ("turn-right", "-y")]
