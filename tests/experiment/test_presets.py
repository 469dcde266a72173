"""Presets: every shipped preset validates; every bad preset gets one clear line."""

from __future__ import annotations

from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import (
    PresetError,
    dump_toml,
    load_preset,
    parse_override,
    preset_names,
)

SHIPPED = [
    "demo",
    "stage1_object_avoidance",
    "stage2_fixed_opponent",
    "stage3_multicar_maddpg",
    "stage3_multicar_robust",
    "stage3_multicar_mappo",
    "stage2_camera",
    "stage3_camera",
    "stage3_camera_matd3",
    "stage3_camera_mappo",
    "stage3_robust_camera",
    "stage3_robust_camera_matd3",
]


def test_the_shipped_presets_are_there() -> None:
    assert set(SHIPPED) <= set(preset_names())


@pytest.mark.parametrize("name", SHIPPED)
def test_each_preset_loads_and_round_trips_through_toml(name: str, tmp_path: Path) -> None:
    config = load_preset(name)
    assert config["name"] == name
    assert config["learner"]["name"] in ("ppo", "maddpg", "robust_maddpg", "mappo")
    assert config["train"]["total_steps"] > 0
    path = tmp_path / "resolved.toml"
    path.write_text(dump_toml(config))
    assert load_preset(path) == config


def test_overrides_and_seed_apply() -> None:
    config = load_preset(
        "demo",
        [
            "env.track=reinvent2018",
            "learner.lr=1e-4",
            "learner.hidden=[32, 32]",
            "train.total_steps=7",
        ],
        seed=5,
    )
    assert config["env"]["track"] == "reinvent2018"
    assert config["learner"]["lr"] == 1e-4
    assert config["learner"]["hidden"] == [32, 32]
    assert config["train"]["total_steps"] == 7
    assert config["seed"] == 5


def test_parse_override_reads_toml_values_and_falls_back_to_strings() -> None:
    assert parse_override("a.b=3") == (["a", "b"], 3)
    assert parse_override("a=2.5") == (["a"], 2.5)
    assert parse_override("a=true") == (["a"], True)
    assert parse_override("a=[1, 2]") == (["a"], [1, 2])
    assert parse_override("env.track=oval") == (["env", "track"], "oval")


def test_a_deepracer_reward_file_next_to_the_preset_resolves(tmp_path: Path) -> None:
    (tmp_path / "my_reward.py").write_text(
        "def reward_function(params):\n    return 1.0 if params['all_wheels_on_track'] else 1e-3\n"
    )
    (tmp_path / "p.toml").write_text('[env]\ntrack = "oval"\nreward = "my_reward.py"\n')
    config = load_preset(tmp_path / "p.toml")
    assert config["env"]["reward"] == str((tmp_path / "my_reward.py").resolve())


def test_reward_term_weights_are_a_table() -> None:
    config = load_preset("stage3_multicar_maddpg")
    assert config["env"]["reward"]["overtake"] == 2.0


def test_the_robust_learner_takes_its_nominal_reward_from_the_env() -> None:
    config = load_preset("stage3_multicar_robust")
    assert config["learner"]["nominal_weights"] == config["env"]["reward"]
    assert "progress" in config["learner"]["term_names"]
    assert set(config["learner"]["uncertainty"]["vertices"]) == {
        "progress_heavy",
        "center_heavy",
        "collision_averse",
    }


