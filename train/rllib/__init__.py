"""Multi-agent PPO on Ray RLlib (the ``rllib`` extra)."""
