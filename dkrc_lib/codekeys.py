"""Keys of code as the interpreter sees it, following the imports: what a cached result depends on.

A key hashes the syntax tree of each module (``ast``), with its docstrings and comments left out,
so that editing prose changes no key. :meth:`CodeBase.closure` follows a module's imports
(read from its source, wherever in the file they stand) through the package, so the key of a
module covers all of the package's code it can run. The trained models are keyed by their
trainer's closure (:mod:`dkrc_lib.trained`), the evaluation cache by the controller's
(:mod:`dkrc_lib.comparison`), a chapter by the modules its kernel imported
(:mod:`dkrc_lib.book.inputs`). The library's keys also hash the numeric paths in force
(:func:`dkrc_lib.numerics.state`): a model trained on the host's own paths is never taken for
one trained on the pinned ones.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["LIBRARY", "PACKAGES", "CodeBase", "library", "versions"]

LIBRARY = Path(__file__).resolve().parent
"""The folder of this package (``dkrc_lib/``)."""
PACKAGES = ("torch", "numpy", "gymnasium", "box2d", "stable_baselines3", "safetensors")
"""The installed packages whose versions decide what a training run produces."""


def _strip_prose(tree: ast.AST) -> ast.AST:
    """Drop every statement that is a bare string (docstrings, attribute docstrings)."""
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            kept = [s for s in body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)
                                            and isinstance(s.value.value, str))]
            node.body = kept or [ast.Pass()]
    return tree


class CodeBase:
    """The modules of one package on disk (default: this library), their keys and their imports."""

    def __init__(self, root: str | Path = LIBRARY, salt: str = ""):
        self.root = Path(root).resolve()
        self.salt = salt
        self.package = self.root.name
        self._parsed: dict = {}

    def path(self, module: str) -> Path:
        """The file of a module of the package (``pkg.a.b`` -> ``a/b.py`` or ``a/b/__init__.py``).

        Raises
        ------
        ValueError
            If the package has no such module.
        """
        parts = module.split(".")
        if parts[0] != self.package:
            raise ValueError(f"{module!r} is not a module of {self.package}")
        base = self.root.joinpath(*parts[1:])
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file():
                return candidate
        raise ValueError(f"{self.package} has no module {module!r}")

    def is_module(self, module: str) -> bool:
        try:
            self.path(module)
            return True
        except ValueError:
            return False

    def _read(self, module: str) -> tuple[str, frozenset]:
        path = self.path(module)
        stat = path.stat()
        stamp = (path, stat.st_mtime_ns, stat.st_size)
        if stamp not in self._parsed:
            tree = ast.parse(path.read_bytes(), filename=str(path))
            imports = self._imports(module, path, tree)
            dump = ast.dump(_strip_prose(tree), annotate_fields=False, include_attributes=False)
            self._parsed[stamp] = (hashlib.sha256(dump.encode()).hexdigest()[:16], frozenset(imports))
        return self._parsed[stamp]

    def source_key(self, module: str) -> str:
        """Hash of one module's syntax tree, docstrings and comments left out."""
        return self._read(module)[0]

    def imports(self, module: str) -> frozenset:
        """The package's modules that ``module`` imports, anywhere in its source (the packages
        above an imported module too: importing it runs their ``__init__``)."""
        return self._read(module)[1]

    def _imports(self, module: str, path: Path, tree: ast.AST) -> set:
        here = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module.split(".") if node.module else []
                if node.level:
                    base = here[: len(here) - node.level + 1] + base
                name = ".".join(base)
                found.add(name)
                found.update(f"{name}.{alias.name}" for alias in node.names)
        out = set()
        for name in found:
            parts = name.split(".")
            if parts[0] != self.package:
                continue
            for i in range(1, len(parts) + 1):  # the module and the packages above it
                if self.is_module(".".join(parts[:i])):
                    out.add(".".join(parts[:i]))
        out.discard(module)
        return out

    def closure(self, modules) -> list[str]:
        """``modules`` and every module of the package they import, directly or not (sorted)."""
        todo, seen = list(modules), set()
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            self.path(name)  # an unknown module is refused
            parts = name.split(".")
            todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # its packages run first
            todo += self.imports(name)
        return sorted(seen)

    def key(self, modules) -> str:
        """Key of the code that ``modules`` can run: their closure's syntax trees (and the salt)."""
        h = hashlib.sha256(self.salt.encode())
        for name in self.closure(modules):
            h.update(f"{name}={self.source_key(name)}\n".encode())
        return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def library() -> CodeBase:
    """This library as a :class:`CodeBase` salted with the numeric paths in force (one per process;
    it re-reads a file whose time stamp changed)."""
    from .numerics import state

    return CodeBase(LIBRARY, salt=state())


@lru_cache(maxsize=1)
def versions() -> str:
    """The versions of the :data:`PACKAGES`, one string (``torch==2.13.0+cpu;numpy==...``)."""
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for package in PACKAGES:
        try:
            out.append(f"{package}=={version(package)}")
        except PackageNotFoundError:
            out.append(f"{package} missing")
    return ";".join(out)
