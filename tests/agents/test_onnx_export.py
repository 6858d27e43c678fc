"""`cobot7 export onnx` and cobot7_agents.actor: the ONNX graph (run with onnxruntime) and the
plain description's numpy evaluation equal SB3's predict(deterministic=True), VecNormalize first."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("onnxruntime")

from cobot7_env.errors import Cobot7ValueError

from .common import LINE, REACH, SHORT

REACH_KW = {"control": "task", "max_episode_steps": SHORT}
LINE_KW = {"control": "residual", "max_episode_steps": SHORT}
N_FAST = 400  # observations per untrained model (about 0.5 s of env steps)


def _vecnorm(env_id, kwargs, seed, clip_obs=2.0):
    """A VecNormalize with made-up statistics (clip_obs small, so that clipping happens)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import cobot7_env.envs  # noqa: F401

    vn = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **kwargs)]), clip_obs=clip_obs, norm_reward=False)
    rng = np.random.default_rng(seed)
    for rms in (vn.obs_rms.values() if isinstance(vn.obs_rms, dict) else [vn.obs_rms]):
        rms.mean = rng.normal(0, 0.3, rms.mean.shape)
        rms.var = rng.uniform(0.01, 2.0, rms.var.shape)
    vn.training = False
    return vn


def _model(algo, env_id, kwargs, **policy_kwargs):
    import gymnasium as gym
    import sb3_contrib
    import stable_baselines3 as sb3

    import cobot7_env.envs  # noqa: F401

    cls = getattr(sb3, algo, None) or getattr(sb3_contrib, algo)
    env = gym.make(env_id, **kwargs)
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    extra = {"learning_starts": 0} if algo != "PPO" else {}
    return cls(policy, env, seed=3, device="cpu", policy_kwargs=policy_kwargs or None, **extra)


def _compare(model, vecnorm, env_id, kwargs, n=N_FAST):
    """(ONNX vs SB3, numpy description vs SB3) largest differences on n observations."""
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe

    actor = describe(model, vecnorm)
    obs = ox.collect_observations(env_id, kwargs, n, seed=5)
    flat = ox.flatten(actor.layout, obs)
    want = ox.sb3_actions(model, vecnorm, obs)
    sess = ox.session(ox.build_model(actor).SerializeToString())
    got = sess.run(["action"], {"obs": flat})[0]
    single = sess.run(["action"], {"obs": flat[:1]})[0]  # batch 1 too
    assert got.shape == want.shape == (n, actor.action_size) and got.dtype == np.float32
    assert np.median(np.ptp(want, axis=0)) > 1e-3  # the actions vary: the comparison means something
    np.testing.assert_allclose(single, ox.sb3_actions(model, vecnorm, obs[:1]), atol=1e-6, rtol=0)
    return float(np.max(np.abs(got - want))), float(np.max(np.abs(actor(flat) - want)))


@pytest.mark.parametrize("algo", ["SAC", "TD3", "TQC"])
def test_off_policy_actors_with_the_goal_error_extractor_and_dict_vecnormalize(algo):
    from cobot7_agents.extractors import GoalErrorExtractor

    model = _model(algo, REACH, REACH_KW, net_arch=[32, 32], features_extractor_class=GoalErrorExtractor,
                   features_extractor_kwargs={"error_scale": 0.02})
    onnx_err, numpy_err = _compare(model, _vecnorm(REACH, REACH_KW, 1), REACH, REACH_KW)
    assert onnx_err <= 1e-6 and numpy_err <= 1e-6


def test_ppo_mean_with_box_vecnormalize_and_clipping():
    model = _model("PPO", LINE, LINE_KW, net_arch=[32, 32], log_std_init=-1.0)
    import torch

    with torch.no_grad():  # a large last layer: some means leave [-1, 1] and are clipped
        model.policy.action_net.weight.normal_(0.0, 0.1, generator=torch.Generator().manual_seed(1))
    vn = _vecnorm(LINE, LINE_KW, 2)
    onnx_err, numpy_err = _compare(model, vn, LINE, LINE_KW)
    assert onnx_err <= 1e-6 and numpy_err <= 1e-6
    from cobot7_agents import onnx_export as ox

    acts = ox.sb3_actions(model, vn, ox.collect_observations(LINE, LINE_KW, 100, seed=5))
    assert (np.abs(acts) == 1.0).any()  # the clip stage was exercised


def test_crossq_batch_renorm_in_evaluation_mode():
    import torch

    model = _model("CrossQ", LINE, LINE_KW, net_arch=[32, 32])  # CrossQ has no MultiInputPolicy
    rng = torch.Generator().manual_seed(0)
    for m in model.policy.actor.modules():  # running statistics other than the initial 0 and 1
        if type(m).__name__ == "BatchRenorm1d":
            m.ra_mean.copy_(torch.randn(m.num_features, generator=rng) * 0.5)
            m.ra_var.copy_(torch.rand(m.num_features, generator=rng) + 0.2)
            m.scale.data.copy_(torch.rand(m.num_features, generator=rng) + 0.5)
    model.policy.set_training_mode(False)
    onnx_err, numpy_err = _compare(model, None, LINE, LINE_KW)
    assert onnx_err <= 1e-6 and numpy_err <= 1e-6


