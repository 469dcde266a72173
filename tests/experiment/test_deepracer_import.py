"""``import-deepracer`` says what it drops, clips or assumes, finds the folder's own track,
and refuses values no DeepRacer model has in one line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from racing.experiment.io.deepracer_model import (
    DEFAULT_HYPERPARAMETERS,
    DeepRacerModelError,
    import_warnings,
    preset_from_model,
)
from tests.paths import REPO

DISCRETE = REPO / "tests" / "data" / "deepracer_discrete"
CONTINUOUS = REPO / "tests" / "data" / "deepracer_continuous_lidar"


def _copy(tmp_path: Path, src: Path = DISCRETE) -> tuple[Path, dict, dict]:
    folder = tmp_path / "m"
    shutil.copytree(src, folder)
    meta = json.loads((folder / "model_metadata.json").read_text())
    hyper = json.loads((folder / "hyperparameters.json").read_text())
    return folder, meta, hyper


def _write(folder: Path, meta: dict, hyper: dict | None) -> None:
    (folder / "model_metadata.json").write_text(json.dumps(meta))
    if hyper is not None:
        (folder / "hyperparameters.json").write_text(json.dumps(hyper))


def test_every_dropped_and_clipped_field_is_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, meta, hyper = _copy(tmp_path)
    meta["action_space"][9]["speed"] = 8.0  # a 2019 folder
    meta["preprocess_type"] = "GREY_SCALE"
    meta["regional_parameters"] = [0, 0, 0, 0]
    _write(folder, meta, hyper)
    notes = import_warnings(folder)
    joined = "\n".join(notes)
    assert "action_space[9].speed 8 m/s clipped to the car's 4 m/s" in joined
    for key in ("preprocess_type", "regional_parameters", "e_greedy_value", "epsilon_steps",
                "exploration_type", "term_cond_avg_score"):  # fmt: skip
        assert f"{key} dropped" in joined
    assert preset_from_model(folder)["env"]["action_space"][9] == [30.0, 4.0]
    assert main(["import-deepracer", str(folder)]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("race: warning:") == len(notes)
    assert "# warning: " in captured.out  # the preset file records them too


def test_missing_hyperparameters_are_deepracers_defaults(tmp_path: Path) -> None:
    folder, _, _ = _copy(tmp_path)
    (folder / "hyperparameters.json").unlink()
    notes: list[str] = []
    learner = preset_from_model(folder, notes=notes)["learner"]
    assert any("missing; DeepRacer's default hyper-parameters" in n for n in notes)
    d = DEFAULT_HYPERPARAMETERS
    assert (learner["lr"], learner["gamma"], learner["ent_coef"]) == (
        d["lr"], d["discount_factor"], d["beta_entropy"],
    )  # fmt: skip
    assert learner["update_epochs"] == d["num_epochs"] and learner["value_loss"] == "huber"


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("training_params.yaml", "WORLD_NAME: 'Oval_track'\nNUMBER_OF_TRIALS: 3\n"),
        ("run.env", "DR_RUN_ID=0\nDR_WORLD_NAME=Oval_track  # the oval\n"),
    ],
)
def test_the_folders_own_track(tmp_path: Path, name: str, text: str) -> None:
    folder, _, _ = _copy(tmp_path)
    (folder / name).write_text(text)
    assert preset_from_model(folder)["env"]["track"] == "Oval_track"
    assert preset_from_model(folder, track="oval")["env"]["track"] == "oval"  # --track wins
    (folder / name).unlink()
    assert preset_from_model(folder)["env"]["track"] == "reInvent2019_track"


def _index(m: dict, h: dict, value: object) -> None:
    m["action_space"][0]["index"] = value


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda m, h: _index(m, h, "first"), r"action_space\[0\]\.index = 'first'"),
        (lambda m, h: _index(m, h, None), r"action_space\[0\]\.index = None"),
        (lambda m, h: m["action_space"][1].update(steering_angle=90), "steering_angle = 90"),
        (lambda m, h: m["action_space"][1].update(steering_angle=-200), "= -200; expected -30"),
        (lambda m, h: m["action_space"][2].update(speed=100), r"\.speed = 100"),
        (lambda m, h: m["action_space"][2].update(speed=-5), r"\.speed = -5"),
        (lambda m, h: m["action_space"][2].update(speed=0), r"\.speed = 0;"),
        (lambda m, h: m.update(sensor=[]), "has no camera"),
        (lambda m, h: h.update(stack_size=100000), "stack_size = 100000"),
        (lambda m, h: h.update(num_episodes_between_training=1e8), "allows 1..100"),
    ],
)
def test_impossible_values_are_one_line(tmp_path: Path, edit, problem: str) -> None:  # type: ignore[no-untyped-def]
    folder, meta, hyper = _copy(tmp_path)
    edit(meta, hyper)
    _write(folder, meta, hyper)
    with pytest.raises(DeepRacerModelError, match=problem) as info:
        preset_from_model(folder)
    assert str(folder) in str(info.value) and "\n" not in str(info.value)


def test_a_reward_file_that_does_not_compile(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _, _ = _copy(tmp_path, CONTINUOUS)
    (folder / "reward_function.py").write_text("def reward_function(params):\n    return (\n")
    assert main(["import-deepracer", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "reward_function.py:" in err[0] and "does not compile" in err[0]


def test_continuous_speeds_above_the_car_are_clipped(tmp_path: Path) -> None:
    folder, meta, hyper = _copy(tmp_path, CONTINUOUS)
    meta["action_space"]["speed"] = {"low": 1.0, "high": 6.0}
    _write(folder, meta, hyper)
    notes: list[str] = []
    assert preset_from_model(folder, notes=notes)["env"]["speed_range"] == [1.0, 4.0]
    assert any("speed.high" in n and "6 m/s clipped" in n for n in notes)


def _low_high(m: dict, key: str, low: float, high: float) -> None:
    m["action_space"][key] = {"low": low, "high": high}


@pytest.mark.parametrize(
    ("src", "edit", "named", "problem"),
    [
        (DISCRETE, lambda m, h: h.update(lr=5.0), "hyperparameters.json: lr = 5.0",
         "learner.lr must be > 0 and <= 1"),
        (DISCRETE, lambda m, h: h.update(discount_factor=1.5),
         "hyperparameters.json: discount_factor = 1.5", "learner.gamma must be"),
        (DISCRETE, lambda m, h: h.update(beta_entropy=-1),
         "hyperparameters.json: beta_entropy = -1", "learner.ent_coef must be >= 0"),
        (CONTINUOUS, lambda m, h: _low_high(m, "speed", 3.0, 1.0),
         'model_metadata.json: action_space.speed = {"low": 3.0, "high": 1.0}',
         "env.speed_range: must satisfy"),
        (CONTINUOUS, lambda m, h: _low_high(m, "steering_angle", 20.0, -20.0),
         'model_metadata.json: action_space.steering_angle = {"low": 20.0, "high": -20.0}',
         "env.steering_range: must satisfy -30 <= low < high <= 30 degrees"),
    ],
)  # fmt: skip
def test_a_refused_imported_value_names_the_folders_file_and_field(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys: pytest.CaptureFixture[str], src: Path, edit, named: str, problem: str
) -> None:
    """The preset's checks read a temporary TOML that is gone by the time the user
    reads the message: it names the DeepRacer file and field instead."""
    import tempfile

    folder, meta, hyper = _copy(tmp_path, src)
    edit(meta, hyper)
    _write(folder, meta, hyper)
    assert main(["import-deepracer", str(folder), "--track", "oval"]) == 2
    captured = capsys.readouterr()
    errors = [line for line in captured.err.splitlines() if line.startswith("race: error:")]
    assert len(errors) == 1 and captured.out == ""
    assert f"race: error: {folder / named}: {problem}" in errors[0], errors[0]
    assert tempfile.gettempdir() + "/tmp" not in errors[0] and ".toml" not in errors[0]


def test_a_set_over_an_imported_value_is_blamed_on_the_set(tmp_path: Path) -> None:
    from racing.experiment.config.schema import PresetError
    from racing.experiment.io.deepracer_model import imported_config

    folder, _, _ = _copy(tmp_path)
    with pytest.raises(PresetError, match=r"^--set learner\.lr=5\.0: learner\.lr must be"):
        imported_config(folder, "oval", ["learner.lr=5.0"], None)
    with pytest.raises(PresetError, match=r"^--set env\.frame_stack=0: env\.frame_stack must"):
        imported_config(folder, "oval", ["env.frame_stack=0"], None)
