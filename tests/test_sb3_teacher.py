"""sb3:PATH.zip teachers: real Stable-Baselines3 files, rebuilt from their weights, never unpickled.

The files under tests/data/sb3/ were written by stable-baselines3 2.9.2 itself
(scripts/make_sb3_fixtures.py), each with the actions SB3 gives with
``model.predict(obs, deterministic=True)`` on a fixed set of observations. The
tests need no SB3: they compare hacaudit's actor with those stored actions
(and, where SB3 is installed, with SB3 live). tests/sb3_mutants.py makes the
damaged variants of the mutated-zip suite.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import sys
import types
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import sb3_mutants
import torch
from cli_helpers import invoke, one_line_error

from hacaudit.errors import ConfigError
from hacaudit.teachers import make_teacher
from hacaudit.teachers.sb3 import _ACTIVATIONS, load_sb3_actor
from hacaudit.teachers.vecnormalize import load_vecnormalize

DATA = Path(__file__).parent / "data" / "sb3"
MANIFEST = json.loads((DATA / "manifest.json").read_text())
FILES = {f["name"]: f for f in MANIFEST["files"]}
LOADS = [n for n, f in FILES.items() if f["expect"] == "load"]
DISCRETE = [n for n, f in FILES.items() if f.get("discrete")]
TOL = 1e-5


def spaces(env_id: str):
    """The spaces of the env a continuous fixture was trained on."""
    env = gym.make(env_id, continuous=True) if env_id == "LunarLander-v3" else gym.make(env_id)
    return env.observation_space, env.action_space


def zip_of(name: str) -> Path:
    return DATA / f"{name}.zip"


def stored(name: str):
    z = np.load(DATA / f"{name}.npz")
    return z["obs"], z["actions"]


def load(name: str, path: Path | None = None, with_stats: bool = True, warn=None):
    f = FILES[name]
    stats = DATA / f["vecnormalize"] if with_stats and f.get("vecnormalize") else None
    return load_sb3_actor(path or zip_of(name), *spaces(f["env_id"]), vecnormalize=stats, warn=warn)


def max_error(actor, name: str) -> float:
    obs, want = stored(name)
    got = np.array([actor(o) for o in obs]).reshape(want.shape)
    return float(np.abs(got - want).max())


class Payload:
    """Unpickling this creates the marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_the_planted_payload_is_live(tmp_path):
    """Unpickling the payload the tests plant does create the marker: the tests below mean something."""
    marker = tmp_path / "pwned"
    pickle.loads(pickle.dumps(Payload(str(marker)))).close()
    assert marker.exists()


def test_the_fixtures_are_sb3_written_and_small():
    assert MANIFEST["stable_baselines3"] == "2.9.2"
    assert len(LOADS) >= 30 and len(DISCRETE) >= 4
    for name in FILES:
        with zipfile.ZipFile(zip_of(name)) as zf:
            assert zf.read("_stable_baselines3_version").decode() == "2.9.2"
    assert sum(p.stat().st_size for p in DATA.iterdir()) < 5_000_000


# --- every real file gives SB3's actions --------------------------------------------------------


@pytest.mark.parametrize("name", LOADS)
def test_real_sb3_file_gives_sb3s_deterministic_actions(name):
    f = FILES[name]
    spec = f"sb3:{zip_of(name)}"
    if f.get("vecnormalize"):
        spec += f"?vecnormalize={DATA / f['vecnormalize']}"
    obs_space, act_space = spaces(f["env_id"])
    env = types.SimpleNamespace(observation_space=obs_space, action_space=act_space)
    warnings = []
    teacher = make_teacher(spec, f["env_id"], env, warn=warnings.append)
    assert teacher.algo == {"SAC": "sac", "TD3": "td3", "DDPG": "td3", "PPO": "ppo", "A2C": "ppo"}[f["algo"]]
    assert max_error(teacher, name) <= TOL
    assert warnings == []


