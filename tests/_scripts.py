"""Load a script of ``docs/diagnostics/`` as a module, for the tests of its functions."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

DIAGNOSTICS = Path(__file__).resolve().parents[1] / "docs" / "diagnostics"


def load_diagnostic(name: str) -> ModuleType:
    """``docs/diagnostics/<name>.py`` imported as module ``name``, registered in
    ``sys.modules`` (its dataclasses look their module up there). The folder goes on
    ``sys.path`` too, since one script imports another beside it."""
    if str(DIAGNOSTICS) not in sys.path:
        sys.path.insert(0, str(DIAGNOSTICS))
    spec = importlib.util.spec_from_file_location(name, DIAGNOSTICS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
