"""Start scenes: one per subtask (skill episodes) and one per evaluation case (facts file).

A start scene is a row of numbers (`StartSpec`), so a batch of mixed subtasks samples its
scenes with array indexing inside jit/vmap:
  drawer_lo, drawer_hi : drawer opening, fraction of 0.30 m, uniform
  door_lo, door_hi     : door angle, fraction of 120 deg, uniform
  cover_on_pad         : 0 cover on the drawer floor, 1 on the unpacking pad
  rack_mode            : 0 inside the cabinet, 1 on its pad, 2 pushed toward the conveyor
  push_lo, push_hi     : pushed distance, fraction of 0.30 m (rack_mode 2)
  vial_in_rack         : 0 in the drawer's holder, 1 in the rack's target hole
Subtask l's scene has subtasks 1..l-1 done (objects where they would be after them).
"""
from __future__ import annotations

import numpy as np

SPEC_FIELDS = ("drawer_lo", "drawer_hi", "door_lo", "door_hi", "cover_on_pad", "rack_mode",
               "push_lo", "push_hi", "vial_in_rack")

SUBTASK_STARTS = np.array([
    # drawer      door         cover rack push       vial
    [0.00, 0.25, 0.00, 0.10, 0, 0, 0.0, 0.0, 0],  # 1 Pull: drawer 0-25 % open (as case 7)
    [0.95, 1.00, 0.00, 0.10, 0, 0, 0.0, 0.0, 0],  # 2 Pick & Drop: cover on the open drawer
    [0.95, 1.00, 0.00, 0.10, 1, 0, 0.0, 0.0, 0],  # 3 Rotate Open: door 0-10 %
    [0.95, 1.00, 0.85, 1.00, 1, 0, 0.0, 0.0, 0],  # 4 Pick & Place: rack inside the cabinet
    [0.95, 1.00, 0.85, 1.00, 1, 1, 0.0, 0.0, 0],  # 5 Pick & Insert: rack on its pad
    [0.95, 1.00, 0.85, 1.00, 1, 1, 0.0, 0.0, 1],  # 6 Push: vial in the rack
    [0.95, 1.00, 0.85, 1.00, 1, 2, 0.95, 1.0, 1],  # 7 Button: rack at the conveyor end
], np.float32)

CASES = (1, 2, 3, 4, 5, 6, 7)
CASE_STARTS = np.array([
    [0.95, 1.00, 0.85, 1.00, 1, 2, 0.90, 1.0, 1],  # case 1 (7): rack+vial pushed 0.27-0.30 m
    SUBTASK_STARTS[5],  # case 2 (6-7): rack with vial on the cabinet top
    [0.90, 1.00, 0.90, 1.00, 1, 1, 0.0, 0.0, 0],  # case 3 (5-7): drawer, door 90-100 %, vial in drawer
    SUBTASK_STARTS[3],  # case 4 (4-7): rack inside the cabinet, door 85-100 %
    SUBTASK_STARTS[2],  # case 5 (3-7): door 0-10 %
    SUBTASK_STARTS[1],  # case 6 (2-7): cover still on the open drawer
    SUBTASK_STARTS[0],  # case 7 (1-7): drawer 0-25 %
], np.float32)


def case_needs(case: int) -> tuple:
  """Manipulations case c needs: the last c of 1..7."""
  return tuple(range(8 - case, 8))