def test_sb3_live_gives_the_stored_actions_and_hacaudits():
    """stable-baselines3 itself (in the dev extra) is asked again (it unpickles: only our own files).
    Outside CI, an install without it skips this test; the stored actions stay the check."""
    try:
        import stable_baselines3 as sb3
    except ImportError:
        msg = "stable-baselines3 is not installed: pip install -c constraints.txt '.[dev]'"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    for name in LOADS:
        f = FILES[name]
        model = getattr(sb3, f["algo"]).load(zip_of(name), device="cpu")
        obs, want = stored(name)
        x = obs
        if f.get("vecnormalize"):
            venv = DummyVecEnv([lambda e=f["env_id"]: gym.make(e, **({"continuous": True} if "Lunar" in e else {}))])
            x = VecNormalize.load(str(DATA / f["vecnormalize"]), venv).normalize_obs(obs)
        live, _ = model.predict(x, deterministic=True)
        np.testing.assert_allclose(live, want, atol=1e-6, err_msg=name)
        assert max_error(load(name), name) <= TOL, name


def test_what_data_says_is_what_makes_the_actions_right():
    """The fields read from ``data`` matter: without each, some real file's actions are off."""
    sde = load("sac_pendulum_sde_clip005_32")
    assert sde.algo == "sac" and sde.clip_mean == 0.05
    sde.clip_mean = 0.0
    assert max_error(sde, "sac_pendulum_sde_clip005_32") > 1e-3
    empty = load("sac_pendulum_sde_empty")  # gSDE and net_arch=[]: only actor.mu.0, as a TD3 actor has
    assert empty.algo == "sac" and empty.hidden == [] and empty.clip_mean == 2.0
    squash = load("ppo_lunarlander_sde_squash")
    assert squash.squash
    squash.squash = False
    assert max_error(squash, "ppo_lunarlander_sde_squash") > 1e-3
    for name in ("sac_mountaincar_elu_16", "a2c_lunarlander_sde_gelu", "ddpg_lunarlander_leakyrelu_24"):
        actor = load(name)
        actor.activation = "ReLU" if actor.activation != "ReLU" else "Tanh"
        assert max_error(actor, name) > 1e-3, name


@pytest.mark.parametrize("name", DISCRETE)
def test_a_discrete_policy_is_refused_even_when_its_size_fits(name):
    """A Discrete(n) policy against an env whose Box actions have n values (and the same observations)."""
    obs, _ = stored(name)
    with zipfile.ZipFile(zip_of(name)) as zf:
        n = int(json.loads(zf.read("data"))["action_space"]["n"])
    env = types.SimpleNamespace(observation_space=gym.spaces.Box(-10, 10, shape=(obs.shape[1],)),
                                action_space=gym.spaces.Box(-1, 1, shape=(n,)))
    with pytest.raises(ConfigError, match=rf"Discrete\({n}\) action space") as e:
        make_teacher(f"sb3:{zip_of(name)}", "X", env)
    assert "\n" not in str(e.value)


def test_numpy_activations_are_torchs():
    x = torch.linspace(-30, 30, 2001, dtype=torch.float64)
    for act_name, fn in _ACTIVATIONS.items():
        want = getattr(torch.nn, act_name)()(x).numpy()
        np.testing.assert_allclose(fn(x.numpy()), want, rtol=1e-9, atol=1e-12, err_msg=act_name)


def test_the_wrong_env_is_refused_in_one_line():
    obs_space, act_space = spaces("Pendulum-v1")
    wide = gym.spaces.Box(-1, 1, shape=(4,))
    with pytest.raises(ConfigError, match="observations of shape"):
        load_sb3_actor(zip_of("sac_pendulum_64-64"), wide, act_space)
    with pytest.raises(ConfigError, match="acts in the box"):
        load_sb3_actor(zip_of("sac_pendulum_64-64"), obs_space, gym.spaces.Box(-1, 1, shape=(1,)))
    with pytest.raises(ConfigError, match="outputs 1 action values, the env takes 2"):
        load_sb3_actor(zip_of("sac_pendulum_64-64"), obs_space, gym.spaces.Box(-2, 2, shape=(2,)))


