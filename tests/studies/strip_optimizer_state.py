"""Empty the optimizer moments of stable-baselines3 model zips, keeping the weights.

A model zip holds the policy's weights (``policy.pth``) and each optimizer's state
(``*optimizer*.pth``: Adam's two moments per parameter, twice the weights' size). Acting
needs only the weights; the moments matter only to continue training. This rewrites each
optimizer member with its ``param_groups`` (learning rate, betas...) and an empty
``state``, which SB3 loads as a fresh Adam; every other member is copied byte for byte::

    python tests/studies/strip_optimizer_state.py planners/models/sac_SCurve-v0.zip

It then checks that the model loads and that ``policy.pth`` is unchanged.
"""

from __future__ import annotations

import argparse
import io
import sys
import zipfile
from pathlib import Path


def strip(path: Path) -> tuple[int, int]:
    """Rewrite ``path`` in place; returns (bytes before, bytes after)."""
    import torch

    before = path.stat().st_size
    with zipfile.ZipFile(path) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for info, data in members:
            if "optimizer" in info.filename:
                state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)
                state["state"] = {}
                buf = io.BytesIO()
                torch.save(state, buf)
                data = buf.getvalue()
            z.writestr(info, data)
    path.write_bytes(out.getvalue())
    with zipfile.ZipFile(path) as z:
        weights = next(data for info, data in members if info.filename == "policy.pth")
        assert z.read("policy.pth") == weights
    return before, path.stat().st_size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("zips", nargs="+", type=Path)
    args = parser.parse_args(argv)
    from stable_baselines3.common.save_util import load_from_zip_file

    for path in args.zips:
        before, after = strip(path)
        load_from_zip_file(path, device="cpu")
        print(f"{path}: {before} -> {after} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
