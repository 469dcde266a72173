"""The race: :class:`~racing.race.core.RaceCore` steps every car, tracks laps and
events, builds params and reward terms; :class:`~racing.race.view.RaceView` is the
read-only face it shows drivers, renderers and wrappers.
"""
