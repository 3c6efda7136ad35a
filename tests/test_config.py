"""The configuration base and the argument checks (dkrc_lib.config), and every Config's defaults."""

import dataclasses

import numpy as np
import pytest

from dkrc_lib import config
from dkrc_lib import paper, profiles
from dkrc_lib.learn.ddpg import DDPGConfig
from dkrc_lib.learn.dkrc import DKRCConfig
from dkrc_lib.learn.sb3 import SB3Config

CONFIGS = {
    "DKRCConfig": DKRCConfig(),
    "DDPGConfig": DDPGConfig(),
    "SB3Config": SB3Config(),
    "Profile": profiles.get_profile("quick"),
}


# -- check_* -------------------------------------------------------------------------------------

def test_check_int_accepts_integers_and_returns_python_ints():
    assert config.check_int("n", 3) == 3
    out = config.check_int("n", np.int64(5))
    assert out == 5 and type(out) is int
    assert config.check_int("n", 0, minimum=0) == 0
    assert config.check_int("n", -2, minimum=-2) == -2


@pytest.mark.parametrize("value", [True, False, np.bool_(True), 2.0, 1.5, "3", None, [1]])
def test_check_int_refuses_non_integers_and_booleans(value):
    with pytest.raises(ValueError, match=r"episodes must be an integer >= 1, got"):
        config.check_int("episodes", value)


@pytest.mark.parametrize("value, minimum", [(0, 1), (-1, 0), (4, 5)])
def test_check_int_refuses_values_below_the_minimum(value, minimum):
    with pytest.raises(ValueError, match=rf"n must be an integer >= {minimum}, got {value}"):
        config.check_int("n", value, minimum=minimum)


def test_check_seed_is_a_non_negative_integer():
    assert config.check_seed(0) == 0
    with pytest.raises(ValueError, match=r"seed must be an integer >= 0, got -1"):
        config.check_seed(-1)
    with pytest.raises(ValueError, match=r"train seed must be an integer >= 0, got True"):
        config.check_seed(True, name="train seed")


def test_check_positive():
    assert config.check_positive("lr", 1e-3) == 1e-3
    assert config.check_positive("lr", 2) == 2.0 and type(config.check_positive("lr", 2)) is float
    assert config.check_positive("w", 0, allow_zero=True) == 0.0
    with pytest.raises(ValueError, match=r"w must be a finite number > 0, got 0.0"):
        config.check_positive("w", 0)
    for bad in (-1.0, float("nan"), float("inf"), True, "1", None):
        with pytest.raises(ValueError, match=r"lr must be a finite number >= 0, got"):
            config.check_positive("lr", bad, allow_zero=True)


def test_check_choice_lists_the_choices():
    assert config.check_choice("noise", "ou", ("ou", "gaussian")) == "ou"
    with pytest.raises(ValueError, match=r"unknown noise 'pink'; choose from ou, gaussian"):
        config.check_choice("noise", "pink", ("ou", "gaussian"))


# -- Config base -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CONFIGS)
def test_config_round_trips_through_a_dict(name):
    cfg = CONFIGS[name]
    data = cfg.to_dict()
    assert all(not isinstance(v, tuple) for v in data.values())  # JSON-ready: tuples became lists
    assert type(cfg).from_dict(data) == cfg


@pytest.mark.parametrize("name", CONFIGS)
def test_from_dict_refuses_unknown_fields(name):
    cfg = CONFIGS[name]
    data = {**cfg.to_dict(), "learning_rate_typo": 1.0}
    with pytest.raises(ValueError, match=rf"unknown {name} fields: \['learning_rate_typo'\]"):
        type(cfg).from_dict(data)
    with pytest.raises(ValueError, match=rf"{name} needs a dict, got list"):
        type(cfg).from_dict([1, 2])


@pytest.mark.parametrize("name", CONFIGS)
def test_replace_refuses_unknown_fields_and_keeps_the_checks(name):
    cfg = CONFIGS[name]
    with pytest.raises(ValueError, match=rf"unknown {name} fields: \['nope'\]"):
        cfg.replace(nope=1)
    field = next(f.name for f in dataclasses.fields(cfg) if isinstance(getattr(cfg, f.name), int)
                 and not isinstance(getattr(cfg, f.name), bool))
    with pytest.raises(ValueError, match=field):
        cfg.replace(**{field: -5})  # __post_init__ runs again


def test_configs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError, match="cannot assign to field 'gamma'"):
        DDPGConfig().gamma = 0.5


