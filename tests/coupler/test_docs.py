"""The case-file reference in docs/ is generated from the schemas: it must be up to date."""
import subprocess
import sys

from tests.conftest import REPO


def test_case_reference_is_current():
    generated = subprocess.run([sys.executable, str(REPO / "tools" / "case_reference.py")], capture_output=True,
                               text=True, check=True).stdout
    assert (REPO / "docs" / "case_reference.md").read_text() == generated, \
        "docs/case_reference.md is stale: run `python tools/case_reference.py > docs/case_reference.md`"
