"""The layout shows the architecture: ``envs/`` and ``agents/`` import nothing from ``coe_mj``, and each
layer of ``coe_mj`` imports only the layers below it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: a layer may import the ones after it in this list, never one before it
ORDER = ["coe_mj.cli", "coe_mj.experiments", "coe_mj.training", "agents", "envs", "coe_mj.tabular",
         "coe_mj.artifacts", "coe_base"]


def imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def layer(module: str) -> int | None:
    return next((i for i, name in enumerate(ORDER) if module == name or module.startswith(name + ".")), None)


def files():
    for top in ("coe_mj", "agents", "envs", "coe_base"):
        yield from sorted((ROOT / top).rglob("*.py"))


@pytest.mark.parametrize("path", list(files()), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_import_goes_up(path):
    module = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
    own = layer(module)
    if own is None:  # coe_mj/__init__.py: the package's front, which registers the envs
        return
    for imported in imports(path):
        other = layer(imported)
        assert other is None or other >= own, f"{module} imports {imported} from a layer above it"


def test_envs_and_agents_import_nothing_from_coe_mj():
    for top in ("envs", "agents"):
        for path in (ROOT / top).rglob("*.py"):
            bad = [m for m in imports(path) if m == "coe_mj" or m.startswith("coe_mj.")]
            assert not bad, (path, bad)


def test_coe_mj_has_its_layers_as_subpackages():
    for sub in ("tabular", "training", "experiments"):
        assert (ROOT / "coe_mj" / sub / "__init__.py").is_file()
    assert sorted(p.name for p in (ROOT / "coe_mj").glob("*.py")) == ["__init__.py", "artifacts.py", "cli.py"]


def test_scripts_holds_benches_only():
    """``scripts/`` holds the benches, the env pictures and the set-up: a job a user runs is a ``coe-mj``
    subcommand, and the one-off analyses behind the lab notes are at the commit the pages name."""
    from coe_mj.experiments.site import REMOVED_SCRIPTS

    names = {p.name for p in (ROOT / "scripts").iterdir() if p.is_file()}
    assert all(n.startswith("bench_") or n in ("render_env_pictures.py", "setup.sh") for n in names), names
    assert not {f"{n}.py" for n in REMOVED_SCRIPTS} & names
