"""What every learner shares: networks, replay buffers, checkpoints, the training loop,
vector envs and wrappers, toy envs for tests.
"""
