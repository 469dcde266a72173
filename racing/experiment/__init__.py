"""The ``race`` command and what it runs: presets and their schema, the learner
registry, training runs, evaluation.
"""
