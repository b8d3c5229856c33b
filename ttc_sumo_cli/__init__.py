"""The ``ttc-sumo`` command: parses flags, calls :mod:`ttc_sumo` and :mod:`agents`, prints.

It sits above both packages (the environment package never imports the training one).
"""