def test_bad_paths_and_options_name_the_problem(tmp_path):
    obs_space, act_space = spaces("Pendulum-v1")
    env = types.SimpleNamespace(observation_space=obs_space, action_space=act_space)
    not_zip = tmp_path / "model.zip"
    not_zip.write_bytes(b"hello")
    cases = [
        (f"sb3:{tmp_path / 'missing.zip'}", "no such file"),
        (f"sb3:{not_zip}", "not a zip archive"),
        (f"sb3:{tmp_path}", "no such file"),
        (f"sb3:{zip_of('ppo_pendulum_vecnormalize')}?normalise=x.pkl", "unknown option"),
        (f"sb3:{zip_of('ppo_pendulum_vecnormalize')}?vecnormalize=", "unknown option"),
        (f"sb3:{zip_of('ppo_pendulum_vecnormalize')}?vecnormalize={tmp_path / 'none.pkl'}", "cannot be read"),
        ("sb3:", "names no file"),
    ]
    for spec, match in cases:
        with pytest.raises(ConfigError, match=match) as e:
            make_teacher(spec, "Pendulum-v1", env)
        assert "\n" not in str(e.value)


# --- VecNormalize statistics ------------------------------------------------------------------


TRAINED_PLAIN = ["sac_pendulum_64-64", "td3_pendulum_32-32", "ddpg_pendulum_elu_32", "sac_mountaincar_sde_32",
                 "sac_lunarlander_tanh_32-32", "sac_lunarlander_sde_64-64", "ppo_pendulum_default",
                 "a2c_pendulum_default", "ppo_pendulum_sde", "ppo_lunarlander_64-64"]
VECNORM = [n for n, f in FILES.items() if f.get("vecnormalize")]


@pytest.mark.parametrize("name", VECNORM)
def test_a_vecnormalize_model_without_its_statistics_warns_in_one_line(name):
    warnings = []
    actor = load(name, with_stats=False, warn=warnings.append)
    assert len(warnings) == 1 and "\n" not in warnings[0] and "?vecnormalize=STATS.pkl" in warnings[0]
    assert max_error(actor, name) > 1e-3  # what the warning is about
    warnings.clear()
    assert max_error(load(name, warn=warnings.append), name) <= TOL and warnings == []


def test_models_trained_without_vecnormalize_load_without_a_warning():
    for name in TRAINED_PLAIN:
        warnings = []
        load(name, warn=warnings.append)
        assert warnings == [], name


def test_the_statistics_are_read_as_data():
    stats = load_vecnormalize(DATA / FILES["ppo_pendulum_vecnormalize"]["vecnormalize"])
    assert stats.mean.shape == (3,) and np.all(stats.var > 0) and stats.norm_obs and stats.clip_obs == 10.0


class _FakeModules:
    """Classes named as SB3's, so that pickle writes their globals, without SB3."""

    NAMES = {"stable_baselines3.common.vec_env.vec_normalize": "VecNormalize",
             "stable_baselines3.common.running_mean_std": "RunningMeanStd"}

    def __enter__(self):
        # pickle imports a class's module by its dotted name, so its parent packages must be
        # importable too: where SB3 is not installed, they are made empty here.
        parents = {".".join(m.split(".")[:i]) for m in self.NAMES for i in range(1, m.count(".") + 1)}
        self.saved = {m: sys.modules.get(m) for m in (*self.NAMES, *parents)}
        for name in sorted(parents):
            if name not in sys.modules:
                sys.modules[name] = types.ModuleType(name)
        made = {}
        for module, cls_name in self.NAMES.items():
            mod = types.ModuleType(module)
            cls = type(cls_name, (), {"__module__": module})
            setattr(mod, cls_name, cls)
            sys.modules[module] = mod
            made[cls_name] = cls
        return made

    def __exit__(self, *exc):
        for module, old in self.saved.items():
            if old is None:
                sys.modules.pop(module, None)
            else:
                sys.modules[module] = old


