"""`cobot7 export onnx` (cobot7_agents.onnx_export): the ONNX graph, run with onnxruntime, equals
SB3's predict(deterministic=True) after VecNormalize; the file carries its run's metadata; the CLI's
errors are one line."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("onnxruntime")


from cobot7_agents import wrappers  # noqa: E402

from .common import ACTOR_CASES, REACH, actor_case

N_OBS = 400  # observations per untrained model (about 0.5 s of env steps)


@pytest.mark.parametrize("name", ACTOR_CASES)
def test_the_graph_in_onnxruntime_equals_predict(name):
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe

    model, vecnorm, env_id, kwargs = actor_case(name)
    proto = ox.build_model(describe(model, vecnorm), {"cobot7.algo": name})
    assert [o.domain for o in proto.opset_import] == [""] and proto.opset_import[0].version == ox.OPSET
    assert {p.key: p.value for p in proto.metadata_props} == {"cobot7.algo": name}
    sess = ox.session(proto.SerializeToString())
    assert [(i.name, i.type, i.shape) for i in sess.get_inputs()] == [
        ("obs", "tensor(float)", ["batch", int(sum(np.prod(s.shape) for s in _boxes(model.observation_space)))])]
    obs = ox.collect_observations(env_id, kwargs, N_OBS, seed=5)
    flat = ox.flatten(describe(model, vecnorm).layout, obs)
    want = ox.sb3_actions(model, vecnorm, obs)
    assert np.median(np.ptp(want, axis=0)) > 1e-3  # the actions vary: the comparison means something
    got = sess.run(["action"], {"obs": flat})[0]
    assert got.shape == want.shape and got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=1e-6, rtol=0)
    single = np.concatenate([sess.run(["action"], {"obs": flat[i : i + 1]})[0] for i in range(20)])
    np.testing.assert_allclose(single, np.concatenate([ox.sb3_actions(model, vecnorm, [o]) for o in obs[:20]]),
                               atol=1e-6, rtol=0)  # batch 1, as a controller calls it


def _reach_space(kwargs):
    import gymnasium as gym

    env = gym.make(REACH, **kwargs)
    env.close()
    return env.observation_space


def _boxes(space):
    return list(space.spaces.values()) if hasattr(space, "spaces") else [space]


def _export(run, tmp_path, *extra):
    from cobot7_env.cli import main

    out = tmp_path / f"{run.name}.onnx"
    return main(["export", "onnx", "--run", str(run), "--out", str(out), *extra]), out


@pytest.mark.slow  # the trained runs
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo", "tqc", "crossq"])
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
    if algo != "ppo":  # Reach: the Dict's keys in gymnasium's flatten order (CrossQ's too: the same vector)
        keys = [(e["key"], e["size"]) for e in layout]
        assert keys == [("achieved_goal", 3), ("desired_goal", 3), ("observation", 31)]
    # independently of --check: a fresh episode set (another seed), SB3 as cobot7 bench calls it
    _, model, vecnorm = ox.load_run(run)
    obs = ox.collect_observations(cfg["env_id"], cfg["env_kwargs"], 500, seed=77)
    got = ox.session(out).run(["action"], {"obs": ox.flatten(layout, obs)})[0]
    if algo == "crossq":  # trained inside FlattenObservation: SB3 gets the flattened Dict, as cobot7 bench gives it
        assert cfg["env_wrapper"] == "gymnasium.wrappers.FlattenObservation"
        flat = wrappers.observation_fn(cfg["env_wrapper"], _reach_space(cfg["env_kwargs"]))
        obs = [flat(o) for o in obs]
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
