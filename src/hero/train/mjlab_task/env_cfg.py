"""The HERO end-effector tracking task on mjlab: scene, observations, actions, commands, rewards, events,
terminations and curriculum, and the PPO configuration (paper §3.1 and appendix; the authors'
``hero_isaacsim/config_values/`` and ``agents/ppo_dual``).

Reward terms are named ``upper_*`` or ``lower_*``: the prefix is the reward group, one critic per group.
"""

from __future__ import annotations

from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.envs.mdp import dr
from mjlab.managers.curriculum_manager import CurriculumTermCfg
from mjlab.managers.event_manager import EventTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.scene_entity_config import SceneEntityCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.scene import SceneCfg
from mjlab.sensor import ContactMatch, ContactSensorCfg
from mjlab.sim import MujocoCfg, SimulationCfg
from mjlab.terrains import TerrainEntityCfg
from mjlab.viewer import ViewerConfig

from hero.robot import g1
from hero.robot.g1 import Hand
from hero.train.mjlab_task import events, layout
from hero.train.mjlab_task import observations as obs
from hero.train.mjlab_task import rewards as rw
from hero.train.mjlab_task.actions import ResidualArmActionCfg
from hero.train.mjlab_task.commands import HeroCommandCfg
from hero.train.mjlab_task.robot_cfg import hero_g1_entity_cfg

REWARD_GROUPS = ("upper", "lower")  # the order of the critics' outputs
# The terms under the penalty curriculum (PENALTY_CURRICULUM_NAMES in hero_isaacsim/config_values/reward.py).
CURRICULUM_TERMS = (
    "upper_torques",
    "upper_dof_vel",
    "upper_dof_acc",
    "upper_action_rate",
    "upper_dof_pos_limits",
    "upper_dof_vel_limits",
    "upper_torque_limits",
    "lower_torques",
    "lower_dof_vel",
    "lower_dof_acc",
    "lower_action_rate",
    "lower_dof_pos_limits",
)
PHYSICS_DT = 0.002  # config_values/experiment.py: 500 Hz physics
DECIMATION = 10  # … with decimation 10: 50 Hz policy
EPISODE_SECONDS = 10.0  # config_values/experiment.py: 10 s episodes
_FOOT_GEOMS = tuple(f"{h.value}_foot_box" for h in Hand)
_LEG_BODIES = tuple(f"{h.value}_{link}_link" for h in Hand for link in ("hip_pitch", "hip_roll", "hip_yaw", "knee"))
_PALM_BODIES = tuple(g1.WRIST_YAW_BODY[h] for h in Hand)


def reward_group(term_name: str) -> str:
    """The reward group a term belongs to (its name's prefix)."""
    group = term_name.split("_", 1)[0]
    if group not in REWARD_GROUPS:
        raise ValueError(f"reward term {term_name!r} must start with one of {REWARD_GROUPS}")
    return group


def _actor_terms(history: int) -> dict[str, ObservationTermCfg]:
    return {
        t.name: ObservationTermCfg(
            func=getattr(obs, t.name),
            scale=None if t.scale == 1.0 else t.scale,
            clip=(-layout.OBS_CLIP, layout.OBS_CLIP),
            history_length=history,
        )
        for t in layout.ACTOR_TERMS
    }


def _observations() -> dict[str, ObservationGroupCfg]:
    critic = _actor_terms(0)  # config_values/observation.py: the critic sees the actor terms without history …
    critic.update(
        {  # … plus privileged state
            "critic_base_lin_vel": ObservationTermCfg(func=obs.critic_base_lin_vel, scale=2.0),
            "critic_base_quat": ObservationTermCfg(func=obs.critic_base_quat),
            "critic_body_pos": ObservationTermCfg(func=obs.critic_body_pos),
            "critic_body_rot6d": ObservationTermCfg(func=obs.critic_body_rot6d),
        }
    )
    return {
        "actor": ObservationGroupCfg(
            terms=_actor_terms(layout.HISTORY), concatenate_terms=True, enable_corruption=False
        ),  # no noise by default (config_values/observation.py)
        "critic": ObservationGroupCfg(terms=critic, concatenate_terms=True, enable_corruption=False),
    }


def _r(func, weight: float, **params) -> RewardTermCfg:
    return RewardTermCfg(func=func, weight=weight, params=params)


