"""The mjlab task ``Hero-EE-Tracking-G1``: PPO training of the tracking policy π_t on MuJoCo-Warp.

Registered with mjlab through the ``mjlab.tasks`` entry point when mjlab is installed (the optional
``.venv-mjlab`` environment); without mjlab only the framework-free modules (``layout``) are importable.
"""

from __future__ import annotations

import importlib.util

TASK_ID = "Hero-EE-Tracking-G1"


def register() -> None:
    """Register the task (and its play variant's config) with mjlab's registry, once."""
    from mjlab.tasks.registry import list_tasks, register_mjlab_task

    from hero.train.mjlab_task.env_cfg import hero_env_cfg
    from hero.train.mjlab_task.rl_cfg import hero_ppo_cfg
    from hero.train.mjlab_task.runner import HeroPpoRunner

    if TASK_ID in list_tasks():
        return
    register_mjlab_task(
        task_id=TASK_ID,
        env_cfg=hero_env_cfg(),
        play_env_cfg=hero_env_cfg(play=True),
        rl_cfg=hero_ppo_cfg(),
        runner_cls=HeroPpoRunner,
    )


if importlib.util.find_spec("mjlab") is not None:
    register()
