"""Bad config.yaml values (issue 15, case 6): one error naming the file and the key, exit status 2,
nothing written; the Snakefile's path (Snakemake's configfile loader, then hoic.config.validate)
says the same."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from builders import run_hoic

from hoic import config as config_mod

REPO = Path(__file__).resolve().parents[2]

# (id, config.yaml text, key path named, what the message says about it)
BAD = [
    ("float_for_integer", "env:\n  future_frames: 5.0\n", "env.future_frames", "must be an integer, got 5.0"),
    ("fraction_for_integer", "seed: 1.5\n", "seed", "must be an integer, got 1.5"),
    (
        "float_for_integer_in_a_profile",
        "train:\n  profiles:\n    demo: {num_envs: 64.0, num_steps_per_env: 24, samples: 750000}\n",
        "train.profiles.demo.num_envs",
        "must be an integer, got 64.0",
    ),
    ("nan", "env:\n  max_qvel: .nan\n", "env.max_qvel", "must be a finite number, got nan"),
    (
        "inf_number_or_null",
        "metrics:\n  table_height: .inf\n",
        "metrics.table_height",
        "must be a finite number",
    ),
    (
        "negative_inf_in_a_list",
        "synth:\n  camera:\n    eye: [0.0, -.inf, 0.4]\n",
        "synth.camera.eye.1",
        "must be a finite number, got -inf",
    ),
    (
        "nan_in_ablation_overrides",
        "ablation:\n  variants:\n    x: {label: x, overrides: {env: {max_qvel: .nan}}}\n",
        "ablation.variants.x.overrides.env.max_qvel",
        "must be a finite number",
    ),
    (
        "exponent_without_decimal_point",
        "train:\n  ppo:\n    learning_rate: 3e-4\n",
        "train.ppo.learning_rate",
        "must be a number, got the string '3e-4'; YAML 1.1",
    ),
    (
        "exponent_without_sign",
        "train:\n  ppo:\n    learning_rate: 1.0e3\n",
        "train.ppo.learning_rate",
        "write 1.0e+3",
    ),
    (
        "quoted_integer",
        "seed: '7'\n",
        "seed",
        "must be an integer, got the string '7'; write it without quotes",
    ),
    (
        "nan_string",
        "env:\n  max_qvel: nan\n",
        "env.max_qvel",
        "must be a finite number, got the string 'nan'",
    ),
    ("top_level_list", "- seed: 0\n- env: {}\n", "(top level)", "must be a mapping"),
    ("top_level_scalar", "42\n", "(top level)", "must be a mapping"),
]


def _error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


@pytest.mark.parametrize(("text", "key", "what"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_cli_names_the_file_and_the_key(tmp_path, text, key, what):
    """``hoic package`` (loads the configuration first) stops with one error, writes nothing."""
    cfg = tmp_path / "bad_config.yaml"
    cfg.write_text(text)
    out = tmp_path / "out" / "dataset.npz"
    r = run_hoic(
        "--config", str(cfg), "package", "object.xml", str(out), "--train", "a=kinematic.npz", cwd=tmp_path
    )
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    errors = _error_lines(r.stderr)
    assert len(errors) == 1, r.stderr
    expect = (
        f"error: {cfg}: config key {key}: " if key != "(top level)" else f"error: {cfg}: config (top level): "
    )
    assert errors[0].startswith(expect), errors[0]
    assert what in errors[0], errors[0]
    assert not (tmp_path / "out").exists()


def test_track_with_a_list_config_is_one_error(tmp_path, tiny_object):
    """The issue's example: ``hoic track`` with a config.yaml that is a YAML list (a TypeError
    deep in the tracker before)."""
    cfg = tmp_path / "list.yaml"
    cfg.write_text("- tracking: {}\n")
    r = run_hoic(
        "--config", str(cfg), "track", str(tiny_object / "cap_000"), str(tmp_path / "work"), cwd=tmp_path
    )
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "TypeError" not in r.stderr, r.stderr
    assert _error_lines(r.stderr) == [
        f"error: {cfg}: config (top level): must be a mapping of sections "
        "(seed:, synth:, env:, ...), got list"
    ]
    assert not (tmp_path / "work").exists()


@pytest.mark.parametrize(("text", "key", "what"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_snakefile_path_says_the_same(tmp_path, text, key, what):
    """The Snakefile: Snakemake's configfile loader (YAML 1.1 as PyYAML: 1e-3 stays a string),
    then ``validate(config)``; a top-level list or scalar is Snakemake's own error there."""
    from snakemake.common.configfile import load_configfile
    from snakemake_interface_common.exceptions import WorkflowError

    cfg = tmp_path / "config.yaml"
    cfg.write_text(text)
    if key == "(top level)":
        with pytest.raises(WorkflowError, match="keys at top level"):
            load_configfile(str(cfg))
        with pytest.raises(config_mod.ConfigError, match=r"^config \(top level\): must be a mapping"):
            config_mod.validate(yaml.safe_load(text))
        return
    with pytest.raises(config_mod.ConfigError) as snake:
        config_mod.validate(load_configfile(str(cfg)))
    with pytest.raises(config_mod.ConfigError) as cli:
        config_mod.load(cfg)
    assert str(snake.value).startswith(f"config key {key}: ") and what in str(snake.value)
    assert str(cli.value) == f"{cfg}: {snake.value}"  # the same message, with the file in front


@pytest.mark.parametrize(
    ("bad", "good"),
    [("3e-4", "3.0e-4"), ("1.0e3", "1.0e+3"), ("5E-2", "5.0e-2")],
)
def test_the_hint_is_a_number_for_both_loaders(tmp_path, bad, good):
    """What the message tells one to write is read as that number by both loaders."""
    from snakemake.common.configfile import load_configfile

    cfg = tmp_path / "config.yaml"
    cfg.write_text(f"train:\n  ppo:\n    learning_rate: {bad}\n")
    with pytest.raises(config_mod.ConfigError, match=rf"write {good.replace('+', '[+]')}$"):
        config_mod.load(cfg)
    cfg.write_text(f"train:\n  ppo:\n    learning_rate: {good}\n")
    assert config_mod.load(cfg)["train"]["ppo"]["learning_rate"] == float(good)
    assert config_mod.validate(load_configfile(str(cfg)))["train"]["ppo"]["learning_rate"] == float(good)


def test_integers_and_finite_numbers_still_pass(tmp_path):
    """The project's config.yaml and plain ints / floats are accepted; an int for a number too."""
    cfg = config_mod.load(REPO / "config.yaml")
    assert isinstance(cfg["env"]["future_frames"], int)
    cfg["env"]["max_qvel"] = 200  # an int is a number
    cfg["env"]["future_frames"] = 3
    config_mod.validate(cfg)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert config_mod.load(empty)["env"]["future_frames"] == 5  # every default