def _rewards() -> dict[str, RewardTermCfg]:
    # Paper appendix reward table; σ, soft limits, splits and the extra authors' terms from
    # hero_isaacsim/config_values/reward.py.
    terms = {
        # upper group: tracking
        "upper_tracking_upper_body_dofs": _r(rw.tracking_upper_body_dofs, 4.0, sigma=0.1),
        "upper_tracking_ee_pos": _r(rw.tracking_ee_pos, 2.0, sigma=0.05),
        "upper_tracking_ee_rot": _r(rw.tracking_ee_rot, 2.0, sigma=0.10),
        "upper_ee_lin_acc": _r(rw.ee_velocity_change, -0.2, kind="linear"),
        "upper_ee_ang_acc": _r(rw.ee_velocity_change, -0.02, kind="angular"),
        # lower group: locomotion commands and height
        "lower_track_lin_vel_x": _r(rw.track_lin_vel_x, 2.0, sigma=0.25),
        "lower_track_lin_vel_y": _r(rw.track_lin_vel_y, 1.5, sigma=0.25),
        "lower_track_ang_vel": _r(rw.track_ang_vel_z, 4.0, sigma=0.25),
        "lower_base_height_stance": _r(rw.base_height_exp, 4.0, sigma=0.05, walking=False),
        "lower_base_height_walk": _r(rw.base_height_exp, 1.0, sigma=0.05, walking=True),
        "lower_waist_stance": _r(rw.track_waist, 3.0, sigma=0.05, walking=False),
        "lower_waist_walk": _r(rw.track_waist, 0.5, sigma=0.05, walking=True),
        # lower group: orientation and balance
        "lower_lin_vel_z": _r(rw.lin_vel_z_l2, -2.0),
        "lower_ang_vel_xy": _r(rw.ang_vel_xy_l2, -0.05),
        "lower_orientation": _r(rw.base_orientation, -1.5),
        "lower_torso_orientation": _r(rw.torso_orientation, -1.0),
        "lower_torso_ang_vel_xy": _r(rw.torso_ang_vel_xy_l2, -1.0),
        "lower_base_height_l2": _r(rw.base_height_l2, -10.0, stance_factor=5.0),
        "lower_hip_pos": _r(rw.hip_pos_l2, -2.5),
        "lower_ankle_roll": _r(rw.ankle_roll_abs, -2.0),
        "lower_negative_knee": _r(rw.negative_knee, -1.0, knee_min=0.2),
        "lower_stance_symmetry": _r(rw.stance_symmetry, -0.5),
        # lower group: feet
        "lower_feet_contact": _r(rw.feet_contact, -4.0),
        "lower_feet_orientation": _r(rw.feet_orientation, -2.0),
        "lower_feet_too_close": _r(rw.feet_too_close, -10.0, min_distance=0.17),
        "lower_contact_no_vel": _r(rw.contact_no_vel, -0.2, stance_factor=10.0),
        "lower_feet_air_time": _r(rw.feet_air_time, 4.0, threshold=0.5, command_threshold=0.1),
        "lower_termination": _r(rw.is_terminated, -250.0),
    }
    for group in REWARD_GROUPS:  # regularisation and limits, once per joint group
        terms.update(
            {
                f"{group}_torques": _r(rw.joint_torques_l2, -1e-5, group=group),
                f"{group}_dof_vel": _r(rw.joint_vel_l2, -1e-3, group=group),
                f"{group}_dof_acc": _r(rw.joint_acc_l2, -2.5e-7, group=group),
                f"{group}_action_rate": _r(rw.action_rate_l2, -0.1, group=group),
                f"{group}_dof_pos_limits": _r(rw.joint_pos_limits, -5.0, group=group),
            }
        )
    terms["upper_dof_vel_limits"] = _r(rw.joint_vel_limits, -5.0, group="upper", soft=0.95)
    terms["upper_torque_limits"] = _r(rw.torque_limits, -0.1, group="upper", soft=0.95)
    for name in terms:
        reward_group(name)
    return terms


def _events() -> dict[str, EventTermCfg]:
    # the authors' hero_isaacsim/config_values/randomization.py and config_values/command.py
    robot = SceneEntityCfg("robot")
    return {
        "reset_base": EventTermCfg(
            func=envs_mdp.reset_root_state_uniform,
            mode="reset",
            params={
                # root position ±(0.05, 0.05) m; z only upwards (a lower start would sink the feet into the floor)
                "pose_range": {
                    "x": (-0.05, 0.05),
                    "y": (-0.05, 0.05),
                    "z": (0.0, 0.01),
                    "roll": (-0.1, 0.1),
                    "pitch": (-0.1, 0.1),
                    "yaw": (-0.2, 0.2),
                },
                "velocity_range": {
                    "x": (-0.5, 0.5),
                    "y": (-0.5, 0.5),
                    "z": (-0.2, 0.2),
                    "roll": (-0.52, 0.52),
                    "pitch": (-0.52, 0.52),
                    "yaw": (-0.78, 0.78),
                },
            },
        ),
        "reset_joints": EventTermCfg(
            func=envs_mdp.reset_joints_by_offset,
            mode="reset",
            params={
                "position_range": (-0.1, 0.1),
                "velocity_range": (0.0, 0.0),
                "asset_cfg": SceneEntityCfg("robot", joint_names=(".*",)),
            },
        ),
        "push": EventTermCfg(
            func=envs_mdp.push_by_setting_velocity,
            mode="interval",
            interval_range_s=(1.0, 3.0),
            params={
                "velocity_range": {
                    "x": (-0.5, 0.5),
                    "y": (-0.5, 0.5),
                    "z": (-0.2, 0.2),
                    "roll": (-0.52, 0.52),
                    "pitch": (-0.52, 0.52),
                    "yaw": (-0.78, 0.78),
                }
            },
        ),
        "pd_gains": EventTermCfg(
            func=dr.pd_gains,
            mode="reset",
            params={"kp_range": (0.9, 1.1), "kd_range": (0.9, 1.1), "asset_cfg": robot, "operation": "scale"},
        ),
        "foot_friction": EventTermCfg(
            func=dr.geom_friction,
            mode="startup",
            params={
                "asset_cfg": SceneEntityCfg("robot", geom_names=_FOOT_GEOMS),
                "operation": "abs",
                "ranges": (0.25, 1.25),
                "shared_random": True,
            },
        ),
        "base_com": EventTermCfg(
            func=dr.body_com_offset,
            mode="startup",
            params={
                "asset_cfg": SceneEntityCfg("robot", body_names=(g1.PELVIS_BODY,)),
                "operation": "add",
                "ranges": {0: (-0.025, 0.025), 1: (-0.05, 0.05), 2: (-0.05, 0.05)},
            },
        ),
        "encoder_bias": EventTermCfg(
            func=dr.encoder_bias, mode="startup", params={"asset_cfg": robot, "bias_range": (-0.01, 0.01)}
        ),
        "leg_mass": EventTermCfg(
            func=events.scaled_added_mass,
            mode="startup",
            params={"bodies": _LEG_BODIES, "scale_range": (0.9, 1.2), "add_range": (0.0, 0.0)},
        ),
        "base_mass": EventTermCfg(
            func=events.scaled_added_mass,
            mode="startup",
            params={"bodies": (g1.PELVIS_BODY,), "scale_range": (0.9, 1.2), "add_range": (-1.0, 3.0)},
        ),
        # paper appendix "Sim2Real Domain Randomization": the end-effector mass is essential
        "palm_mass": EventTermCfg(
            func=events.scaled_added_mass,
            mode="startup",
            params={"bodies": _PALM_BODIES, "scale_range": (0.5, 3.0), "add_range": (0.0, 1.5)},
        ),
    }


