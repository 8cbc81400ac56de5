"""The layering rules, read from every module's imports (module level and inside functions):

* the algorithm's rooms (envs, agent, algo, teachers, replay, numerics) never import the
  recording, the audit, the viewer, the runs, persistence, sinks or the command layer: they
  emit events and do no I/O;
* persistence (checkpoints, resume states) and the sinks never import the runs, the
  recording, the audit or the viewer: runs use them, not the other way round;
* the algorithm registry and the config load no torch (checked in a subprocess), so that
  reading a config or a log's algorithm name stays light;
* nothing under ``hacaudit/`` imports the command layer (``hacaudit_cli``);
* the audit never imports torch, the agent, the algorithm's loops, checkpoints or the runs
  (the sensitivity probe, which must run the policy, lives in the runs, beside the code that
  builds agents); of ``hacaudit.algo`` it reads only the registry's names and the rule of a
  solved run, both without torch;
* the audit's sub-rooms import one way: the engine none of the others; the renderers the
  engine; the gate and the multi-run results the engine and the renderers; none of them the
  room's own ``__init__`` (which re-exports them), and every audit module lies in one;
* the env modules import neither config nor the viewer (both read them), and no module
  outside ``hacaudit/envs/`` writes a built-in env's id: they look it up in the registry.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "hacaudit"
ALGORITHM = ("hacaudit.envs", "hacaudit.agent", "hacaudit.algo", "hacaudit.teachers", "hacaudit.replay",
             "hacaudit.numerics")
IO_AND_UP = ("hacaudit.recording", "hacaudit.audit", "hacaudit.viz", "hacaudit.runs", "hacaudit.persist",
             "hacaudit.sinks", "hacaudit_cli")
BELOW_RUNS = ("hacaudit.persist", "hacaudit.sinks")
ABOVE_PERSIST = ("hacaudit.runs", "hacaudit.recording", "hacaudit.audit", "hacaudit.viz")
AUDIT_MAY_NOT = ("torch", "hacaudit.agent", "hacaudit.algo", "hacaudit.persist", "hacaudit.runs",
                 "hacaudit.teachers")
#: What the audit may read of ``hacaudit.algo``: the algorithms' names (run lines, curves), a
#: table with no torch. (The rule of a solved run is ``hacaudit.solved``'s, below both.)
AUDIT_MAY_USE = ("hacaudit.algo.registry",)
#: The audit's sub-rooms, and the ones each may import.
AUDIT_ROOMS = {
    "hacaudit.audit.engine": (),
    "hacaudit.audit.render": ("hacaudit.audit.engine",),
    "hacaudit.audit.gate": ("hacaudit.audit.engine", "hacaudit.audit.render"),
    "hacaudit.audit.results": ("hacaudit.audit.engine", "hacaudit.audit.render"),
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports, relative imports resolved."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return out


MODULES = {module_name(p): imports_of(p) for p in sorted(ROOT.rglob("*.py"))}


def within(name: str, rooms: tuple[str, ...]) -> bool:
    return any(name == r or name.startswith(r + ".") for r in rooms)


def test_the_rules_see_every_module():
    assert {"hacaudit.runs.training", "hacaudit.audit.engine.report", "hacaudit.agent.learner", "hacaudit.numerics"} <= set(MODULES)
    assert "torch" in MODULES["hacaudit.agent.learner"]  # the reader does find imports


@pytest.mark.parametrize("module", [m for m in MODULES if within(m, ALGORITHM)])
def test_the_algorithm_does_no_io(module):
    bad = sorted(i for i in MODULES[module] if within(i, IO_AND_UP))
    assert not bad, f"{module} imports {bad}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_the_library_never_imports_the_command_layer(module):
    assert not any(within(i, ("hacaudit_cli",)) for i in MODULES[module]), module


AUDIT_MODULES = [m for m in MODULES if within(m, ("hacaudit.audit",))]


@pytest.mark.parametrize("module", AUDIT_MODULES)
def test_the_audit_reads_logs_without_torch(module):
    bad = sorted(i for i in MODULES[module] if within(i, AUDIT_MAY_NOT) and not within(i, AUDIT_MAY_USE))
    assert not bad, f"{module} imports {bad}"


def test_the_audit_s_whole_room_loads_no_torch():
    """Every audit module imported in one interpreter (the algo modules it may read with them):
    torch, the agent and the runs stay out of ``sys.modules``."""
    import subprocess
    import sys

    code = (f"import importlib, sys\nfor m in {sorted(AUDIT_MODULES)!r}: importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m == 'torch' or m.startswith(('hacaudit.agent', 'hacaudit.runs'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _room(module: str) -> str | None:
    return next((r for r in AUDIT_ROOMS if within(module, (r,))), None)


def sub_room_breaches(module: str, imports: set[str]) -> list[str]:
    """What ``module`` of the audit breaks of the sub-rooms' rule: lying in none of them, or
    importing an audit module outside its own sub-room and the ones it may import."""
    room = _room(module)
    if room is None:
        return [f"{module} lies in none of the audit's sub-rooms {sorted(AUDIT_ROOMS)}"]
    allowed = (room, *AUDIT_ROOMS[room])
    return sorted(i for i in imports if within(i, ("hacaudit.audit",)) and not within(i, allowed))


@pytest.mark.parametrize("module", [m for m in AUDIT_MODULES if m != "hacaudit.audit"])
def test_the_audit_s_sub_rooms_import_one_way(module):
    """Each audit module lies in a sub-room and imports only its own and the ones below it:
    the engine nothing else of the audit; the renderers the engine; the gate and the results
    the engine and the renderers (never ``hacaudit.audit`` itself, which re-exports them)."""
    bad = sub_room_breaches(module, MODULES[module])
    assert not bad, f"{module} imports {bad}"


def test_the_sub_room_rule_sees_an_arrow_back_up():
    """The rule flags an arrow back up (the engine importing a renderer, the gate the
    results, a renderer the room's ``__init__``) and a module outside the sub-rooms, and lets
    the allowed directions pass; the probe lies beside the code that builds agents."""
    assert sub_room_breaches("hacaudit.audit.engine.aggregate", {"hacaudit.audit.render.text"}) == [
        "hacaudit.audit.render.text"]
    assert sub_room_breaches("hacaudit.audit.gate.checks", {"hacaudit.audit.results.runs.RunSummary"}) != []
    assert sub_room_breaches("hacaudit.audit.render.html", {"hacaudit.audit", "hacaudit.audit.engine.tables"}) == [
        "hacaudit.audit"]
    assert sub_room_breaches("hacaudit.audit.probe", set()) != []
    assert sub_room_breaches("hacaudit.audit.results.section", {
        "hacaudit.audit.engine.aggregate", "hacaudit.audit.render.text", "hacaudit.audit.results.seeds"}) == []
    assert "hacaudit.audit.engine.report" in MODULES["hacaudit.audit.render.text"]  # the reader finds them
    assert "hacaudit.runs.setup" in MODULES["hacaudit.runs.probe"]  # the probe builds an agent
    assert not [m for m in MODULES if m.rpartition(".")[2] in ("probe", "picker") and within(m, ("hacaudit.audit",))]


# --------------------------------------------------------------------------- envs
ENVS_MAY_NOT = ("hacaudit.config", "hacaudit.viz")


@pytest.mark.parametrize("module", [m for m in MODULES if within(m, ("hacaudit.envs",))])
def test_envs_hold_data_not_the_rooms_that_read_it(module):
    """The env modules describe an env (its scene as plain data): config and viz read them."""
    bad = sorted(i for i in MODULES[module] if within(i, ENVS_MAY_NOT))
    assert not bad, f"{module} imports {bad}"


CLI = ROOT.parent / "cli"


def _docstrings(tree: ast.AST) -> set[int]:
    """The ``id`` of every docstring's node in ``tree`` (module, class and function ones)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                found.add(id(first.value))
    return found


def env_ids_written(source: str, ids: set[str], docstrings: bool) -> list[tuple[int, str]]:
    """(line, id) of each built-in env id that a string of ``source`` holds, anywhere in it
    (f-strings' parts included); docstrings only where ``docstrings``."""
    tree = ast.parse(source)
    skip = set() if docstrings else _docstrings(tree)
    return [(node.lineno, i) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip
            for i in sorted(ids) if i in node.value]


def test_no_env_id_is_written_outside_the_env_modules():
    """Config, teachers, viewer and the command layer look an env up in the registry; none
    names one: no string outside ``hacaudit/envs/`` holds a built-in env's id. In ``cli/``
    this counts docstrings too (they are the commands' help and examples, which take the
    ids from hacaudit.envs.ids); the library's docstrings may name one."""
    from hacaudit.envs.registry import ALIASES, BUILTIN

    ids = set(BUILTIN) | set(ALIASES)
    found = []
    for path in sorted([*ROOT.rglob("*.py"), *CLI.rglob("*.py")]):
        if path.is_relative_to(ROOT) and within(module_name(path), ("hacaudit.envs",)):
            continue
        for line, i in env_ids_written(path.read_text(encoding="utf-8"), ids, docstrings=path.is_relative_to(CLI)):
            found.append(f"{module_name(path)}:{line} {i!r}")
    assert not found, found


def test_the_env_id_rule_sees_ids_in_help_texts_and_f_strings():
    """The rule's reader finds an id inside a longer string, an f-string and a docstring (and
    leaves a library's docstring alone)."""
    source = ('def f(env="Pendulum-v1 or other"):\n'
              '    """Example: hacaudit train --env LunarLander-v3"""\n'
              '    return f"default: MountainCarContinuous-v0 {env}"\n')
    ids = {"Pendulum-v1", "LunarLander-v3", "MountainCarContinuous-v0"}
    assert env_ids_written(source, ids, docstrings=True) == [
        (1, "Pendulum-v1"), (2, "LunarLander-v3"), (3, "MountainCarContinuous-v0")]
    assert [i for _, i in env_ids_written(source, ids, docstrings=False)] == ["Pendulum-v1", "MountainCarContinuous-v0"]


def test_the_ids_module_imports_nothing_and_is_the_registry_s():
    """hacaudit.envs.ids, which the command layer reads without the library, holds the ids the
    env modules declare (in the registry's order), and the config's default env."""
    from hacaudit.config import TrainConfig
    from hacaudit.envs import ids
    from hacaudit.envs.registry import ALIASES, BUILTIN

    assert not MODULES["hacaudit.envs.ids"]
    assert ids.BUILTIN == tuple(BUILTIN) and ids.DEFAULT == TrainConfig().env.env_id
    assert ALIASES == dict.fromkeys(ids.LUNAR_LANDER_ALIASES, ids.LUNAR_LANDER)
    for name in ("mountain_car", "lunar_lander", "pendulum"):
        assert "hacaudit.envs.ids" in MODULES[f"hacaudit.envs.{name}"], name


def test_the_help_texts_name_the_built_in_envs():
    """What the command layer's help texts and examples say, once filled in: the ids
    hacaudit.envs.ids holds (and no placeholder left)."""
    from cli_helpers import invoke

    from hacaudit.envs import ids

    train = invoke("train", "--help").output
    assert f"--env {ids.MOUNTAIN_CAR} --teacher" in train and f"--env {ids.LUNAR_LANDER} --preset" in train
    shown = " ".join(invoke("config", "show", "--help").output.split())
    assert f"For a built-in env ({', '.join(ids.BUILTIN)})" in shown and f"show {ids.PENDULUM} >" in shown
    assert f"--env {ids.MOUNTAIN_CAR} --algo" in invoke("sweep", "--help").output
    for args in (("train",), ("config", "show"), ("sweep",)):
        assert "{" not in invoke(*args, "--help").output, args


@pytest.mark.parametrize("module", [m for m in MODULES if within(m, BELOW_RUNS)])
def test_persistence_and_sinks_sit_below_the_runs(module):
    bad = sorted(i for i in MODULES[module] if within(i, ABOVE_PERSIST))
    assert not bad, f"{module} imports {bad}"


def test_the_registry_and_the_config_load_no_torch():
    import subprocess
    import sys

    code = "import sys, hacaudit.config, hacaudit.algo.registry; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


# --------------------------------------------------------------------------- one owner per fact
PACKAGES = {module_name(p) for p in ROOT.rglob("__init__.py")}


def closure(name: str) -> set[str]:
    """Every hacaudit module ``name`` imports, directly or through others (a package's
    ``__init__``, which Python runs first whatever is imported from it, is not followed)."""
    seen, todo = set(), [name]
    while todo:
        for i in MODULES.get(todo.pop(), ()):
            if i in MODULES and i not in seen and i not in PACKAGES:
                seen.add(i)
                todo.append(i)
    return seen


def test_the_mcap_format_facts_have_one_home():
    """hacaudit.recording.format holds the magic, the opcodes, the metadata names, the step clock
    and the episode index's encoding; it imports no other recording module, and the reader
    never imports the writer (through any module), so the two form no circle: only the
    writer's resume path reads a log, through the reader."""
    fmt = "hacaudit.recording.format"
    assert not [i for i in MODULES[fmt] if within(i, ("hacaudit",))], MODULES[fmt]
    assert "hacaudit.recording.writer" not in closure("hacaudit.recording.reader")
    for m in ("hacaudit.recording.reader", "hacaudit.recording.writer", "hacaudit.recording.chunks",
              "hacaudit.recording.episodes", "hacaudit.recording.prefix"):
        assert fmt in MODULES[m], m
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if module_name(path) == fmt:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, bytes) and node.value.startswith(b"\x89MCAP"):
                found.append(f"{module_name(path)}:{node.lineno}")
            if isinstance(node, ast.Constant) and node.value in ("hacaudit.episodes", "hacaudit.resumed"):
                found.append(f"{module_name(path)}:{node.lineno} {node.value!r}")
    assert not found, found


