"""The import layering of docs/architecture.md, read from every module's imports (top-level and
inside functions): commands -> pipeline -> stage, pipeline -> log, and never back up.

- A stage package (and the shared modules beside it) imports neither the log layer, the stage
  runners, the bench, nor the commands: stages work on numpy arrays and dataclasses.
- The log layer imports no stage runner, bench or command (its deprecated aliases of the old
  ``mipcli.log.pipeline`` paths forward by name, without an import statement).
- The stage runners import no command and no bench (the bench drives them).
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MIPCLI = REPO / "mipcli"
LOG, PIPELINE, BENCH, COMMANDS, CLI = "mipcli.log", "mipcli.pipeline", "mipcli.bench", "mipcli.commands", "mipcli.cli"
ORCHESTRATION = {"log", "pipeline", "bench", "cli", "__init__", "_moved"}


def _module_name(path: Path) -> str:
    if path.is_relative_to(REPO / "commands"):
        parts = ("mipcli", "commands", *path.relative_to(REPO / "commands").with_suffix("").parts)
    else:
        parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(p for p in parts if p != "__init__")


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; relative imports resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base]) if base else ".".join(up)
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
    return out


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _files(*folders: Path) -> list[Path]:
    return sorted(p for folder in folders for p in (folder.rglob("*.py") if folder.is_dir() else [folder]))


def _stage_files() -> list[Path]:
    return [p for p in MIPCLI.iterdir() if p.name not in {f"{n}.py" for n in ORCHESTRATION} and p.name not in ORCHESTRATION
            and (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").is_file()))]


def _violations(files: list[Path], forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    for path in _files(*files):
        for name in sorted(_imports(path)):
            if any(_under(name, f) for f in forbidden):
                bad.append(f"{path.relative_to(REPO)} imports {name}")
    return bad


def test_the_stage_packages_are_the_ones_the_architecture_names():
    names = {p.stem for p in _stage_files()}
    assert {"awareness", "baselines", "flow", "metrics", "perception", "planning", "report", "sim", "tracking",
            "types", "robot", "geometry", "tf", "timing", "config", "scratch"} <= names
    assert not names & ORCHESTRATION


def test_no_stage_imports_the_log_layer_the_runners_the_bench_or_a_command():
    assert _violations(_stage_files(), (LOG, PIPELINE, BENCH, COMMANDS, CLI)) == []


def test_the_log_layer_imports_no_stage_runner_bench_or_command():
    assert _violations([MIPCLI / "log"], (PIPELINE, BENCH, COMMANDS, CLI)) == []


def test_the_stage_runners_import_no_command_and_no_bench():
    assert _violations([MIPCLI / "pipeline"], (BENCH, COMMANDS, CLI)) == []


def test_every_command_that_runs_a_stage_over_a_log_goes_through_its_runner():
    runners = {p.stem for p in (MIPCLI / "pipeline").glob("*.py")} - {"__init__", "sensor_topics"}
    for name in runners:
        command = REPO / "commands" / f"{name}.py"
        assert command.is_file(), f"mipcli/pipeline/{name}.py has no command module"
        assert f"{PIPELINE}.{name}" in _imports(command), f"commands/{name}.py does not use mipcli.pipeline.{name}"


def test_the_checker_sees_imports_inside_functions(tmp_path):
    probe = MIPCLI / "pipeline" / "score.py"
    assert "mipcli.metrics.score_episode_detailed" in _imports(probe)  # imported inside score_log
    assert _under("mipcli.log.codecs.fast", LOG) and not _under("mipcli.logger", LOG)
