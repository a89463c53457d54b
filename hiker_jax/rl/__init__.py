"""Learning only: PPO, GAE, GAIL, behaviour cloning, normalisation, the jitted training step."""
