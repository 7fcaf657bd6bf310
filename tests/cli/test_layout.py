"""The package's folders import only downwards: no module of a folder imports from a folder or module listed after
that folder in DEVELOPING.md's layout (so no circle between folders), lazy imports inside functions included."""

import ast
import re

from conftest import ROOT

SRC = ROOT / "src" / "flexbase"


def layout_order() -> dict[str, int]:
    """Folder or top-level module name (``loop``, ``files``) -> its place in DEVELOPING.md's layout."""
    text = (ROOT / "DEVELOPING.md").read_text()
    block = text.split("\n## Layout", 1)[1].split("\n\n", 1)[0]
    entries = re.findall(r"^ {6}([\w./]+(?:, [\w./]+)*)  ", block, re.M)
    return {name.rstrip("/").removesuffix(".py"): i for i, entry in enumerate(entries) for name in entry.split(", ")}


def upward_imports(src, order) -> list[str]:
    """Every import in a folder's module of ``src`` of something listed after that folder: ``path:line: a -> b``."""
    found = []
    for path in sorted(src.rglob("*.py")):
        parts = path.relative_to(src).parts
        if len(parts) == 1:  # a top-level module (cli.py, __init__.py): not in a folder
            continue
        package = list(parts[:-1])
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[:len(package) - node.level + 1]
                targets = [base + node.module.split(".")] if node.module else [base + [a.name] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module.split(".")[0] == "flexbase":
                targets = [node.module.split(".")[1:]]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1:] for a in node.names if a.name.split(".")[0] == "flexbase"]
            else:
                continue
            for target in targets:  # the package's own metadata (``from .. import __version__``) is no folder
                if target and not target[0].startswith("__") and target[0] != parts[0] \
                        and order.get(target[0], len(order)) > order[parts[0]]:
                    found.append(f"{path.relative_to(src).as_posix()}:{node.lineno}: {parts[0]} -> "
                                 + ".".join(target))
    return found


def test_every_folder_is_in_the_layout():
    order = layout_order()
    folders = {p.name for p in SRC.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders <= order.keys(), folders - order.keys()
    assert order["robots"] < order["dynamics"] < order["loop"] < order["results"] < order["analysis"] < order["cli"]


def test_no_folder_imports_from_one_listed_after_it():
    assert upward_imports(SRC, layout_order()) == []


def test_an_upward_import_is_found(tmp_path):
    """The check itself: a lazy ``from ..results.io import ...`` in loop/ is reported, one downwards is not."""
    (tmp_path / "loop").mkdir()
    (tmp_path / "loop" / "scenario.py").write_text(
        "from ..files import read_toml\nfrom .paths import PATH_TYPES\n\n\n"
        "def f():\n    from ..results.io import read_csv\n    from .. import analysis\n")
    assert upward_imports(tmp_path, layout_order()) == ["loop/scenario.py:6: loop -> results.io",
                                                        "loop/scenario.py:7: loop -> analysis"]