def _bad_gravity(env, limit: float):
    """Terminate when |g_x| or |g_y| of the pelvis exceeds ``limit`` (``config_values/termination.py``)."""
    g = env.scene["robot"].data.projected_gravity_b
    return (g[:, :2].abs() > limit).any(dim=-1)


def hero_env_cfg(play: bool = False, library_file: str = "runs/ppo/references.npz") -> ManagerBasedRlEnvCfg:
    """The training configuration (with ``play``: unending episodes, no pushes, no curriculum)."""
    feet = ContactSensorCfg(
        name=rw.FEET_SENSOR,
        primary=ContactMatch(mode="subtree", pattern=r"^(left_ankle_roll_link|right_ankle_roll_link)$", entity="robot"),
        secondary=ContactMatch(mode="body", pattern="terrain"),
        fields=("found", "force"),
        reduce="netforce",
        num_slots=1,
        track_air_time=True,
    )
    cfg = ManagerBasedRlEnvCfg(
        scene=SceneCfg(
            terrain=TerrainEntityCfg(terrain_type="plane"),
            entities={"robot": hero_g1_entity_cfg()},
            sensors=(feet,),
            num_envs=1,
            extent=2.0,
        ),
        observations=_observations(),
        actions={
            "joint_pos": ResidualArmActionCfg(
                entity_name="robot",
                actuator_names=(".*",),
                scale={f"^{n}$": float(s) for n, s in zip(g1.BODY_JOINTS, layout.action_scale())},
                use_default_offset=True,
            )
        },
        commands={obs.COMMAND_NAME: HeroCommandCfg(library_file=library_file)},
        events=_events(),
        rewards=_rewards(),
        terminations={
            "time_out": TerminationTermCfg(func=envs_mdp.time_out, time_out=True),
            "bad_gravity": TerminationTermCfg(func=_bad_gravity, params={"limit": 0.8}),
            "pelvis_low": TerminationTermCfg(func=envs_mdp.root_height_below_minimum, params={"minimum_height": 0.25}),
        },
        curriculum={
            "penalty_scale": CurriculumTermCfg(
                func=events.penalty_curriculum,
                params={
                    # config_values/curriculum.py: start 0.1, range [0, 1], ×(1 ∓ 1e−5) under 40 / over 210 steps
                    "terms": CURRICULUM_TERMS,
                    "initial": 0.1,
                    "rate": 1e-5,
                    "short_steps": 40,
                    "long_steps": 210,
                    "low": 0.0,
                    "high": 1.0,
                },
            )
        },
        sim=SimulationCfg(njmax=300, mujoco=MujocoCfg(timestep=PHYSICS_DT, iterations=10, ls_iterations=20)),
        decimation=DECIMATION,
        episode_length_s=EPISODE_SECONDS,
        viewer=ViewerConfig(
            origin_type=ViewerConfig.OriginType.ASSET_BODY,
            entity_name="robot",
            body_name=g1.TORSO_BODY,
            distance=3.0,
            elevation=-5.0,
            azimuth=90.0,
        ),
    )
    if play:
        cfg.episode_length_s = 1e9
        cfg.events.pop("push")
        cfg.curriculum = {}
    return cfg


__all__ = ["REWARD_GROUPS", "hero_env_cfg", "reward_group"]
