"""Controllers by name, trained or loaded (dkrc_lib.registry)."""

import json
import re

import numpy as np
import pytest

from dkrc_lib import artifacts, envs, recipes, registry, trained
from dkrc_lib.control import local, policies
from dkrc_lib.control.lqr import dlqr
from dkrc_lib.evaluate import rollouts
from dkrc_lib.learn import dkrc
from dkrc_lib.models import theta_zoh
from dkrc_lib.models.costs import STATE_Q, TORQUE_R


def _zero_torque(obs):
    return np.zeros(1, dtype=np.float32)


def test_names_are_the_books():
    assert registry.names() == ["dkrc-faithful-mpc", "dkrc-faithful-lqr", "dkrc-state-kept-mpc",
                                "dkrc-state-kept-lqr", "dkrc-mpc", "dkrc-mpc-kalman", "dkrc-linear-mpc",
                                "dkrc-local-mpc", "el-mpc", "el-lqr", "optimal", "ddpg", "sb3-ddpg", "sb3-ddpg-paper",
                                "lander-dkrc-faithful-mpc",
                                "lander-dkrc-mpc", "lander-dkrc-linear-mpc", "lander-heuristic", "lander-ddpg",
                                "lander-sb3"]
    learned = {n for n in registry.names() if registry.CONTROLLERS[n].learned}
    assert learned == {"dkrc-faithful-mpc", "dkrc-faithful-lqr", "dkrc-state-kept-mpc", "dkrc-state-kept-lqr",
                       "dkrc-mpc", "dkrc-mpc-kalman", "dkrc-linear-mpc", "dkrc-local-mpc", "ddpg", "sb3-ddpg",
                       "sb3-ddpg-paper", "lander-dkrc-faithful-mpc", "lander-dkrc-mpc", "lander-dkrc-linear-mpc", "lander-ddpg",
                       "lander-sb3"}
    assert set(registry.names("lander")) == {n for n in registry.names() if n.startswith("lander-")}
    assert set(registry.names("pendulum")) | set(registry.names("lander")) == set(registry.names())
    with pytest.raises(ValueError, match="unknown system 'cartpole'"):
        registry.names("cartpole")


def test_no_description_claims_a_best_variant():
    assert not [d for d in registry.describe().values() if "best" in d or "my-label" in d]


def test_load_refuses_unknown_names_profiles_and_bad_seeds():
    with pytest.raises(ValueError, match="unknown controller 'dkrc-magic'; choose from dkrc-faithful-mpc"):
        registry.load("dkrc-magic")
    with pytest.raises(ValueError, match="unknown profile 'huge'"):
        registry.load("el-mpc", profile="huge")
    with pytest.raises(ValueError, match="seed must be an integer >= 0, got -1"):
        registry.load("el-mpc", seed=-1)
    with pytest.raises(ValueError, match="unknown DKRC variant 'bilinear'; choose from faithful, state-kept"):
        recipes.dkrc_config("bilinear", "quick")


def test_artifact_stems_and_files(data_dir):
    stem = trained.model_stem("dkrc-state-kept", "quick", 3)
    assert stem.parent == data_dir / "artifacts" / "quick"
    assert re.fullmatch(r"dkrc-state-kept-seed3-[0-9a-f]{12}", stem.name)
    assert registry.controller_artifacts("el-lqr", "quick", 0) == []
    faithful = trained.model_stem("dkrc-faithful", "quick", 1)
    assert registry.controller_artifacts("dkrc-faithful-lqr", "quick", 1) == [
        faithful.with_suffix(".json"), faithful.with_suffix(".safetensors")]
    assert registry.controller_artifacts("dkrc-faithful-mpc", "quick", 1)[0] == faithful.with_suffix(".json")
    assert registry.controller_artifacts("sb3-ddpg", "quick", 0)[0].name.startswith("sb3-ddpg-seed0-")
    assert trained.model_stem("dkrc-faithful", "quick", 0) != trained.model_stem("dkrc-faithful", "quick", 1)
    # a setting equal to the default is the default model; another is another model
    assert trained.model_stem("dkrc-faithful", "quick", 0, {"lift_dim": 8}) == trained.model_stem("dkrc-faithful", "quick", 0)
    assert trained.model_stem("dkrc-faithful", "quick", 0, {"lift_dim": 4}) != trained.model_stem("dkrc-faithful", "quick", 0)
    with pytest.raises(ValueError, match="unknown model 'ppo'"):
        trained.model_stem("ppo", "quick", 0)
    with pytest.raises(ValueError, match="model ddpg takes no setting 'lift_dim'"):
        trained.model_stem("ddpg", "quick", 0, {"lift_dim": 4})


