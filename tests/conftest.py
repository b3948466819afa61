import os

import pytest

try:  # hypothesis profiles of the property-based tests (tests/dwo_env/test_fuzz.py)
    from hypothesis import HealthCheck, settings

    # default: derandomized (the same cases every run) and bounded, so the default run stays fast
    settings.register_profile("dwo", max_examples=60, deadline=None, derandomize=True,
                              database=None, print_blob=True,
                              suppress_health_check=[HealthCheck.too_slow])
    # DWO_FUZZ_PROFILE=long: random cases, many more of them (minutes)
    settings.register_profile("long", max_examples=int(os.environ.get("DWO_FUZZ_EXAMPLES", "1500")),
                              deadline=None, print_blob=True,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile(os.environ.get("DWO_FUZZ_PROFILE", "dwo"))
except ImportError:  # hypothesis is in the dev extra; test_fuzz.py is skipped without it
    pass


def pytest_configure(config):
    """Under pytest-xdist (``make test``: ``-n 2``), warm the numba cache before the workers
    start: two processes compile the default physics' kernels once (``tests/_warmup.py``)
    instead of every worker compiling them again. Only the controller does it; a failure or a
    timeout leaves the workers to compile as before. ``DWO_TEST_WARMUP=0`` turns it off."""
    import subprocess
    import sys
    from pathlib import Path

    if hasattr(config, "workerinput") or os.environ.get("DWO_TEST_WARMUP") == "0":
        return
    if not getattr(config.option, "numprocesses", None):
        return
    import time

    t0 = time.perf_counter()
    root = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
    procs = [subprocess.Popen([sys.executable, "-m", "tests._warmup", str(part)], cwd=root, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for part in (0, 1)]
    for proc in procs:
        try:
            proc.wait(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
    config._dwo_warmup = (time.perf_counter() - t0, [p.returncode for p in procs])


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """The warm-up's wall time: it runs before pytest's clock starts, so the summary's time
    leaves it out."""
    if hasattr(config, "_dwo_warmup"):
        wall, rcs = config._dwo_warmup
        terminalreporter.write_line(f"numba cache warm-up (tests/_warmup.py): {wall:.1f} s before the "
                                    f"session, exit codes {rcs}; not in the time below")


def pytest_collection_modifyitems(config, items):
    if os.environ.get("DWO_EXTENSIVE_TESTS") == "1":
        return
    skip = pytest.mark.skip(reason="expensive: set DWO_EXTENSIVE_TESTS=1 to run")
    for item in items:
        if "expensive" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def client():
    """A local Dask cluster of two single-threaded worker processes, one per test module
    (tests/analysis/test_sweep.py, tests/agents/test_distributed.py)."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, host="127.0.0.1")
    cl = Client(cluster)
    yield cl
    cl.close()
    cluster.close()

