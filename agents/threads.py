"""torch's thread count wherever the kit trains or evaluates: one helper, one rule.

SB3 on this kit's small MLPs (64x64) is dominated by per-call overhead, and torch's default
intra-op threads (one per core) only add hand-offs: a plain SB3 PPO run on
`dwo_env.vector_env.make_sb3_vec_env` ran many times slower with torch's default threads than
with ``torch.set_num_threads(1)`` on the 2-core dev machine (issue 19;
``benchmarks/bench_train.py`` prints the ratio on yours). So the kit runs
torch single-threaded unless told otherwise:

1. an explicit ``torch_threads=k`` ([`agents.train.train`][agents.train.train], `torch_threads`) wins;
2. else the environment variable ``DWO_TORCH_THREADS=k`` (``DWO_TORCH_THREADS=keep`` leaves
   torch's own setting alone, e.g. one made with ``torch.set_num_threads``);
3. else ``OMP_NUM_THREADS=k`` if set (a positive integer; torch reads it at start-up only, and a
   Dask nanny sets it to 1 in its parent process after torch may have started, so the kit
   applies it itself);
4. else 1.

The setting holds inside the ``with`` block only; torch's previous count is restored after.
"""

from __future__ import annotations

import os
import sys

__all__ = ["torch_threads", "resolve_torch_threads", "ENV_VAR"]

#: The environment variable that sets the kit's torch thread count (an integer >= 1, or "keep").
ENV_VAR = "DWO_TORCH_THREADS"


def resolve_torch_threads(k: int | None = None) -> int | None:
    """The thread count the kit uses: ``k`` if given, else ``DWO_TORCH_THREADS``, else
    ``OMP_NUM_THREADS`` (a positive integer), else 1 (module docstring).

    Parameters
    ----------
    k : int, optional
        An explicit count (>= 1).

    Returns
    -------
    int or None
        The count to set; None: leave torch's setting alone.
    """
    if k is not None:
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"torch_threads={k!r}: allowed None or an integer >= 1")
        return k
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        if env.lower() == "keep":
            return None
        try:
            n = int(env)
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"{ENV_VAR}={env!r}: allowed an integer >= 1 or 'keep'")
        return n
    omp = os.environ.get("OMP_NUM_THREADS", "").strip()
    if omp.isdigit() and int(omp) >= 1:
        return int(omp)
    return 1


class torch_threads:
    """Context manager: run with the kit's torch thread count (`resolve_torch_threads`
    of ``k``), restoring torch's previous count on exit. Does nothing when torch is not
    imported (nothing to set) or when the rule says to keep torch's setting.

    Parameters
    ----------
    k : int, optional
        An explicit count (>= 1); None: ``DWO_TORCH_THREADS``, else ``OMP_NUM_THREADS``, else 1.
    """

    def __init__(self, k: int | None = None):
        self.k = resolve_torch_threads(k)
        self.old = None

    def __enter__(self):
        torch = sys.modules.get("torch")
        if torch is not None and self.k is not None:
            self.old = torch.get_num_threads()
            torch.set_num_threads(self.k)
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            sys.modules["torch"].set_num_threads(self.old)
            self.old = None
