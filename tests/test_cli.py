"""The command layer: exit codes, one-line errors, nothing written on bad input."""

import subprocess
import sys

import torch
from cli_helpers import one_line_error_in_output as one_line_error
from hacaudit_cli.main import app
from typer.testing import CliRunner

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args))


def test_help_lists_commands_and_exit_codes():
    r = invoke("--help")
    assert r.exit_code == 0
    assert "train" in r.output and "eval" in r.output and "Exit codes" in r.output


def test_unknown_env_is_a_usage_error_and_writes_nothing(tmp_path):
    r = invoke("train", "--env", "NoSuchEnv-v9", "--out", str(tmp_path / "run"), "-q")
    assert r.exit_code == 2
    assert one_line_error(r) and "NoSuchEnv-v9" in r.output
    assert not (tmp_path / "run").exists()


def test_missing_teacher_is_a_usage_error_and_writes_nothing(tmp_path):
    r = invoke("train", "--teacher", "no_such_module_xyz:act", "--out", str(tmp_path / "run"), "-q")
    assert r.exit_code == 2 and one_line_error(r) and "no_such_module_xyz" in r.output
    assert not (tmp_path / "run").exists()


def test_impossible_budget_is_a_usage_error(tmp_path):
    r = invoke("train", "--steps", "0", "--out", str(tmp_path / "run"), "-q")
    assert r.exit_code == 2 and one_line_error(r) and "max_env_steps" in r.output
    assert not (tmp_path / "run").exists()


def test_existing_outputs_are_refused_without_overwrite(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "train.mcap").write_bytes(b"precious")
    r = invoke("train", "--steps", "50", "--out", str(run_dir), "-q")
    assert r.exit_code == 2 and one_line_error(r) and "--overwrite" in r.output
    assert (run_dir / "train.mcap").read_bytes() == b"precious"


def test_eval_of_a_file_that_is_not_a_checkpoint_exits_3(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    r = invoke("eval", str(bad), "--episodes", "1", "-q")
    assert r.exit_code == 3 and one_line_error(r)
    r = invoke("eval", str(tmp_path / "missing.pt"), "-q")
    assert r.exit_code == 3 and one_line_error(r)


class Payload:
    """Unpickling this would create a marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_planted_pickle_payload_does_not_run(tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save({"format": "hacaudit-checkpoint", "version": 1, "x": Payload(str(marker))}, evil)
    r = invoke("eval", str(evil), "--episodes", "1", "-q")
    assert r.exit_code == 3 and one_line_error(r)
    assert not marker.exists()


def test_console_script_runs_as_a_module():
    r = subprocess.run([sys.executable, "-m", "hacaudit_cli.main", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "train" in r.stdout
