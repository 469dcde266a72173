"""The learners: PPO and MADDPG (with TD3's fixes as options)."""