def evil_statistics(marker: Path) -> dict[str, bytes]:
    """VecNormalize files that run code when unpickled, each in another way."""
    import os

    class System:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    class Exec:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w')",))

    class ViaGetattr:
        def __reduce__(self):
            return (getattr, (np.ndarray, "tofile"))

    out = {"bare-payload": pickle.dumps(Payload(str(marker))), "os-system": pickle.dumps(System()),
           "exec": pickle.dumps(Exec()), "getattr": pickle.dumps(ViaGetattr()),
           "numpy-load": pickle.dumps(np.load)}
    with _FakeModules() as fake:
        for tag, planted in (("in-obs-rms-mean", Payload(str(marker))), ("in-clip-obs", System())):
            rms = fake["RunningMeanStd"]()
            rms.__dict__.update(mean=planted if tag.endswith("mean") else np.zeros(3), var=np.ones(3), count=1.0)
            vn = fake["VecNormalize"]()
            vn.__dict__.update(obs_rms=rms, clip_obs=planted if tag.endswith("obs") else 10.0,
                               epsilon=1e-8, norm_obs=True)
            out[tag] = pickle.dumps(vn)
    return out


def test_a_planted_vecnormalize_payload_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned"
    obs_space, act_space = spaces("Pendulum-v1")
    for tag, blob in evil_statistics(marker).items():
        stats = tmp_path / f"{tag}.pkl"
        stats.write_bytes(blob)
        with pytest.raises(ConfigError, match="is refused: it refers to") as e:
            load_sb3_actor(zip_of("ppo_pendulum_vecnormalize"), obs_space, act_space, vecnormalize=stats)
        assert "\n" not in str(e.value), tag
        assert not marker.exists(), tag


def test_a_well_formed_vecnormalize_pickle_made_without_sb3_is_read(tmp_path):
    """The same fake classes with honest contents: the restricted reader gets the statistics."""
    with _FakeModules() as fake:
        rms = fake["RunningMeanStd"]()
        rms.__dict__.update(mean=np.array([1.0, 2.0, 3.0]), var=np.array([4.0, 9.0, 16.0]), count=5.0)
        vn = fake["VecNormalize"]()
        vn.__dict__.update(obs_rms=rms, clip_obs=5.0, epsilon=0.0, norm_obs=True)
        blob = pickle.dumps(vn)
    path = tmp_path / "vn.pkl"
    path.write_bytes(blob)
    stats = load_vecnormalize(path)
    assert stats.mean.tolist() == [1.0, 2.0, 3.0] and stats.var.tolist() == [4.0, 9.0, 16.0]
    obs_space, act_space = spaces("Pendulum-v1")
    actor = load_sb3_actor(zip_of("ppo_pendulum_vecnormalize"), obs_space, act_space, vecnormalize=path)
    plain = load("ppo_pendulum_vecnormalize", with_stats=False)
    obs = np.array([3.0, 8.0, 100.0])  # normalised: (1, 2, clipped to 5)
    np.testing.assert_allclose(actor(obs), plain(np.array([1.0, 2.0, 5.0])), atol=1e-12)


def test_damaged_statistics_are_one_line_errors(tmp_path):
    real = (DATA / FILES["ppo_pendulum_vecnormalize"]["vecnormalize"]).read_bytes()
    obs_space, act_space = spaces("MountainCarContinuous-v0")
    variants = {f"cut{c}": real[:c] for c in range(0, len(real), 97)}
    variants.update({"text": b"hello", "json": b"{}", "list-pickle": pickle.dumps([1, 2])})
    rng = np.random.default_rng(0)
    for i in range(40):
        b = bytearray(real)
        b[rng.integers(len(b))] ^= 1 << int(rng.integers(8))
        variants[f"flip{i}"] = bytes(b)
    refused = 0
    for tag, blob in variants.items():
        path = tmp_path / f"{tag}.pkl"
        path.write_bytes(blob)
        try:  # the Pendulum statistics against MountainCar's 2 values: refused even when intact
            load_sb3_actor(zip_of("sac_mountaincar_vecnormalize"), obs_space, act_space, vecnormalize=path)
        except ConfigError as e:
            assert "\n" not in str(e), tag
            refused += 1
    assert refused == len(variants)


