"""The ``ttc-sumo`` command: parses flags, calls :mod:`ttc_sumo` and :mod:`agents`, prints.

It sits above both packages (the environment package never imports the training one). One
module per command or group: :mod:`~ttc_sumo_cli.run` (``run``, ``eval``),
:mod:`~ttc_sumo_cli.train`, :mod:`~ttc_sumo_cli.experiment`, :mod:`~ttc_sumo_cli.replay`,
:mod:`~ttc_sumo_cli.tools` (``report``, ``netgen``, ``export``); :mod:`~ttc_sumo_cli.main`
assembles the parser from them and handles every error; :mod:`~ttc_sumo_cli.flags` makes the
options of config fields, :mod:`~ttc_sumo_cli.options` those of the env options,
:mod:`~ttc_sumo_cli.common` what the commands share. A command imports what it needs (SUMO,
torch) when it runs.
"""
