"""Drivers that are not learners: pure pursuit and the stage-2 bots (they read a
:class:`~racing.race.view.RaceView`, never the race core).
"""
