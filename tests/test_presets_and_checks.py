"""Named presets (one definition each, loadable as a config file too) and make_evaluator's
models_per_pass check."""

from __future__ import annotations

import pytest

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate import runner
from mjxgrasp.train.config import PRESETS, load_config_file, preset


def _toml(values: dict) -> str:
    def value(v):
        return f'"{v}"' if isinstance(v, str) else repr(v)

    return "".join(f"{k} = {value(v)}\n" for k, v in values.items())


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_each_preset_is_a_config_and_its_keys_as_a_file_give_the_same(name, tmp_path):
    path = tmp_path / f"{name}.toml"
    path.write_text(_toml(PRESETS[name]))
    assert load_config_file(str(path)) == preset(name)


def test_the_smoke_preset_is_small():
    config = preset("smoke")
    assert config.frameworks == ("epsdelta-full", "epsdelta-none")
    assert (config.seeds, config.steps, config.learning_starts) == (2, 320, 64)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_make_evaluator_refuses_models_per_pass_below_one_or_not_an_int(bad):
    cases = case_lib.load_cases(default_suite_path())
    policy = runner.named_policy("scripted")
    with pytest.raises(ValueError, match="models_per_pass must be"):
        runner.make_evaluator([], cases, policy, "c", models_per_pass=bad)
