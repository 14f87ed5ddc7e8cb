"""Learning algorithms: GAE, rollout storage, the PPO loss and update (with teacher forcing)."""
