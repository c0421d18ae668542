"""config.yaml loading and validation against hoic/config.schema.yaml (one place for both the
Snakefile and the ``hoic`` command line)."""

from __future__ import annotations

import copy
import math
import numbers
import os
import re
from pathlib import Path

import yaml

SCHEMA = Path(__file__).with_name("config.schema.yaml")


class ConfigError(ValueError):
    pass


def _validator_class():
    """Draft 2020-12 with the schema's defaults filled in (deep copies) and strict types: an
    ``integer`` is an int (5.0 is not: jsonschema counts it as one), a ``number`` is finite (NaN
    and infinities are not numbers of a configuration)."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    checker = base.TYPE_CHECKER.redefine_many(
        {
            "integer": lambda _, x: isinstance(x, numbers.Integral) and not isinstance(x, bool),
            "number": lambda _, x: (
                isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
            ),
        }
    )
    properties = base.VALIDATORS["properties"]

    def fill(validator, props, instance, schema_):
        if isinstance(instance, dict):
            for name, s in props.items():
                if "default" in s:
                    instance.setdefault(name, copy.deepcopy(s["default"]))
        yield from properties(validator, props, instance, schema_)

    return jsonschema.validators.extend(base, {"properties": fill}, type_checker=checker)


def _schema() -> dict:
    return yaml.safe_load(SCHEMA.read_text())


def _key(path) -> str:
    return ".".join(str(p) for p in path) or "(top level)"


def _number_text(text: str) -> str | None:
    """``text`` written so that YAML 1.1 (PyYAML, Snakemake's config loader) reads a float: a
    decimal point in the mantissa and a signed exponent (1e-3 -> 1.0e-3, 2.5E3 -> 2.5e+3)."""
    m = re.fullmatch(r"\s*([+-]?)(\d*)(?:\.(\d*))?[eE]([+-]?)(\d+)\s*", text)
    if not m or not (m.group(2) or m.group(3)):
        return None
    sign, whole, frac, esign, exp = m.groups()
    return f"{sign}{whole or '0'}.{frac or '0'}e{esign or '+'}{exp}"


def _message(err) -> str:
    """jsonschema's message, made specific for the type errors strict typing adds."""
    x = err.instance
    if err.validator != "type" or isinstance(x, bool):
        return err.message
    types = err.validator_value if isinstance(err.validator_value, list) else [err.validator_value]
    numeric = [t for t in types if t in ("number", "integer")]
    if not numeric:
        return err.message
    if isinstance(x, numbers.Real) and not math.isfinite(x):
        return f"must be a finite number, got {x}"
    if isinstance(x, numbers.Real) and "number" not in types:
        hint = f" (write {int(x)})" if float(x).is_integer() else ""
        return f"must be an integer, got {x!r}{hint}"
    if isinstance(x, str):
        try:
            value = float(x)
        except ValueError:
            return err.message
        if not math.isfinite(value):
            return f"must be a finite number, got the string {x!r}"
        if "number" not in types:
            what = "an integer"
            hint = ""
            if value.is_integer():
                hint = (
                    "; write it without quotes" if x.strip() == str(int(value)) else f"; write {int(value)}"
                )
        else:
            what = "a number"
            written = _number_text(x)
            hint = (
                f"; YAML 1.1 (PyYAML, Snakemake) reads exponent notation as a number only with a "
                f"decimal point and a signed exponent: write {written}"
                if written
                else "; write it without quotes"
            )
        return f"must be {what}, got the string {x!r}{hint}"
    return err.message


def _non_finite(data, path=()):
    """(key path, value) of the first NaN or infinity anywhere in ``data``, or None."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, (list, tuple)):
        items = enumerate(data)
    else:
        if isinstance(data, numbers.Real) and not isinstance(data, bool) and not math.isfinite(data):
            return path, data
        return None
    for k, v in items:
        found = _non_finite(v, (*path, k))
        if found:
            return found
    return None


def validate(config: dict) -> dict:
    """Validate ``config`` in place, filling defaults; raises ConfigError naming the key.

    On top of the schema: the configuration is a mapping, every number in it is finite, and an
    ``integer`` key holds an int (not 5.0)."""
    if not isinstance(config, dict):
        raise ConfigError(
            f"config (top level): must be a mapping of sections (seed:, synth:, env:, ...), "
            f"got {type(config).__name__}"
        )
    found = _non_finite(config)
    if found:
        raise ConfigError(f"config key {_key(found[0])}: must be a finite number, got {found[1]}")
    cls = _validator_class()
    err = next(iter(cls(_schema()).iter_errors(config)), None)
    if err is not None:
        raise ConfigError(f"config key {_key(err.absolute_path)}: {_message(err)}")
    return config


def load(path: str | os.PathLike = "config.yaml") -> dict:
    """Read and validate a configuration file (errors start with the file's name). Read as
    Snakemake reads ``configfile:`` (YAML 1.1: ``1e-3`` is a string, an error naming the key)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: unreadable ({e})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({e})") from None
    if data is None:  # an empty file: every default
        data = {}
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
    sub = _schema()["properties"][key]
    data = copy.deepcopy(sub.get("default", {}))
    _validator_class()(sub).validate(data)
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


# Top-level sections that shape a policy (hoic.learn.train reads these and no others). Rule train takes
# only them, with train.profiles cut to the active profile, so that editing any other key of
# config.yaml (a recording stride, a metric threshold, another profile) re-trains nothing.
TRAIN_SECTIONS = ("seed", "env", "rewards", "contact_model", "train")


def train_seed(config: dict) -> int:
    """PPO's seed: ``train.seed``, or the top-level ``seed`` where that is null or absent."""
    seed = config.get("train", {}).get("seed")
    return int(config.get("seed", 0) if seed is None else seed)


def train_config(config: dict) -> dict:
    """The part of a validated pipeline configuration that training reads (a new dict); its
    ``train.seed`` resolved, so that null and the same number are one run."""
    out = {k: copy.deepcopy(config[k]) for k in TRAIN_SECTIONS if k in config}
    out["train"]["seed"] = train_seed(config)
    profile = out["train"]["profile"]
    out["train"]["profiles"] = {profile: out["train"]["profiles"][profile]}
    return out
