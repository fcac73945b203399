# The values of roles/orders.py's int constants, known when the roles are compiled
# (cimported as ``o`` beside the Python import of orders.py: ``o.FORWARD`` is then a C
# constant, not a lookup in the module's dict; any other ``o.`` name is orders.py's).
# They must be orders.py's values: tests/test_compiled.py checks every one of them.
# A constant not listed here is simply looked up in orders.py, as before.

cdef enum:
    # L-group statuses
    MIDDLE = 0
    ALT_FRONT = 1
    TRUE_FRONT = 2
    BACKEND = 3
    BACKEND_CLEAR = 4
    TURN_HOLD = 5
    # orders for free modules
    NONE = 0
    FORWARD = 1
    PUSH_ME = 2
    AHEAD = 3
    WAIT_PULL = 4
    FORWARD_PULL = 5
    GOTO = 6
    GOTO_ENTER = 7
    ENTER = 8
    HOLD = 9
    NOT_INTO = 8
    # L-child kinds
    LCHILD1 = 1
    LCHILD2 = 2
    LCHILD_TEMP = 3
    NOT_A_CHILD = 2
    # L-main flags
    HAS_ABOVE = 1
    HAS_BELOW = 2
    HAS_LEFT = 4
    HAS_RIGHT = 8
    DIS_UP = 16
    DIS_SIDE = 32
    ASM_BELOW = 64
    ASM_LEFT = 128
    ASM_TOLD = 256
    RECHECK = 512
    JUNCTION_G = 1024
    NEIGHBOURS = 15
    # message kinds
    MOVE_DIRECTION = 1
    PUSH_REQUEST = 2
    INIT_LMAIN = 3
    INIT_LCHILD = 4
    STOP_BEING_FRONTEND = 5
    BECOME_BACKEND = 7
    BECOME_FREE = 8
    READY_TO_DIS = 9
    DIS_READY = 10
    ASM_READY = 11
    REVERSE_DIRECTION = 12
    CHANGE_DIRECTION = 13
    ACK_REVERSE_DIRECTION = 14
    BACK_CLEAR = 19
    ACK_CHANGE_DIRECTION = 21
    BECOME_HEADLESS = 22
    JUNCTION = 23
    # turns, and the controller's face
    LEFT = 1
    RIGHT = -1
    CONTROLLER_FACE = 6