#: Vectorised kernels that apply the reach test inline, one goal dim at a time, for speed:
#: the in-order plan chain (plan_goals) and the audit's per-dim break finder (metrics).
REACH_KERNELS = ("hacaudit.envs.plan_goals", "hacaudit.audit.engine.metrics")


def _is_abs_of_difference(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "abs"
            and len(node.args) == 1 and isinstance(node.args[0], ast.BinOp) and isinstance(node.args[0].op, ast.Sub))


def test_the_goal_arithmetic_has_one_public_home():
    """The reach test, the threshold distance (lead) and the plan-end rule are written once, in
    hacaudit.envs.goals, which exports them and imports nothing of hacaudit's: no other module
    compares or divides ``np.abs(a - b)`` by thresholds (the named kernels aside)."""
    goals = "hacaudit.envs.goals"
    import hacaudit.envs.goals as g

    assert not [i for i in MODULES[goals] if within(i, ("hacaudit",))], MODULES[goals]
    public = {n for n, v in vars(g).items() if callable(v) and not n.startswith("_") and v.__module__ == goals}
    assert public <= set(g.__all__) and {"goal_reached", "dims_reached", "lead", "plan_end"} <= public
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        name = module_name(path)
        if name == goals or name in REACH_KERNELS:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Compare) and _is_abs_of_difference(node.left)
                    and "thr" in ast.unparse(node.comparators[0])):
                found.append(f"{name}:{node.lineno} reach test")
            if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Div, ast.Mult)) and _is_abs_of_difference(node.left):
                found.append(f"{name}:{node.lineno} threshold distance")
    assert not found, found
    for user in ("hacaudit.episode_record", "hacaudit.algo.hac_general", "hacaudit.agent.hierarchy",
                 "hacaudit.audit.engine.verify", "hacaudit.viz.send"):
        assert goals in MODULES[user], user


@pytest.mark.parametrize("module", ["hacaudit.recording.api", "hacaudit.episode_record"])
def test_the_recording_api_needs_no_agent_of_ours(module):
    """An outside agent is recorded without torch, hacaudit's agent, trainer or runs."""
    bad = sorted(i for i in closure(module) | MODULES[module]
                 if within(i, ("torch", "hacaudit.agent", "hacaudit.algo.hac", "hacaudit.runs", "hacaudit.persist")))
    assert not bad, f"{module} imports {bad}"