# -- defaults against the paper ---------------------------------------------------------------------

def test_ddpg_defaults_are_the_papers_table():
    cfg = DDPGConfig()
    assert cfg.buffer_size == paper.value("ddpg_buffer_size") == 1e6
    assert cfg.batch_size == paper.value("ddpg_batch_size")
    assert cfg.gamma == paper.value("ddpg_gamma")
    assert cfg.tau == paper.value("ddpg_tau")
    assert cfg.actor_lr == paper.value("ddpg_actor_lr")
    assert cfg.critic_lr == paper.value("ddpg_critic_lr")
    assert cfg.total_steps == paper.value("ddpg_epochs")  # "5e4 training epochs", read as steps
    assert isinstance(cfg.buffer_size, int) and isinstance(cfg.total_steps, int)


def test_dkrc_defaults_are_the_papers_values():
    cfg = DKRCConfig()
    assert cfg.lift_dim == paper.value("dkrc_lift_dim")
    assert cfg.epochs == paper.value("dkrc_epochs")
    assert cfg.n_transitions == paper.value("dkrc_samples")
    # the faithful method: no state in the lift, the paper's one-step loss only
    assert not cfg.keep_state and cfg.pred_steps == 1 and cfg.pred_weight == 0.0


def test_paper_profile_uses_the_papers_budgets():
    P = profiles.get_profile("paper")
    assert P.dkrc_transitions == paper.value("dkrc_samples")
    assert P.dkrc_epochs == paper.value("dkrc_epochs")
    assert P.ddpg_steps == paper.value("ddpg_epochs")


# -- each config's own checks -------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, match", [
    ("lift_dim", 0, "lift_dim must be an integer >= 1"),
    ("epochs", -1, "epochs must be an integer >= 1"),
    ("batch_size", 2.5, "batch_size must be an integer"),
    ("hidden", (8, 0), "hidden must be an integer >= 1"),
    ("val_fraction", 1.0, r"val_fraction must be in \(0, 1\)"),
    ("val_fraction", 0.0, "val_fraction must be a finite number > 0"),
    ("lr", 0.0, "lr must be a finite number > 0"),
    ("recon_weight", -1.0, "recon_weight must be a finite number >= 0"),
    ("starts", "x", "unknown starts 'x'; choose from uniform, reset"),
    ("n_transitions", 20, "n_transitions must cover at least two episodes"),
])
def test_dkrc_config_refuses_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        DKRCConfig(**{field: value})


@pytest.mark.parametrize("field, value, match", [
    ("total_steps", 0, "total_steps must be an integer >= 1"),
    ("gamma", 1.0, r"gamma must be in \(0, 1\)"),
    ("tau", 0.0, "tau must be a finite number > 0"),
    ("tau", 1.5, r"tau in \(0, 1\]"),
    ("noise", "pink", "unknown noise 'pink'"),
    ("critic_lr", -1.0, "critic_lr must be a finite number > 0"),
    ("learning_starts", -1, "learning_starts must be an integer >= 0"),
    ("hidden", (16, True), "hidden must be an integer"),
])
def test_ddpg_config_refuses_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        DDPGConfig(**{field: value})


@pytest.mark.parametrize("field, value, match", [
    ("total_steps", 0, "total_steps must be an integer >= 1"),
    ("gamma", 0.0, "gamma must be a finite number > 0"),
    ("noise_std", -0.1, "noise_std must be a finite number >= 0"),
    ("net_arch", (8, 0), "net_arch must be an integer >= 1"),
    ("train_freq", 0, "train_freq must be an integer >= 1"),
])
def test_sb3_config_refuses_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        SB3Config(**{field: value})


@pytest.mark.parametrize("field, value, match", [
    ("dkrc_epochs", 0, "dkrc_epochs must be an integer >= 1"),
    ("dp_grid", (61,), r"dp_grid must be \(angles, velocities\)"),
    ("dp_grid", (61, 1), "dp_grid must be an integer >= 2"),
    ("dp_actions", 1, "dp_actions must be an integer >= 2"),
    ("deployment_games", 0, "deployment_games must be an integer >= 1"),
])
def test_profile_refuses_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        profiles.get_profile("quick").replace(**{field: value})


def test_sb3_config_names_its_hidden_widths_like_ddpg():
    assert SB3Config(net_arch=(8, 4)).hidden == (8, 4)
    assert SB3Config().noise_std == 0.1  # rl-zoo's value, in SB3's scaled action space
