"""Copying and pickling a race env: rebuilt from its options, with its own physics.

Shared by :class:`~racing.envs.race_env.RaceEnv` and
:class:`~racing.envs.multicar_env.MultiCarRaceEnv`, which both keep their options
in ``spec_options`` and own one :class:`~racing.race.core.RaceCore`.
"""

from __future__ import annotations

from typing import Any

from racing.race.core import RaceCore


class RebuiltOnCopy:
    """Mixin: ``copy``, ``deepcopy`` and pickling rebuild the env from its options."""

    spec_options: Any
    render_mode: str | None
    core: RaceCore | None

    def __getstate__(self) -> dict[str, Any]:
        """What a pickle or copy keeps: the options, not the physics server.

        Each env owns one PyBullet client; a copy that shared its id would lose
        its physics the moment either env is collected. So a pickled or copied
        env is rebuilt from its options with a client of its own, and starts
        like a new env: call ``reset`` (the episode in progress is not carried
        over). That is what vector envs need (SB3's ``SubprocVecEnv``,
        SuperSuit's ``concat_vec_envs_v1`` and Gymnasium's ``AsyncVectorEnv``
        send envs to worker processes by pickling them).
        """
        return {"spec": self.spec_options, "render_mode": self.render_mode}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Build the env afresh from the pickled options."""
        self.__init__(render_mode=state["render_mode"], spec=state["spec"])  # type: ignore[misc]

    def close(self) -> None:
        """Release the physics client; safe to call twice."""
        if self.core is not None:
            self.core.close()
            self.core = None
