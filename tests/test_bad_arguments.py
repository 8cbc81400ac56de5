"""Every command's options are validated: a bad value exits 2 with a message that names
the option (or the value) and writes nothing; a missing or unreadable input file exits 3.

Errors of hacaudit's own checks are one line starting with ``error:``; errors that
typer catches itself (a value of the wrong type, an unknown choice) are its usual
usage message. Neither ever shows a traceback.
"""

from __future__ import annotations

import shutil

import pytest
from hacaudit_cli.main import app
from typer.testing import CliRunner

runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory, short_run):
    root = tmp_path_factory.mktemp("bad_args")
    shutil.copytree(short_run.folder, root / "run")  # a real run folder, checked below to stay unchanged
    (root / "syntax.toml").write_text("[hac\nH = 3\n")
    (root / "unknown_key.toml").write_text("[hac]\nno_such_key = 3\n")
    (root / "wrong_type.toml").write_text('[hac]\nH = "twenty"\n')
    (root / "code.toml").write_text('teacher = __import__("os").system("touch pwned")\n')
    return root


# (arguments, exit code, a word the message must contain); {root} is the fixture's folder.
CASES = [
    # train
    ("train --steps -5 --out {root}/new", 2, "max_env_steps"),
    ("train --max-wall 0 --out {root}/new", 2, "max_wall_s"),
    ("train --threads 0 --out {root}/new", 2, "torch_threads"),
    ("train --eval-episodes 0 --out {root}/new", 2, "episodes"),
    ("train --set hac.H=0 --out {root}/new", 2, "H"),
    ("train --set no_such_field=1 --out {root}/new", 2, "no_such_field"),
    ("train --set hac.H=abc --out {root}/new", 2, "hac.H"),
    ("train --set hac.H --out {root}/new", 2, "key.path=value"),
    ("train --set resume_every_episodes=-1 --out {root}/new", 2, "resume_every_episodes"),
    ("train --env NoSuchEnv-v9 --out {root}/new", 2, "NoSuchEnv-v9"),
    ("train --teacher no_such_module_xyz:act --out {root}/new", 2, "no_such_module_xyz"),
    ("train --teacher sb3:{root}/missing.zip --out {root}/new", 2, "missing.zip"),
    ("train --config {root}/missing.toml --out {root}/new", 2, "missing.toml"),
    ("train --config {root}/syntax.toml --out {root}/new", 2, "syntax.toml"),
    ("train --config {root}/unknown_key.toml --out {root}/new", 2, "no_such_key"),
    ("train --config {root}/wrong_type.toml --out {root}/new", 2, "H"),
    ("train --config {root}/code.toml --out {root}/new", 2, "code.toml"),
    ("train --seed abc --out {root}/new", 2, "seed"),
    ("train --resume {root}/run --seed 3", 2, "--seed"),
    ("train --resume {root}/missing", 2, "missing"),
    # eval
    ("eval {root}/run/checkpoint.pt --episodes 0", 2, "episodes"),
    ("eval {root}/run/missing.pt", 3, "missing.pt"),
    ("eval {root}/run/checkpoint.pt --seed-offset -1", 2, "seed offset"),
    ("eval {root}/run/checkpoint.pt --episodes 1 --out {root}/run/eval.mcap", 2, "--overwrite"),
    # explain
    ("explain {root}/run/checkpoint.pt --state a,b", 2, "state"),
    ("explain {root}/run/checkpoint.pt --state 0.1", 2, "state"),
    ("explain {root}/run/checkpoint.pt --state -0.5,0 --goals 0", 2, "goals"),
    # config
    ("config show NoSuchEnv-v9", 2, "NoSuchEnv-v9"),
    # report / check / compare
    ("report {root}/run/missing.mcap", 3, "missing.mcap"),
    ("report {root}/run/eval.mcap --format yaml", 2, "yaml"),
    ("report {root}/run/eval.mcap --probe {root}/run/missing.mcap", 3, "missing.mcap"),
    ("check {root}/run/eval.mcap --min-reach-rate 1.5", 2, "min-reach-rate"),
    ("check {root}/run/eval.mcap --min-reach-rate -0.1", 2, "min-reach-rate"),
    ("check {root}/run/eval.mcap --min-reach-rate 0.5 --confidence 1.0", 2, "confidence"),
    ("check {root}/run/eval.mcap --min-reach-rate 0.5 --max-drop 0.1", 2, "--baseline"),
    ("check {root}/run/eval.mcap --min-reach-rate 0.5 --baseline {root}/missing.json --max-drop 0.1", 3, "missing.json"),
    ("compare {root}/run/eval.mcap {root}/run/missing.mcap", 3, "missing.mcap"),
    # probe
    ("probe {root}/run/eval.mcap {root}/run/checkpoint.pt --samples 0", 2, "samples"),
    ("probe {root}/run/eval.mcap {root}/run/checkpoint.pt --noise abc", 2, "noise"),
    ("probe {root}/run/eval.mcap {root}/run/checkpoint.pt --noise -1", 2, "noise"),
    # view
    ("view {root}/run/eval.mcap --episodes x-y", 2, "episodes"),
    ("view {root}/run/eval.mcap --save {root}/a.rrd --spawn", 2, "--save"),
    ("view {root}/run/eval.mcap --save {root}/run/eval.mcap", 2, "--overwrite"),
    ("view {root}/run/missing.mcap --save {root}/b.rrd", 3, "missing.mcap"),
]


@pytest.mark.parametrize("line, code, word", CASES, ids=[c[0].split(" {root}")[0] + f"|{i}" for i, c in enumerate(CASES)])
def test_bad_argument(files, line, code, word):
    before = sorted(p.name for p in files.rglob("*"))
    args = line.format(root=files).split()
    r = runner.invoke(app, args)
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    if args[0] == "check" and r.stdout:  # check's verdict line comes first, whatever fails
        assert r.stdout.startswith("FAIL: not checked") and "\n" not in r.stdout.strip(), r.stdout
    else:
        assert r.stdout == "", r.stdout
    text = r.stderr.strip()
    assert word.lower() in text.lower(), text
    if text.startswith("error:"):
        assert "\n" not in text, text
    else:  # typer's own usage error
        assert "Usage:" in text or "Invalid value" in text or "No such option" in text, text
    assert sorted(p.name for p in files.rglob("*")) == before  # nothing written
    assert not (files / "pwned").exists()
