"""Flags derive from the config fields: name, default, type, choices and help are the field's,
and a config's errors name the flags that set its fields."""

from __future__ import annotations

import argparse
import contextlib
from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from agents.train_config import DEFAULT_TRAIN_ENV, TrainConfig
from ttc_sumo.config_errors import FieldsError
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo_cli.common import CliParser, DefaultsFormatter
from ttc_sumo_cli.flags import FieldFlags, flag_name, speak
from ttc_sumo_cli.main import build_parser, main


class Toy(BaseModel):
    """A config with one field of each kind a flag is made for."""

    model_config = ConfigDict(extra="forbid")
    size_limit: int = Field(4, gt=0, description="how big, at most: 100% of it")
    mode: Literal["fast", "slow"] = Field("slow", description="how")
    rate: float = Field(0.5, description="how often", json_schema_extra={"flag": "--every"})
    name: str = "x"

    @model_validator(mode="after")
    def _fits(self) -> Toy:
        if self.rate * self.size_limit > 10:
            raise FieldsError("{rate} x {size_limit} = {product} is over 10", product=self.rate * self.size_limit)
        return self


def _toy_parser(**add) -> tuple[argparse.ArgumentParser, FieldFlags]:
    parser = CliParser(prog="toy", formatter_class=DefaultsFormatter)
    flags = FieldFlags(parser)
    for name in ("size_limit", "mode", "rate", "name"):
        flags.add(Toy, name, **add.get(name, {}))
    parser.set_defaults(flags=flags)
    return parser, flags


def _help(parser: argparse.ArgumentParser) -> str:
    return " ".join(parser.format_help().split())


def test_a_flag_has_its_fields_name_default_type_choices_and_help():
    parser, flags = _toy_parser()
    text = _help(parser)
    assert "--size-limit SIZE_LIMIT how big, at most: 100% of it (default: 4)" in text  # % escaped for argparse
    assert "--mode {fast,slow} how (default: slow)" in text
    assert "--every EVERY how often (default: 0.5)" in text  # the field's own flag
    assert text.endswith("--every EVERY how often (default: 0.5) --name NAME")  # no description, no help
    args = parser.parse_args(["--size-limit", "7", "--every", "1.5", "--mode", "fast"])
    assert flags.values(args, Toy) == {"size_limit": 7, "mode": "fast", "rate": 1.5, "name": "x"}
    assert flags.values(args, EnvConfig) == {}
    assert [flag_name(Toy, f) for f in Toy.model_fields] == ["--size-limit", "--mode", "--every", "--name"]
    with pytest.raises(SystemExit):
        parser.parse_args(["--mode", "medium"])
    with pytest.raises(SystemExit):
        parser.parse_args(["--size-limit", "big"])


def test_a_flags_default_from_a_base_config_or_none_with_a_text():
    parser, flags = _toy_parser(
        size_limit={"base": Toy(size_limit=9)}, mode={"default": None, "default_text": "the model's"}
    )
    text = _help(parser)
    assert (
        "how big, at most: 100% of it (default: 9)" in text and "--mode {fast,slow} how (default: the model's)" in text
    )
    args = parser.parse_args([])
    assert flags.values(args, Toy) == {"size_limit": 9, "rate": 0.5, "name": "x"}  # mode: not given


def test_validation_errors_name_the_flags():
    parser, flags = _toy_parser()
    args = parser.parse_args(["--size-limit", "0"])
    with pytest.raises(ValidationError) as exc:
        Toy(**flags.values(args, Toy))
    assert flags.speak(exc.value) == "--size-limit: Input should be greater than 0"
    args = parser.parse_args(["--size-limit", "40", "--every", "1"])
    with pytest.raises(ValidationError) as exc:
        Toy(**flags.values(args, Toy))
    assert flags.speak(exc.value) == "--every x --size-limit = 40.0 is over 10"
    assert speak(exc.value, None) == "rate x size_limit = 40.0 is over 10"  # no flags: the fields' names
    with pytest.raises(ValidationError) as exc:
        Toy.model_validate({"colour": "red"})
    assert flags.speak(exc.value) == "colour: unknown field"


def test_a_fields_error_is_its_template_with_the_fields_named():
    err = FieldsError("{batch_size} {n} is larger than {n_steps} x {n_envs}", n=99)
    assert err.fields == ("batch_size", "n_steps", "n_envs") and isinstance(err, ValueError)
    assert str(err) == "batch_size 99 is larger than n_steps x n_envs"
    assert err.render(str.upper) == "BATCH_SIZE 99 is larger than N_STEPS x N_ENVS"
    import pickle

    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and again.fields == err.fields


def _normal(text: str) -> str:
    return " ".join(text.split())


def test_the_train_flags_are_the_train_configs_fields(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # no line breaks (argparse breaks after hyphens)
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = _normal(capsys.readouterr().out)
    for name in ("timesteps", "n_workers", "worker_backend", "eval_every", "n_steps", "batch_size", "learning_rate"):
        field = TrainConfig.model_fields[name]
        assert f"{_normal(field.description or '')} (default: {field.default})" in text, name
    assert "--workers WORKERS SUMO worker processes" in text and "--n-workers" not in text
    assert "--worker-backend {process,ray}" in text
    assert f"(default: {DEFAULT_TRAIN_ENV.obs})" in text and f"(default: {DEFAULT_TRAIN_ENV.safety})" in text
    assert f"{_normal(EnvConfig.model_fields['ttc_threshold'].description or '')} (default: 3.0)" in text


def test_every_command_with_env_options_has_the_same_env_flags():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("run", "eval", "train", "replay"):
        options = {s for a in sub.choices[command]._actions for s in a.option_strings}
        assert {"--obs", "--safety", "--ttc-threshold"} <= options, command
        assert ("--reset" in options) == (command != "replay")


@pytest.mark.parametrize(
    ("argv", "flags"),
    [
        (["--batch-size", "99999"], ("--batch-size 99999", "--n-steps", "--n-envs")),
        (["--n-steps", "1", "--n-envs", "2"], ("--batch-size 64", "--n-steps x --n-envs = 1 x 2")),
        (["--worker-backend", "ray"], ("--worker-backend 'ray'", "--workers >= 1")),
        (["--eval-every", "0"], ("--eval-every: Input should be greater than 0",)),
        (["--learning-rate", "-1"], ("--learning-rate: Input should be greater than 0",)),
    ],
)
def test_a_config_error_names_the_flags(argv, flags, tmp_path, capsys):
    with contextlib.suppress(SystemExit):
        assert main(["train", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ttc-sumo: error: ") and err.count("\n") == 1
    assert all(flag in err for flag in flags), err
    assert not any(f in err for f in ("batch_size", "n_steps", "n_envs", "worker_backend", "n_workers", "eval_every"))
    assert not (tmp_path / "out").exists()  # refused before any work