def test_configs_follow_the_profile():
    faithful, kept = recipes.dkrc_config("faithful", "quick"), recipes.dkrc_config("state-kept", "quick")
    assert faithful == dkrc.DKRCConfig(n_transitions=400, epochs=3)
    assert kept == faithful.replace(keep_state=True, pred_steps=10, pred_weight=1.0)
    assert recipes.dkrc_config("faithful", "paper") == dkrc.DKRCConfig()  # the paper's scale is the default
    d = recipes.ddpg_config("quick")
    assert d.total_steps == 600 and d.learning_starts == 300 and (d.eval_every, d.eval_games) == (200, 2)
    paper_ddpg = recipes.ddpg_config("paper")
    assert paper_ddpg.learning_starts == 1_000 and (paper_ddpg.eval_every, paper_ddpg.eval_games) == (5_000, 5)
    s = recipes.sb3_config("paper")
    assert s.total_steps == 20_000 and s.learning_starts == 10_000


def test_el_lqr_is_the_lqr_of_the_theta_zoh():
    c = registry.load("el-lqr", "quick")
    K, _, _ = dlqr(*theta_zoh(), STATE_Q, TORQUE_R)
    assert isinstance(c, policies.AngleLQR) and c.name == "el-lqr"
    np.testing.assert_allclose(c.K, K)
    assert c.act(envs.state_to_obs(0.01, -0.02))[0] == pytest.approx(-(K[0, 0] * 0.01 - K[0, 1] * 0.02), rel=1e-5)


@pytest.mark.parametrize("name", ["el-lqr", "el-mpc", "optimal", "dkrc-local-mpc"])
def test_working_controllers_balance_where_zero_torque_falls(name, data_dir):
    start = (0.3, 0.0)
    assert not rollouts.rollout(_zero_torque, *start).success  # the test can tell a controller from none
    c = registry.load(name, "quick", 0)
    tr = rollouts.rollout(c, *start)
    assert tr.success and tr.ret > -10
    assert np.all(np.abs(tr.u) <= 2.0)


def test_the_optimum_swings_up_from_the_bottom():
    tr = rollouts.rollout(registry.load("optimal", "quick"), np.pi, 0.0)
    assert tr.success


def test_lifted_controllers_use_their_variants_model(tiny_profile, data_dir, monkeypatch):
    kept = trained.load_model("dkrc-state-kept", "tiny", 0)
    assert trained.model_files("dkrc-state-kept", "tiny", 0)[1].exists()
    monkeypatch.setattr(dkrc, "train_dkrc", lambda *a, **k: pytest.fail("retrained an existing artifact"))
    for name, cls in (("dkrc-state-kept-mpc", policies.LiftedMPC), ("dkrc-state-kept-lqr", policies.LiftedLQR)):
        c = registry.load(name, "tiny", 0)
        assert isinstance(c, cls) and c.name == name and c.train_samples == 200
        np.testing.assert_array_equal(c.model.A, kept.A)
        assert c.model.cfg.keep_state
    mpc = registry.load("dkrc-state-kept-mpc", "tiny", 0)
    assert mpc.mpc.horizon == policies.MPC_HORIZON
    np.testing.assert_array_equal(mpc.mpc.A, kept.A)