# --- planted payloads in the model file -------------------------------------------------------


def test_payloads_in_data_and_other_members_do_not_run(tmp_path):
    marker = tmp_path / "pwned"
    name = "sac_mountaincar_vecnormalize"
    blob = zip_of(name).read_bytes()
    evil = base64.b64encode(pickle.dumps(Payload(str(marker)))).decode()
    zf = zipfile.ZipFile(io.BytesIO(blob))
    data = json.loads(zf.read("data"))
    planted = 0
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = evil
            planted += 1
    torch_evil = io.BytesIO()
    torch.save({"x": Payload(str(marker))}, torch_evil)
    others = {n: torch_evil.getvalue() for n in zf.namelist() if n.endswith(".pth") and n != "policy.pth"}
    path = tmp_path / "evil.zip"
    path.write_bytes(sb3_mutants.rezip(blob, {"data": json.dumps(data).encode(), **others}))
    warnings = []
    actor = load(name, path=path, warn=warnings.append)
    assert planted >= 8 and len(others) >= 3
    assert max_error(actor, name) <= TOL
    assert not marker.exists()


def test_a_payload_inside_policy_pth_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned"
    blob = io.BytesIO()
    torch.save({"actor.mu.weight": Payload(str(marker))}, blob)
    path = tmp_path / "evil.zip"
    path.write_bytes(sb3_mutants.rezip(zip_of("sac_pendulum_64-64").read_bytes(), {"policy.pth": blob.getvalue()}))
    with pytest.raises(ConfigError, match="weights only") as e:
        load("sac_pendulum_64-64", path=path)
    assert "\n" not in str(e.value)
    assert not marker.exists()


# --- the mutated-zip suite ----------------------------------------------------------------------


BASES = ["sac_pendulum_sde_empty", "td3_pendulum_32-32", "ppo_lunarlander_sde_squash", "a2c_mountaincar_elu_16"]


@pytest.mark.parametrize("seed,name", list(enumerate(BASES)))
def test_every_mutated_zip_loads_intact_or_is_one_line_config_error(tmp_path, seed, name):
    """Damage that hits what the loader reads is a one-line ConfigError; never another exception."""
    mutants = sb3_mutants.all_mutants(zip_of(name).read_bytes(), seed)
    counts = {"refused": 0, "loaded": 0}
    for tag, blob, must_refuse in mutants:
        path = tmp_path / "m.zip"
        path.write_bytes(blob)
        try:
            actor = load(name, path=path)
        except ConfigError as e:
            assert "\n" not in str(e) and str(e), tag
            counts["refused"] += 1
            continue
        assert not must_refuse, f"{tag} loaded"
        assert max_error(actor, name) <= TOL, tag
        counts["loaded"] += 1
    assert len(mutants) > 250
    assert counts["refused"] > 200 and counts["loaded"] > 5, counts


CLI_CASES = {  # mutant tag -> what the one line says
    "data-cd-crc": "Bad CRC-32 for file 'data'",
    "stored-policy.pth-flip0": "Bad CRC-32 for file 'policy.pth'",
    "deflated-policy.pth-flip1": "damaged zip archive",
    "eocd-offset+1": "damaged zip archive",
    "cut-half": "covers only a part of the file (cut short",
    "policy.pth-a-directory": "no policy.pth file (as a directory)",
    "data-with-directory-attributes": "not a plain file",
    "data-garbage": "not JSON",
    "data-list": "not a JSON object",
    "policy.pth-missing": "no policy.pth file",
    "state-transposed": "a layer has weight (3, 64) and bias (64,)",
}


