"""Environments (MuJoCo / MJX). Knows nothing of networks."""