BAD_PRESETS = [
    ("trian = {}\n", "unknown key 'trian'; did you mean 'train'?"),
    ('[env]\ntrak = "oval"\n', "unknown key 'env.trak'; did you mean 'env.track'?"),
    (
        "[learner]\nnum_step = 64\n",
        "unknown key 'learner.num_step'; did you mean 'learner.num_steps'?",
    ),
    ('[env]\nmax_steps = "long"\n', "env.max_steps must be an integer, got string 'long'"),
    ("[env]\nmax_steps = true\n", "env.max_steps must be an integer, got boolean True"),
    ("[train]\ntotal_steps = 1.5\n", "train.total_steps must be an integer, got float 1.5"),
    (
        'stage = "objet_avoidance"\n',
        "stage = 'objet_avoidance' is not valid; did you mean 'object_avoidance'?",
    ),
    (
        '[env]\nobservation = "stat"\n',
        "env.observation = 'stat' is not valid; did you mean 'state'?",
    ),
    (
        '[env]\ntrack = "ovall"\n',
        "env.track: unknown track 'ovall'; did you mean 'oval'?",
    ),
    (
        '[env]\nreward = "missing_reward.py"\n',
        "env.reward: reward file 'missing_reward.py' not found",
    ),
    ('[env]\nreward = "center_lin"\n', "did you mean 'center_line'?"),
    (
        "[env]\nreward = { progres = 1.0 }\n",
        "unknown key 'env.reward.progres'; did you mean 'env.reward.progress'?",
    ),
    (
        'stage = "object_avoidance"\n[env]\nobstacles = { cnt = 3 }\n',
        "unknown key 'env.obstacles.cnt'; did you mean 'env.obstacles.count'?",
    ),
    (
        'stage = "fixed_opponent"\n[env]\nbots = [{ speed = "fast" }]\n',
        "env.bots[0].speed must be a number, got string 'fast'",
    ),
    (
        "[env]\ncamera = { width = 4 }\n",
        "env.camera: camera resolution must be 8 to 1024 pixels a side",
    ),
    ("[env]\nspeed_range = [1.0]\n", "env.speed_range needs 2 entries"),
    ('[learner]\nname = "ppoo"\n', "learner.name = 'ppoo' is not valid; did you mean 'ppo'?"),
    (
        '[learner]\nname = "maddpg"\ncritic_input = "god"\n',
        "learner: critic_input must be 'obs' or 'state'",
    ),
    ('stage = "multicar"\n[learner]\nname = "ppo"\n', "learner 'ppo' trains one car"),
    ("[env]\nnum_cars = 2\n", "env.num_cars is only for stage 'multicar'"),
    ("[env]\nmax_steps = 0\n", "env.max_steps must be >= 1, got 0"),
    (
        'stage = "multicar"\n[learner]\nname = "robust_maddpg"\nuncertainty = { shape = "cube" }\n',
        "learner: unknown uncertainty shape 'cube'",
    ),
    ("[env\n", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD_PRESETS)
def test_bad_presets_give_one_line_naming_the_key(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(PresetError) as err:
        load_preset(path)
    assert message in str(err.value)
    assert "\n" not in str(err.value)
    # The CLI turns it into exit code 2 and one line on stderr.
    rc = main(["train", "--preset", str(path), "--out", str(tmp_path / "run")])
    captured = capsys.readouterr()
    assert rc == 2
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("race: error: ") and message in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("preset", "overrides", "message"),
    [
        ("dem", [], "unknown preset 'dem'; did you mean 'demo'?"),
        ("no/such/file.toml", [], "preset file 'no/such/file.toml' not found"),
        (
            "demo",
            ["env.trak=oval"],
            "--set env.trak=oval: unknown key 'env.trak'; did you mean 'env.track'?",
        ),
        ("demo", ["learner.lr=fast"], "--set learner.lr=fast: learner.lr must be a number"),
        ("demo", ["train.total_steps"], "expected KEY=VALUE"),
    ],
)
def test_bad_names_files_and_overrides(
    preset: str, overrides: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(PresetError) as err:
        load_preset(preset, overrides)
    assert message in str(err.value)
    args = ["train", "--preset", preset]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 2
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 1 and message in err_lines[0]


def test_training_evaluations_can_start_at_random_poses() -> None:
    """`race eval` starts at the line; train.eval_random_start varies the training
    evaluations' starts (seeded), so that several episodes are several samples."""
    from racing.experiment.runs.env_factory import make_eval_env

    config = load_preset("stage3_multicar_maddpg")
    assert config["train"]["eval_random_start"] and not config["eval"]["random_start"]
    starts = {}
    for training in (False, True):
        env = make_eval_env(config, training=training)
        poses = []
        for seed in (1, 2):
            env.reset(seed=seed)
            poses.append(env.core.world.car_state(0).x)
        env.close()
        starts[training] = poses
    assert starts[False][0] == starts[False][1]
    assert starts[True][0] != starts[True][1]


def test_the_old_observation_name_both_reads_as_camera_state() -> None:
    """ "both" (camera + state) is still accepted, in a preset and in the env's spec,
    and comes out under its current name."""
    from racing.envs import MultiCarSpec, RaceSpec

    config = load_preset("demo", ["env.observation=both"])
    assert config["env"]["observation"] == "camera_state"
    assert RaceSpec(observation="both").observation == "camera_state"  # type: ignore[arg-type]
    assert MultiCarSpec(observation="both").observation == "camera_state"  # type: ignore[arg-type]
    assert RaceSpec(observation="camera_state").observation == "camera_state"


def test_the_old_uncertainty_key_kind_reads_as_shape(tmp_path: Path) -> None:
    """A robust preset written before ``learner.uncertainty.shape`` names it ``kind``:
    it loads to the same config, which a run's config.toml writes as ``shape``; both
    names at once is one line naming the learner table."""
    new = load_preset("stage3_multicar_robust")
    old = load_preset("stage3_multicar_robust")
    spec = old["learner"]["uncertainty"]
    old["learner"]["uncertainty"] = {("kind" if k == "shape" else k): v for k, v in spec.items()}
    preset = tmp_path / "old_robust.toml"
    preset.write_text(dump_toml(old))
    assert 'kind = "hull"' in preset.read_text()
    config = load_preset(preset)
    assert config["learner"] == new["learner"]
    assert config["learner"]["uncertainty"]["shape"] == "hull"
    assert 'kind = "hull"' not in dump_toml(config)
    with pytest.raises(PresetError, match=r"learner.*'kind' is the older name of 'shape'"):
        load_preset(preset, ['learner.uncertainty.shape="box"'])


def test_the_old_lidar_key_kind_reads_as_output(tmp_path: Path) -> None:
    """``env.lidar.kind`` (the field's older name) is still read, in a preset file, a
    --set and the env's spec, and comes out as ``output``; both at once is one line."""
    from racing.envs import MultiCarSpec, RaceSpec

    preset = tmp_path / "old_lidar.toml"
    demo = load_preset("demo")
    demo["env"]["lidar"] = {"kind": "DISCRETIZED_SECTOR_LIDAR"}
    preset.write_text(dump_toml(demo))
    config = load_preset(preset)
    assert config["env"]["lidar"] == {"output": "DISCRETIZED_SECTOR_LIDAR"}
    assert 'output = "DISCRETIZED_SECTOR_LIDAR"' in dump_toml(config)  # a run's config.toml
    config = load_preset("demo", ['env.lidar={kind="SECTOR_LIDAR"}'])
    assert config["env"]["lidar"] == {"output": "SECTOR_LIDAR"}
    config = load_preset("demo", ['env.lidar.kind="DISCRETIZED_SECTOR_LIDAR"'])
    assert config["env"]["lidar"] == {"output": "DISCRETIZED_SECTOR_LIDAR"}
    with pytest.raises(
        PresetError, match=r"env\.lidar\.kind is the older name of env\.lidar\.output"
    ):
        load_preset("demo", ['env.lidar={kind="SECTOR_LIDAR", output="LIDAR"}'])
    for spec in (RaceSpec, MultiCarSpec):
        got = spec(lidar={"kind": "SECTOR_LIDAR"}).lidar_config()
        assert got == spec(lidar={"output": "SECTOR_LIDAR"}).lidar_config()
        assert got.output == "SECTOR_LIDAR"