def test_mutated_zips_on_the_command_line_exit_2_with_one_line_and_write_nothing(tmp_path):
    name = "sac_pendulum_64-64"
    blob = zip_of(name).read_bytes()
    mutants = {tag: b for tag, b, _ in sb3_mutants.all_mutants(blob, 0)}
    mutants["cut-half"] = blob[: len(blob) // 2]
    cases = [(f"sb3:{tmp_path / 'in' / (tag + '.zip')}", match, mutants[tag]) for tag, match in CLI_CASES.items()]
    (tmp_path / "in").mkdir()
    for spec, _, blob in cases:
        Path(spec[4:]).write_bytes(blob)
    marker = tmp_path / "in" / "pwned"
    (tmp_path / "in" / "evil.pkl").write_bytes(evil_statistics(marker)["os-system"])
    cases += [
        (f"sb3:{zip_of('ppo_lunarlander_discrete')}", "Discrete(4) action space", None),
        (f"sb3:{zip_of('sac_pendulum_64-64')}?vecnormalize={tmp_path / 'in' / 'evil.pkl'}", "is refused", None),
    ]
    env = {"sac": "Pendulum-v1", "ppo_lunarlander": "LunarLander-v3"}
    before = sorted(p.name for p in (tmp_path / "in").iterdir())
    for spec, match, _ in cases:
        out = tmp_path / "run"
        env_id = env["ppo_lunarlander"] if "lunarlander" in spec else env["sac"]
        r = invoke("train", "--env", env_id, "--teacher", spec, "--out", out, "-q")
        assert r.exit_code == 2, (spec, r.output)
        assert one_line_error(r) and match in r.stderr, (spec, r.stderr)
        assert not out.exists(), spec
    assert sorted(p.name for p in (tmp_path / "in").iterdir()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_a_real_sb3_teacher_trains_and_warns_in_one_line_without_its_statistics(tmp_path):
    """Through the CLI: the VecNormalize model without its statistics trains, with one warning line."""
    name = "ppo_pendulum_vecnormalize"
    r = invoke("train", "--env", "Pendulum-v1", "--teacher", f"sb3:{zip_of(name)}", "--steps", 200,
               "--eval-episodes", 1, "--out", tmp_path / "run", "-q")
    assert r.exit_code == 0, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning:") and "?vecnormalize=STATS.pkl" in lines[0]
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
    spec = f"sb3:{zip_of(name)}?vecnormalize={DATA / FILES[name]['vecnormalize']}"
    r = invoke("train", "--env", "Pendulum-v1", "--teacher", spec, "--steps", 200, "--eval-episodes", 1,
               "--out", tmp_path / "run2", "-q")
    assert r.exit_code == 0 and r.stderr.strip() == "", r.output


def test_arrays_pickled_by_numpy_1_resolve_to_numpys_own_functions():
    """A statistics file written under numpy 1.x names numpy.core, which numpy 2 calls numpy._core."""
    from hacaudit.teachers.vecnormalize import _numpy_function

    core = np._core.multiarray if hasattr(np, "_core") else np.core.multiarray
    for module in ("numpy.core.multiarray", "numpy._core.multiarray"):
        assert _numpy_function(module, "_reconstruct") is core._reconstruct


EXAMPLE = Path(__file__).parents[1] / "examples" / "teachers" / "lunarlander_sac.zip"


def test_the_shipped_lunarlander_teacher_lands_its_recorded_held_out_episodes():
    """examples/teachers/lunarlander_sac.zip (benchmarks/train_sb3_teacher.py), loaded as
    ``--teacher sb3:PATH`` loads it, gives the returns its JSON records on the first
    held-out episodes, exactly (they were measured in the portable numerics, the suite's)."""
    info = json.loads(EXAMPLE.with_suffix(".json").read_text())
    assert EXAMPLE.stat().st_size == info["size_bytes"] < 5_000_000
    assert len(info["returns"]) == info["episodes"] == 100
    assert info["mean_return"] == pytest.approx(sum(info["returns"]) / 100)
    env = gym.make("LunarLander-v3", continuous=True)
    act = make_teacher(f"sb3:{EXAMPLE}", "LunarLander-v3", env)
    first = int(info["held_out_seeds"].split("..")[0])
    for i in range(3):
        obs, _ = env.reset(seed=first + i)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += float(r)
            done = term or trunc
        assert total == info["returns"][i], i
