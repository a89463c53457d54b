"""Training CLI: `python train.py --config skill1`.

NOT YET THERE: the PPO + GAIL + BC training loop is issue 5. This file exits with an error
until it lands, rather than pretending to train.
"""
import sys

if __name__ == "__main__":
    sys.exit("train.py: training is not implemented yet (issue 5).")