def test_unsupported_policies_are_one_line_errors_naming_what_is():
    import gymnasium as gym
    import stable_baselines3 as sb3
    import torch.nn as nn

    from cobot7_agents.actor import describe

    with pytest.raises(Cobot7ValueError, match=r"^layer LeakyReLU: not exportable; supported: feed-forward \(MLP\) "
                       r"policies of SAC, TD3, PPO, TQC, CrossQ .*layers Linear, ReLU, Tanh, BatchRenorm1d\)$"):
        describe(_model("SAC", REACH, REACH_KW, activation_fn=nn.LeakyReLU))
    with pytest.raises(Cobot7ValueError, match=r"^algorithm A2C: not exportable"):
        describe(sb3.A2C("MlpPolicy", gym.make(LINE, **LINE_KW), device="cpu"))
    with pytest.raises(Cobot7ValueError, match=r"^policy SACPolicy with use_sde"):
        describe(sb3.SAC("MlpPolicy", gym.make(LINE, **LINE_KW), use_sde=True, device="cpu"))


def _export(run, tmp_path, *extra):
    from cobot7_env.cli import main

    out = tmp_path / f"{run.name}.onnx"
    return main(["export", "onnx", "--run", str(run), "--out", str(out), *extra]), out


@pytest.mark.slow  # the trained runs
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_export_of_a_trained_run_equals_predict_and_carries_its_metadata(trained, tmp_path, capsys, algo):
    from cobot7_agents import onnx_export as ox

    run = trained[1][algo]
    rc, out = _export(run, tmp_path, "--check", "1500")
    assert rc == 0
    printed = capsys.readouterr().out
    head = f"{out}\nonnxruntime vs SB3 predict on 1500 observations of the run's env: max |diff| "
    assert printed.startswith(head)
    assert float(printed[len(head):].split()[0]) <= 1e-6  # the one-batch difference, the check's bound
    meta = ox.session(out).get_modelmeta().custom_metadata_map
    assert set(meta) == set(ox.METADATA_KEYS)
    cfg = json.loads(json.dumps(__import__("yaml").safe_load((run / "config.yaml").read_text())))
    assert meta["cobot7.config_sha256"] == hashlib.sha256((run / "config.yaml").read_bytes()).hexdigest()
    assert (meta["cobot7.algo"], meta["cobot7.env_id"]) == (algo, cfg["env_id"])
    assert json.loads(meta["cobot7.env_kwargs"]) == cfg["env_kwargs"]
    assert meta["cobot7.control"] == cfg["env_kwargs"]["control"]
    scaling = json.loads(meta["cobot7.action_scaling"])
    assert scaling["output"] == ("clip" if algo == "ppo" else "unscale")
    assert scaling["arm"]["control"] == cfg["env_kwargs"]["control"] and scaling["low"] == [-1.0] * len(scaling["high"])
    from cobot7_env.model import Model

    assert scaling["tau_max"] == Model.default().tau_max.tolist()
    assert (json.loads(meta["cobot7.vecnormalize"]) is None) == (not (run / "vecnormalize.pkl").exists())
    layout = json.loads(meta["cobot7.obs_layout"])
    if algo != "ppo":  # Reach: the Dict's keys in gymnasium's flatten order
        keys = [(e["key"], e["size"]) for e in layout]
        assert keys == [("achieved_goal", 3), ("desired_goal", 3), ("observation", 31)]
    # independently of --check: a fresh episode set (another seed), SB3 as cobot7 bench calls it
    _, model, vecnorm = ox.load_run(run)
    obs = ox.collect_observations(cfg["env_id"], cfg["env_kwargs"], 500, seed=77)
    got = ox.session(out).run(["action"], {"obs": ox.flatten(layout, obs)})[0]
    np.testing.assert_allclose(got, ox.sb3_actions(model, vecnorm, obs), atol=1e-6, rtol=0)


@pytest.mark.slow  # the trained runs
def test_export_defaults_into_the_run_and_refuses_a_bad_check(trained, tmp_path, capsys):
    from cobot7_env.cli import main

    src = trained[1]["sac"]
    assert main(["export", "onnx", "--run", str(src), "--check", "-1"]) == 2
    assert capsys.readouterr().err == ("cobot7 export: error: --check -1: expected a number of observations >= 0 "
                                       "(0: no check)\n")
    assert not (src / "policy.onnx").exists()
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(src, run)
    assert main(["export", "onnx", "--run", str(run), "--check", "0"]) == 0
    assert capsys.readouterr().out == f"{run / 'policy.onnx'}\n"


def test_export_errors_are_one_line(tmp_path, capsys):
    from cobot7_env.cli import main

    assert main(["export", "onnx", "--run", str(tmp_path / "nope")]) == 2
    assert capsys.readouterr().err == (f"cobot7 export: error: --run {tmp_path / 'nope'}: no such run directory "
                                       "(cobot7 train's --out)\n")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.yaml").write_text(f"algo: sac\nenv_id: {REACH}\n")
    assert main(["export", "onnx", "--run", str(tmp_path / "run")]) == 2
    assert "no model.zip: the run has not finished" in capsys.readouterr().err


def test_without_the_onnx_extra_the_error_names_the_pip_command(tmp_path):
    code = """
import sys
class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("onnx", "onnxruntime"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Blocker())
from cobot7_env.cli import main
sys.exit(main(["export", "onnx", "--run", "somewhere"]))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, check=False)
    assert proc.returncode == 2
    assert proc.stderr == ("cobot7 export: error: needs the onnx extra (onnx is not installed): "
                           "pip install 'cobot7-env[onnx]'\n")
