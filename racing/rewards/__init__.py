"""DeepRacer's reward interface: the ``params`` dict, the named reward terms, the
built-in reward functions and user reward files.
"""
