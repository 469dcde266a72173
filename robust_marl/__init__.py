"""Multi-agent RL learners that are robust to reward uncertainty, and small-game solvers.

Layered like ``racing``: ``robust_marl.common`` (networks, buffers, the training loop,
wrappers, toy envs) < ``robust_marl.algos`` (PPO, MADDPG) < ``robust_marl.robust``
(weight sets, nature agents, the robust learner); ``robust_marl.games`` solves small
(robust) games exactly. It works on any Gymnasium or PettingZoo env and never imports
``racing``.
"""
