"""The learners' own error type: a bad configuration or checkpoint, said in one line.

It subclasses ``ValueError`` so callers that catch the built-in type keep working;
front ends (the ``race`` command) print it as one line and let everything else
keep its traceback.
"""


class ConfigError(ValueError):
    """A bad hyper-parameter, space, weight set or checkpoint; the message is one line."""
