import os

import pytest


def pytest_collection_modifyitems(config, items):
    if os.environ.get("DWO_EXTENSIVE_TESTS") == "1":
        return
    skip = pytest.mark.skip(reason="expensive: set DWO_EXTENSIVE_TESTS=1 to run")
    for item in items:
        if "expensive" in item.keywords:
            item.add_marker(skip)
