"""The runner's typed config: bad overrides fail before anything runs, naming the problem."""

import shlex
import subprocess
import sys

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from mvlab.run.app import CONF_DIR
from mvlab.run.config import TASKS, register_configs


def _compose(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_defaults_compose_and_every_task_option_loads():
    cfg = _compose()
    assert cfg.seed == 0
    for name in TASKS:
        assert _compose(f"task={name}").task.name == name


def test_typo_in_key_names_the_key():
    with pytest.raises(ConfigCompositionException) as err:
        _compose("sed=3")
    assert "sed" in str(err.value.__cause__ or err.value)


def test_typo_in_task_key_names_the_task_schema():
    with pytest.raises(ConfigCompositionException) as err:
        _compose("task=scene_capture", "task.objectz=3")
    assert "objectz" in str(err.value.__cause__ or err.value)


def test_wrong_type_names_the_key():
    with pytest.raises(ConfigCompositionException) as err:
        _compose("seed=abc")
    assert "seed" in str(err.value.__cause__ or err.value)


def test_bad_enum_value_lists_allowed_values():
    with pytest.raises(ConfigCompositionException) as err:
        _compose("pooling=median")
    message = str(err.value.__cause__ or err.value)
    assert "median" in message and "avg" in message


def test_bad_group_option_lists_available_options():
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", "task=nope", "--cfg", "job"],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode != 0
    assert "task/nope" in result.stderr
    for name in TASKS:
        assert name in result.stderr


def test_views_options_are_typed():
    cfg = _compose("views=sphere")
    assert OmegaConf.to_container(cfg.views)["azimuths"] == 4
    assert _compose("views=orbit").views.azimuths == 12


def test_first_run_defaults_to_the_best_affordable_setup_and_paper_is_one_override_away():
    cfg = _compose("task=open_ended")
    assert cfg.pooling.value == "append"
    assert (cfg.modality.name.value, cfg.modality.rgb_encoder, cfg.views.setup.value) == (
        "rgb", "efficientnet_lite0", "sphere")
    assert (cfg.views.azimuths, cfg.views.elevations) == (4, 3)  # 12 views (README table)
    paper = _compose("task=open_ended", "modality=depth", "views=orthographic")
    assert (paper.modality.name.value, paper.views.setup.value) == ("depth", "orthographic")


def test_each_task_defaults_to_the_source_it_reads_and_a_command_line_source_wins():
    assert _compose().source.kind.value == "live"  # clear_table runs the simulator
    for name in ("open_ended", "offline_cv"):
        assert _compose(f"task={name}").source.kind.value == "dataset"
        replay = _compose(f"task={name}", "source=replay", "source.path=s.mcap")
        assert (replay.source.kind.value, replay.source.path) == ("replay", "s.mcap")
    for name in ("scene_capture", "grasp_eval", "grasp_data", "make_dataset"):
        assert _compose(f"task={name}").source.kind.value == "live"


@pytest.mark.parametrize(("overrides", "message"), [
    (["task=open_ended", "source=live"], "source=live: task=open_ended reads source=dataset "
     "(the views of dataset=) or source=replay (a recording)"),
    (["task=offline_cv", "source=live"], "source=live: task=offline_cv reads source=dataset "
     "(the views of dataset=) or source=replay (a recording)"),
    (["source=dataset"], "source=dataset: task=clear_table reads source=live (the simulator) "
     "or source=replay (a recording)"),
    (["task=grasp_eval", "source=replay"], "source=replay: task=grasp_eval reads source=live "
     "(the simulator)"),
])
def test_a_source_the_task_does_not_read_is_a_settings_error(overrides, message):
    from mvlab.run.validate import SettingsError, check_settings

    with pytest.raises(SettingsError) as err:
        check_settings(_compose(*overrides))
    assert str(err.value) == message


@pytest.mark.parametrize(("task", "override", "message"), [
    ("train_grasp", "task.ema_decay=1.0", "task.ema_decay=1.0: must be null (off) or in (0, 1)"),
    ("train_grasp", "task.max_rotation_deg=-5",
     "task.max_rotation_deg=-5.0: must be in [0.0, 180.0]"),
    ("train_grasp", "task.quality_weight=0", "task.quality_weight=0.0: must be > 0"),
    ("train_grasp", "task.angle_weight=-1", "task.angle_weight=-1.0: must be > 0"),
    ("train_grasp", "task.channel_scale=0", "task.channel_scale=0.0: must be > 0"),
    ("train_grasp", "task.evaluate=missing/grasp_net.pt",
     "task.evaluate=missing/grasp_net.pt: no such checkpoint file"),
    ("grasp_eval", "sim.gripper.grip_force_n=0", "sim.gripper.grip_force_n=0.0: must be > 0"),
    ("grasp_eval", "sim.gripper.stroke_m=-0.1", "sim.gripper.stroke_m=-0.1: must be > 0"),
    ("clear_table", "sim.gripper.close_speed_m_s=0",
     "sim.gripper.close_speed_m_s=0.0: must be null or > 0"),
    ("grasp_eval", "sim.physics.lateral_friction=-1",
     "sim.physics.lateral_friction=-1.0: must be >= 0"),
    ("grasp_eval", "task.contact_mu=-0.5", "task.contact_mu=-0.5: must be null (off) or >= 0"),
    ("clear_table", "task.max_lever_m=-0.01",
     "task.max_lever_m=-0.01: must be null (off) or >= 0"),
    ("clear_table", "task.upright_deg=-1", "task.upright_deg=-1.0: must be null (off) or >= 0"),
    ("grasp_data", "task.fit_margin_m=0.05",
     "task.fit_margin_m=0.05: must be in [0, 0.02] m (the opening's margin on approach)"),
])
def test_a_training_or_simulation_setting_that_cannot_work_is_a_settings_error(task, override,
                                                                               message):
    from mvlab.run.validate import SettingsError, check_settings

    with pytest.raises(SettingsError) as err:
        check_settings(_compose(f"task={task}", override))
    assert str(err.value) == message


def test_a_null_ema_decay_is_allowed():
    from mvlab.run.validate import check_settings

    check_settings(_compose("task=train_grasp", "task.ema_decay=null"))



def _sweep_jobs(command: list[str]) -> list[list[str]]:
    """One override list per value of each comma-separated sweep override of an ``mvlab -m``
    command (the others at their first value), Hydra's own keys left out."""
    overrides = [a for a in command[1:] if a != "-m" and not a.startswith("hydra")]
    swept = {i: a.split("=", 1)[1].split(",") for i, a in enumerate(overrides)
             if "," in a and "[" not in a}
    first = [a.split("=", 1)[0] + "=" + swept[i][0] if i in swept else a
             for i, a in enumerate(overrides)]
    jobs = [first]
    for i, values in swept.items():
        key = overrides[i].split("=", 1)[0]
        jobs += [first[:i] + [f"{key}={v}"] + first[i + 1:] for v in values[1:]]
    return jobs


def test_every_sweep_of_make_paper_composes_and_passes_the_settings_checks(tmp_path):
    from pathlib import Path

    from mvlab.run.validate import check_settings

    root = Path(__file__).resolve().parents[1]
    dry = subprocess.run(["make", "-n", "paper"], cwd=root, capture_output=True, text=True,
                         check=True).stdout.replace("\\\n", " ")
    commands = [shlex.split(line) for line in dry.splitlines()
                if line.split() and line.split()[0].endswith("/mvlab")]
    assert len(commands) >= 15  # the recognition grid's sweeps and the grasp grid's three
    tasks = set()
    for command in commands:
        for job in _sweep_jobs(command):
            # the YCB directory sits beside the checkout, which a clean clone may lack
            job = [f"task.object_root={tmp_path}" if a.startswith("task.object_root=") else a
                   for a in job]
            cfg = _compose(*job)
            check_settings(cfg)
            tasks.add(cfg.task.name)
    assert tasks == {"open_ended", "offline_cv", "grasp_eval"}
