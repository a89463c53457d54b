"""Evaluation CLI: `python evaluate.py --noise 2.0`.

NOT YET THERE: the planner, shipped checkpoints and the evaluation table are issue 6. This
file exits with an error until it lands, rather than printing invented numbers.
"""
import sys

if __name__ == "__main__":
    sys.exit("evaluate.py: evaluation is not implemented yet (issue 6).")
