"""The designs shipped with safegrasp, found by name: ``load_design("paper_stationary")``.

The repository keeps them in ``designs/`` (with ``designs/README.md``, the
schema); a wheel installs the same files as package data in
``safegrasp/designs/``.  :func:`shipped_designs` lists them from the installed
package, or, in a source checkout (an editable install), from the
repository's ``designs/``.  A design is given by its path, or by the name of a
shipped one (``paper_stationary`` or ``paper_stationary.toml``); a path that
exists always wins over a shipped name.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["designs_directory", "shipped_designs", "resolve_design", "describe"]

_PACKAGE = Path(__file__).resolve().parents[1]


def designs_directory() -> Path | None:
    """Where the shipped designs are: the package's ``designs/`` or, in a checkout, the repository's."""
    installed = Path(str(resources.files("safegrasp") / "designs"))
    if installed.is_dir():
        return installed
    checkout = _PACKAGE.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / "designs").is_dir():
        return checkout / "designs"
    return None


def shipped_designs() -> dict[str, Path]:
    """``{name: path}`` of every shipped design, sorted by name (``name`` is the file's stem)."""
    d = designs_directory()
    if d is None:
        return {}
    return {p.stem: p for p in sorted(d.glob("*.toml"))}


def resolve_design(name_or_path: str | Path) -> Path:
    """The file of a design given by path or by a shipped design's name.

    An existing path is returned as it is (a directory too: the caller says
    what is wrong with it).  Otherwise a bare name (no directory part, with or
    without ``.toml``) of a shipped design gives that design's file; anything
    else is returned unchanged, for the caller to report as missing.
    """
    p = Path(name_or_path)
    if p.exists() or len(p.parts) != 1:
        return p
    stem = p.name[:-5] if p.name.endswith(".toml") else p.name
    return shipped_designs().get(stem, p)


def describe(path: Path, limit: int = 110) -> str:
    """One line about a design: the first sentence of the comment it starts with (empty if none)."""
    words = []
    for line in path.read_text(encoding="utf-8").splitlines():
        s = line.strip()
        if not s.startswith("#") or (words and not s.lstrip("#").strip()):
            break
        words += s.lstrip("#").split()
    text = " ".join(words)
    end = text.find(". ")
    text = text[: end + 1] if end >= 0 else text
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."
