"""The database backends the store and hub suites run on. PostgreSQL runs when
``BRUSHGRAPH_TEST_POSTGRES`` names a server the tests may create databases on (``.ci/run``
starts a throwaway one); without it those cases are reported as skipped, with the reason."""

from __future__ import annotations

import os

import pytest

POSTGRES_URL = os.environ.get("BRUSHGRAPH_TEST_POSTGRES")
SKIP_POSTGRES = pytest.mark.skipif(
    not POSTGRES_URL,
    reason="PostgreSQL case: set BRUSHGRAPH_TEST_POSTGRES=postgresql+psycopg://user@host/db "
    "(.ci/run starts a throwaway server)",
)
#: Parameters for ``params=`` / ``parametrize``: the value is the backend's name.
BACKENDS = ["sqlite", pytest.param("postgresql", marks=SKIP_POSTGRES)]
