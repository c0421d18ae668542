"""config.yaml loading and validation against hoic/config.schema.yaml (one place for both the
Snakefile and the ``hoic`` command line)."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import yaml

SCHEMA = Path(__file__).with_name("config.schema.yaml")


class ConfigError(ValueError):
    pass


def validate(config: dict) -> dict:
    """Validate ``config`` in place, filling defaults; raises ConfigError naming the key."""
    import jsonschema
    from snakemake.utils import validate as sm_validate

    try:
        sm_validate(config, str(SCHEMA), set_default=True)
    except Exception as e:  # snakemake wraps jsonschema's error; recover the key path
        cause = e.__cause__ if isinstance(e.__cause__, jsonschema.ValidationError) else None
        if cause is None:
            for err in jsonschema.Draft202012Validator(yaml.safe_load(SCHEMA.read_text())).iter_errors(config):
                cause = err
                break
        if cause is not None:
            key = ".".join(str(p) for p in cause.absolute_path) or "(top level)"
            raise ConfigError(f"config key {key}: {cause.message}") from None
        raise ConfigError(str(e)) from None
    return config


def load(path: str | os.PathLike = "config.yaml") -> dict:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise ConfigError(f"{path}: not found") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({e})") from None
    try:
        return validate(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def section(config: dict, key: str) -> dict:
    """A deep copy of one top-level section, safe to hand to code that edits dicts (rsl-rl)."""
    return copy.deepcopy(config.get(key, {}))


def section_defaults(key: str) -> dict:
    """The schema's defaults of one top-level section, validated on its own (so that library
    callers get the configured defaults even while another section is being edited)."""
    import jsonschema

    schema = yaml.safe_load(SCHEMA.read_text())
    sub = schema["properties"][key]

    def fill(validator, props, instance, schema_):
        for name, s in props.items():
            if isinstance(instance, dict) and "default" in s:
                instance.setdefault(name, copy.deepcopy(s["default"]))
        base = jsonschema.Draft202012Validator.VALIDATORS["properties"]
        yield from base(validator, props, instance, schema_)

    cls = jsonschema.validators.extend(jsonschema.Draft202012Validator, {"properties": fill})
    data = copy.deepcopy(sub.get("default", {}))
    cls(sub).validate(data)
    return data


def with_defaults(path: str, cfg: dict | None) -> dict:
    """A (sub-)section such as ``"heuristic"`` or ``"env.object_controller"`` with the schema's
    defaults filled in, for library callers that pass a partial dict; an unknown key is an error
    naming it."""
    top, *rest = path.split(".")
    defaults = section_defaults(top)
    for key in rest:
        defaults = defaults[key]
    cfg = dict(cfg or {})
    unknown = sorted(set(cfg) - set(defaults))
    if unknown:
        raise ConfigError(f"config key {path}: unknown key(s) {unknown}")
    return {**defaults, **cfg}


# Top-level sections that shape a policy (hoic.train reads these and no others). Rule train takes
# only them, with train.profiles cut to the active profile, so that editing any other key of
# config.yaml (a recording stride, a metric threshold, another profile) re-trains nothing.
TRAIN_SECTIONS = ("seed", "env", "rewards", "contact_model", "train")


def train_config(config: dict) -> dict:
    """The part of a validated pipeline configuration that training reads (a new dict)."""
    out = {k: copy.deepcopy(config[k]) for k in TRAIN_SECTIONS if k in config}
    profile = out["train"]["profile"]
    out["train"]["profiles"] = {profile: out["train"]["profiles"][profile]}
    return out