def test_faithful_controllers_train_their_own_model(tiny_profile, data_dir):
    c = registry.load("dkrc-faithful-mpc", "tiny", 1)
    assert not c.model.cfg.keep_state and c.model.seed == 1
    assert trained.model_files("dkrc-faithful", "tiny", 1)[0].exists()
    assert not trained.model_files("dkrc-state-kept", "tiny", 1)[0].exists()


def test_dkrc_local_is_built_on_the_profiles_data(tiny_profile):
    c = registry.load("dkrc-local-mpc", "tiny", 0)
    assert isinstance(c, policies.LocalMPC) and c.cost.name == "angle" and c.train_samples == 200
    data = local.local_dkrc_data("tiny", 0)
    assert c.local.n_samples == data.n == 200 and c.local.k == 128
    np.testing.assert_array_equal(c.local.M_global, local.LocalModel(data, k=128).M_global)


def test_a_corrupt_artifact_is_refused_with_the_hint_to_retrain(tiny_profile, data_dir):
    trained.load_model("dkrc-faithful", "tiny", 0)
    stem = trained.model_stem("dkrc-faithful", "tiny", 0)
    stem.with_suffix(".safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(artifacts.ArtifactError, match=r"(?s)corrupt.*delete .*dkrc-faithful-seed0-\w+\.\* to retrain"):
        trained.load_model("dkrc-faithful", "tiny", 0)


def test_an_artifact_of_another_config_is_refused(tiny_profile, data_dir):
    model = trained.load_model("dkrc-faithful", "tiny", 0)
    other = trained.model_stem("dkrc-faithful", "tiny", 1)
    model.save(other)  # seed 0's model where seed 1's belongs
    with pytest.raises(artifacts.ArtifactError, match=r"(?s)seed is 0.*expected 1.*to retrain"):
        trained.load_model("dkrc-faithful", "tiny", 1)


def test_another_budget_is_another_model(tiny_profile, data_dir, monkeypatch):
    first = trained.model_stem("dkrc-faithful", "tiny", 0)
    from dkrc_lib import profiles

    monkeypatch.setitem(profiles.PROFILES, "tiny", tiny_profile.replace(dkrc_epochs=2))  # same name, other budget
    assert trained.model_stem("dkrc-faithful", "tiny", 0) != first


def test_available_leaves_out_what_cannot_be_built_with_the_reason(monkeypatch):
    real = registry.load

    def load(name, profile, seed=0):
        if name == "dkrc-faithful-lqr":
            raise ValueError("no LQR for this lifted model: not stabilisable")
        return real(name, profile, seed)

    monkeypatch.setattr(registry, "load", load)
    usable, reasons = registry.available(["el-lqr", "dkrc-faithful-lqr"], "quick")
    assert usable == ["el-lqr"]
    assert reasons == {"dkrc-faithful-lqr": "no LQR for this lifted model: not stabilisable"}


def _artifact_contents(folder):
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.suffix == ".safetensors":
            out[path.name] = path.read_bytes()
        elif path.suffix == ".json":
            meta = json.loads(path.read_text())
            meta.pop("train_seconds")  # wall time: the one entry that may differ
            out[path.name] = meta
    return out


def test_training_in_parallel_equals_serial(tiny_profile, tmp_path, monkeypatch):
    results = {}
    for mode, workers in (("serial", 1), ("parallel", 2)):
        folder = tmp_path / mode
        monkeypatch.setenv("DKRC_DATA_DIR", str(folder))
        trained.train_models([("dkrc-faithful", 0), ("dkrc-faithful", 1)], "tiny", workers=workers)
        results[mode] = _artifact_contents(folder)
    names = sorted(results["serial"])
    assert [n.split("-seed")[1][0] for n in names] == ["0", "0", "1", "1"]
    assert results["parallel"] == results["serial"]  # byte-identical tensors, identical metadata
    seed0, seed1 = [n for n in names if n.endswith(".safetensors")]
    assert results["serial"][seed0] != results["serial"][seed1]


def test_training_trains_only_what_is_missing(tiny_profile, data_dir, monkeypatch):
    trained.train_models([("dkrc-faithful", 0)], "tiny", workers=1)
    done = []
    monkeypatch.setattr(trained, "_train_one", lambda args: done.append(args))
    trained.train_models([("dkrc-faithful", 0), ("dkrc-faithful", 1)], "tiny", workers=1)
    assert done == [("dkrc-faithful", "tiny", 1, {})]
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        trained.train_models([("dkrc-faithful", 0)], "tiny", workers=0)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        trained.train_models([("dkrc-faithful", -1)], "tiny")
    with pytest.raises(ValueError, match="unknown model 'dkrc-magic'"):
        trained.train_models([("dkrc-magic", 0)], "tiny")


def test_the_controllers_whose_verdicts_depend_on_seeds_get_more_of_them():
    from dkrc_lib.profiles import get_profile

    paper = get_profile("paper")
    verdict = {n for n, s in registry.CONTROLLERS.items() if s.seeds == "verdict"}
    assert verdict == {"dkrc-mpc", "ddpg", "dkrc-faithful-mpc", "sb3-ddpg"}
    assert registry.seeds_for("dkrc-mpc", paper) == list(range(10)) == registry.seeds_for("ddpg", paper)
    assert registry.seeds_for("sb3-ddpg", paper) == list(range(10))  # the working DKRC's peer: every verdict seed
    assert registry.seeds_for("dkrc-local-mpc", paper) == list(range(5))
    assert paper.verdict_seed_list() == list(range(10))
    assert get_profile("paper-alt-seeds").verdict_seed_list() == list(range(10, 20))
    assert registry.seeds_for("lander-sb3", paper) == list(range(3))  # the lander's reference agents
    assert registry.seeds_for("lander-dkrc-mpc", paper) == list(range(10))
    assert registry.seeds_for("optimal", paper) == [0]
    with pytest.raises(ValueError, match="verdict_seeds"):
        paper.replace(verdict_seeds=0)
    with pytest.raises(ValueError, match="unknown seed group 'many'"):
        paper.seeds("many")


def test_an_evaluation_plays_each_controllers_own_seeds(tiny_profile):
    from dkrc_lib import comparison

    frame, _ = comparison.evaluate_controllers(["dkrc-mpc", "dkrc-local-mpc"], "tiny", episodes=1)
    assert list(zip(frame["controller"], frame["train seed"])) == [
        ("dkrc-mpc", 0), ("dkrc-mpc", 1), ("dkrc-local-mpc", 0)]


def test_the_reading_setting_is_a_word_for_the_controllers_that_read_cos_and_sin(tiny_profile, data_dir):
    raw = registry.load("dkrc-state-kept-mpc", "tiny", 0, {"reading": "raw"})
    assert raw.reading == "raw" and registry.load("dkrc-state-kept-mpc", "tiny", 0).reading == "projected"
    assert registry.load("el-mpc", settings={"reading": "raw"}).reading == "raw"
    with pytest.raises(ValueError, match="unknown reading 'noisy'; choose from projected, raw"):
        registry.check_settings("dkrc-mpc", {"reading": "noisy"})
    with pytest.raises(ValueError, match="takes no setting 'reading'"):  # it always reads on the circle
        registry.check_settings("dkrc-local-mpc", {"reading": "raw"})
    assert {n for n, s in registry.CONTROLLERS.items() if "reading" in s.settings} == {
        "dkrc-faithful-mpc", "dkrc-faithful-lqr", "dkrc-state-kept-mpc", "dkrc-state-kept-lqr", "dkrc-mpc",
        "dkrc-mpc-kalman", "dkrc-linear-mpc", "el-mpc", "ddpg", "sb3-ddpg", "sb3-ddpg-paper"}
